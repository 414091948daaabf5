"""Noisy scripted users (B-Pref's teachers): a mistake rate of 1 inverts every answer, 0 none."""

import shutil
from pathlib import Path

import numpy as np
import pytest

from core.common.errors import PrimerError
from core.feedback.autolabel import label_auto
from core.feedback.learner_judge import Teacher, judge
from core.feedback.scripted_demonstrator import Plan, ScriptedDemonstrator
from core.store.comparisons import Segment
from core.store.labels import list_labels
from core.store.workspace import Workspace


def seg(rewards: list[float], success: bool = False) -> Segment:
    n = len(rewards)
    return Segment(
        env_id="LunarLander-v3",
        seed=0,
        prefix=np.zeros(0, np.int64),
        actions=np.zeros(n, np.int64),
        observations=np.zeros((n + 1, 8), np.float32),
        rewards=np.asarray(rewards, np.float64),
        terminated=True,
        truncated=False,
        label="x",
        success=success,
    )


SEGS = [seg([float(k), 0.5 * k]) for k in range(12)]


def answers(teacher: Teacher | None) -> list[tuple[int, int]]:
    out = judge(SEGS, 30, np.random.default_rng(3), teacher=teacher)
    index = {id(s): k for k, s in enumerate(SEGS)}
    return [(index[id(b)], index[id(w)]) for b, w in out]


def test_a_judge_mistake_rate_of_one_inverts_every_answer_and_zero_changes_none() -> None:
    perfect = answers(None)
    assert len(perfect) == 30 and all(b > w for b, w in perfect)
    assert answers(Teacher(mistake=0.0)) == perfect
    assert answers(Teacher(mistake=1.0)) == [(w, b) for b, w in perfect]
    some = answers(Teacher(mistake=0.3))
    wrong = sum(b < w for b, w in some)
    assert 0 < wrong < 30 and {frozenset(p) for p in some} == {frozenset(p) for p in perfect}


def test_a_myopic_judge_weighs_the_last_steps_and_a_skipping_one_leaves_close_calls() -> None:
    early, late = seg([10.0, 0.0, 0.0]), seg([0.0, 0.0, 6.0])
    assert Teacher().value(early) > Teacher().value(late)
    assert Teacher(discount=0.5).value(early) < Teacher(discount=0.5).value(late)
    close = [seg([1.0]), seg([1.05]), seg([9.0])]
    judged = judge(close, 50, np.random.default_rng(0), teacher=Teacher(skip=0.1))
    assert judged and all(9.0 in (b.ret, w.ret) for b, w in judged)
    with pytest.raises(PrimerError):
        Teacher(mistake=1.5)


def test_a_demonstrator_mistake_rate_of_one_never_picks_the_best_and_zero_always_does() -> None:
    plan = Plan("t", "LunarLander-v3", "lunarlander-heuristic", 0.0, 1, "")
    previews = [seg([1.0]), seg([5.0]), seg([2.0])]  # ended segments: valued without a runner
    sure = ScriptedDemonstrator(None, plan, seed=1)  # type: ignore[arg-type]
    slip = ScriptedDemonstrator(None, plan, seed=1, mistake=1.0)  # type: ignore[arg-type]
    assert {sure.choose(previews) for _ in range(20)} == {1}
    assert {slip.choose(previews) for _ in range(40)} == {0, 2}


def test_a_label_noise_rate_of_one_flips_every_label_and_zero_none(ws_path: Path, tmp_path: Path) -> None:
    other = tmp_path / "other"
    shutil.copytree(ws_path, other)
    with Workspace.open(ws_path) as a, Workspace.open(other) as b:
        label_auto(a, "stable", "lunarlander:stable", 40, seed=2, noise=0.0)
        label_auto(b, "stable", "lunarlander:stable", 40, seed=2, noise=1.0)
        la = {(x.episode, x.step): x.positive for x in list_labels(a, "stable")}
        lb = {(x.episode, x.step): x.positive for x in list_labels(b, "stable")}
    assert la.keys() == lb.keys() and len(la) == 40
    assert all(lb[k] != v for k, v in la.items())
