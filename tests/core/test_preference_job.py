"""PPO on a learned reward in rounds with the scripted judge, and behavioural cloning."""

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from core.feedback.demonstration import DemoSession
from core.feedback.previews import parse_menu
from core.jobs import wait_job
from core.jobs.kinds.reward_primitive import RewardPrimitiveSpec, TaskPrimitiveResult, good_enough
from core.jobs.registry import kind_of
from core.learn.ppo import PPOConfig
from core.learn.primitive_config import ClonedConfig, Round, TaskConfig
from core.learn.primitives import get_primitive, load_policy
from core.learn.reward_model import RewardConfig, train_reward_model
from core.store.comparisons import comparison_counts
from core.store.workspace import Workspace
from tests.core.ppo_helpers import start

TINY = PPOConfig(n_envs=2, n_steps=64, batch_size=64, n_epochs=1, absorbing=True)


def demonstrate(ws: Workspace, demos: int = 2) -> None:
    menu = parse_menu(ws, "p1,p2,repeat:0,repeat:2")
    for k in range(demos):
        s = DemoSession(ws, menu, segment=10, seed=70 + k, who="person")
        for i in range(4):
            s.previews()
            s.choose(i % 4)
            if s.done:
                break
        s.stop()
        s.close()


@pytest.fixture
def demos(demo_ws: Workspace) -> Workspace:
    demonstrate(demo_ws)
    return demo_ws


def test_rounds_refit_the_reward_on_judged_learner_segments(demos: Workspace) -> None:
    info = train_reward_model(demos, "land", RewardConfig(epochs=5))
    spec = RewardPrimitiveSpec(
        primitive="land",
        reward="land",
        steps=512,
        rounds=2,
        judge_pairs=15,
        rule_pairs=5,
        feedback_episodes=2,
        validation_episodes=2,
        reward_config=RewardConfig(epochs=5),
        ppo=TINY,
    )
    job = wait_job(demos, start(demos, spec).id)
    assert job.state == "done", job.error
    rounds = job.result["rounds"]
    assert [r["round"] for r in rounds] == [1, 2]
    assert rounds[0]["reward_version"] == info.version and rounds[1]["reward_version"] == info.version + 1
    assert rounds[0]["judged"] == 15 and 0.0 <= rounds[1]["success"] <= 1.0
    assert comparison_counts(demos)["judge"] == 15 and comparison_counts(demos)["rule"] == 5
    from core.store.effort import effort_summary

    counted = effort_summary(demos)["comparisons"]
    assert counted["human"] == counted["demo"] + 15  # rule comparisons are no one's effort
    prim = get_primitive(demos, "land")
    assert prim.kind == "reward" and prim.config_as(TaskConfig).kept_round in (1, 2)
    events = [json.loads(line) for line in (demos.root / job.log_path).parent.joinpath("events.jsonl").open()]
    assert any("reward_accuracy" in e["metrics"] and "success" in e["metrics"] for e in events)


def test_behavioural_cloning(demos: Workspace, tmp_path: Path) -> None:
    from core.cli import main

    assert main(["train-primitive", "bc", "--bc", "-w", str(demos.root)]) == 0
    prim = get_primitive(demos, "bc")
    assert prim.kind == "bc" and prim.config_as(ClonedConfig).bc.demonstrations == 2
    policy = load_policy(demos, "bc", deterministic=True)
    assert policy.act_batch(np.zeros((3, 8), dtype=np.float32)).shape == (3,)
    assert main(["export", "bc", "--out", str(tmp_path / "bc.zip"), "-w", str(demos.root)]) == 0


def test_cloning_needs_demonstrations(demo_ws: Workspace, capsys: pytest.CaptureFixture[str]) -> None:
    from core.cli import main

    assert main(["train-primitive", "bc", "--bc", "-w", str(demo_ws.root)]) == 2
    assert "no demonstrations" in capsys.readouterr().err


def test_starts_along_demonstrations_are_refused_before_queueing_without_any(ws_path: Path) -> None:
    from core.common.errors import PrimerError
    from core.envs.env import make_env
    from core.feedback.learner_judge import judge, learner_segments, store_judged
    from core.jobs import list_jobs
    from core.jobs.kinds.reward_primitive import reward_primitive_spec, submit_reward_primitive
    from core.store.episodes import RandomPolicy

    with Workspace.open(ws_path) as ws:
        segs, _ = learner_segments(ws, RandomPolicy(make_env(ws.env_id).action_space), 3, 123, 20)
        store_judged(ws, judge(segs, 30, np.random.default_rng(0)))
        train_reward_model(ws, "r", RewardConfig(sources=("judge",), epochs=2))
        with pytest.raises(PrimerError, match="needs a demonstration"):
            submit_reward_primitive(ws, reward_primitive_spec(ws, "p", "r", 256))  # starts half along them
        with pytest.raises(PrimerError, match="needs a demonstration"):
            submit_reward_primitive(
                ws, replace(reward_primitive_spec(ws, "p", "r", 256), bc_init=True, ppo=TINY)
            )
        assert list_jobs(ws) == []


def test_a_learner_that_never_gets_there_is_trained_again_from_the_next_seed(demos: Workspace) -> None:
    train_reward_model(demos, "land", RewardConfig(epochs=5))
    spec = RewardPrimitiveSpec(
        primitive="land",
        reward="land",
        steps=256,
        rounds=2,
        judge_pairs=5,
        candidates=2,
        enough=1.0,  # a tiny learner never lands every validation episode
        feedback_episodes=2,
        validation_episodes=2,
        reward_config=RewardConfig(epochs=5),
        ppo=TINY,
    )
    job = wait_job(demos, start(demos, spec).id)
    assert job.state == "done", job.error
    rows = job.result["rounds"]
    assert [(r["candidate"], r["round"]) for r in rows] == [(0, 1), (0, 2), (1, 1), (1, 2)]
    assert all(r["success"] < 1.0 for r in rows)
    # Only the first learner is judged: the second trains on the reward its feedback left.
    assert [r.get("judged", 0) for r in rows] == [5, 0, 0, 0]
    assert comparison_counts(demos)["judge"] == 5
    assert rows[2]["reward_version"] == rows[1]["reward_version"] == rows[0]["reward_version"] + 1
    prim = get_primitive(demos, "land")
    made = prim.config_as(TaskConfig)
    assert made.steps == 2 * 256 and made.kept_candidate in (0, 1)
    kept = max(rows, key=lambda r: (r["success"], r["return"]))
    assert (made.kept_candidate, made.kept_round) == (kept["candidate"], kept["round"])
    assert made.ppo.seed == TINY.seed + kept["candidate"]
    events = [json.loads(line) for line in (demos.root / job.log_path).parent.joinpath("events.jsonl").open()]
    assert max(e["step"] for e in events) == 2 * 256 and {e["total"] for e in events} == {2 * 256}


def test_no_further_learner_once_one_is_good_enough(demos: Workspace) -> None:
    train_reward_model(demos, "land", RewardConfig(epochs=5))
    spec = RewardPrimitiveSpec(
        primitive="land", reward="land", steps=128, rounds=2, candidates=3, enough=0.0,
        validation_episodes=2, ppo=TINY,
    )  # fmt: skip
    job = wait_job(demos, start(demos, spec).id)
    assert job.state == "done", job.error
    assert [(r["candidate"], r["round"]) for r in job.result["rounds"]] == [(0, 1), (0, 2)]
    assert get_primitive(demos, "land").config_as(TaskConfig).steps == 128


def test_candidates_and_enough_are_checked() -> None:
    from core.common.errors import PrimerError

    for bad in ({"candidates": 0}, {"enough": 1.5}):
        with pytest.raises(PrimerError):
            RewardPrimitiveSpec(primitive="land", reward="land", steps=10, **bad)  # type: ignore[arg-type]


def test_a_job_stopped_in_its_second_learner_resumes_there(demos: Workspace) -> None:
    from core.jobs import cancel_job, get_job, resume_job
    from tests.core.ppo_helpers import wait_until

    train_reward_model(demos, "land", RewardConfig(epochs=5))
    spec = RewardPrimitiveSpec(
        primitive="land", reward="land", steps=8192, rounds=2, candidates=2, enough=1.0,
        validation_episodes=1, ppo=TINY,
    )  # fmt: skip
    job = start(demos, spec)
    state = demos.path(f"jobs/{job.id}/rounds.json")

    def rows() -> list[dict[str, int]]:
        return json.loads(state.read_text())["rounds"] if state.exists() else []

    wait_until(lambda: len(rows()) >= 3, timeout=300)
    cancel_job(demos, job.id)
    stopped = wait_job(demos, job.id)
    assert stopped.state == "cancelled", stopped.state
    assert [(r["candidate"], r["round"]) for r in rows()] == [(0, 1), (0, 2), (1, 1)]
    done = wait_job(demos, resume_job(demos, job.id).id)
    assert done.state == "done", done.error
    assert [(r["candidate"], r["round"]) for r in done.result["rounds"]] == [(0, 1), (0, 2), (1, 1), (1, 2)]
    assert (
        get_primitive(demos, "land").config_as(TaskConfig).steps == 2 * 8192
        and get_job(demos, job.id).state == "done"
    )


def test_rounds_are_kept_by_the_reward_models_judgement_both_ways_when_nobody_watches(
    demos: Workspace,
) -> None:
    from core.jobs.kinds.reward_primitive import demonstrations_value, kept_by
    from core.learn.reward_model import load_reward_model

    with demos.transaction() as db:  # a demonstration the person saw succeed
        db.execute("UPDATE demonstrations SET success = 1")
    train_reward_model(demos, "land", RewardConfig(epochs=5))
    spec = RewardPrimitiveSpec(
        primitive="land", reward="land", steps=256, rounds=2, candidates=2, validation_episodes=2,
        select_by="reward", enough=1.0, reward_config=RewardConfig(epochs=5), ppo=TINY,
    )  # fmt: skip
    job = wait_job(demos, start(demos, spec).id)
    assert job.state == "done", job.error
    rows = job.result["rounds"]
    for r in rows:  # both ways validated, and valued by the reward model
        assert {"success_sampled", "return_sampled", "learned", "learned_sampled"} <= set(r)
    kept = max(rows, key=lambda r: min(r["learned"], r["learned_sampled"]))
    made = get_primitive(demos, "land").config_as(TaskConfig)
    assert (made.kept_candidate or 0, made.kept_round) == (kept["candidate"], kept["round"])
    assert made.rounds == tuple(Round.from_json(r) for r in rows)  # the result's rounds, typed
    result = kind_of(job.kind).result_of(job.result)
    assert isinstance(result, TaskPrimitiveResult) and result.to_json() == job.result
    assert (result.rounds, result.kept_round) == (made.rounds, made.kept_round)
    typed = Round.from_json(kept)
    assert kept_by(spec, typed) == (min(kept["learned"], kept["learned_sampled"]), kept["learned"])
    # Whether a second learner was trained follows the first one's worse way against the
    # demonstrations' own value.
    target = demonstrations_value(demos, load_reward_model(demos, "land"))
    first = [Round.from_json(r) for r in rows if r["candidate"] == 0]
    assert any(r["candidate"] == 1 for r in rows) == (not good_enough(first, 1.0, target))


def test_a_round_is_good_enough_by_its_worse_way() -> None:
    rows = [Round(1, 10, success=0.95, mean_return=0.0, learned=5.0, learned_sampled=1.0)]
    assert good_enough(rows, 0.9, None)  # a person watching the most likely actions
    assert not good_enough(rows, 0.9, 4.0)  # the sampled way falls short of the demonstrations
    assert good_enough(rows, 0.9, 1.1) and not good_enough(rows, 0.9, 1.2)
    worse = Round(1, 10, success=0, mean_return=0.0, learned=-1.05, learned_sampled=-1.0)
    assert good_enough([worse], 0.9, -1.0)


def test_keeping_rounds_by_a_reward_needs_a_reward_model() -> None:
    from core.common.errors import PrimerError

    with pytest.raises(PrimerError, match="success"):
        RewardPrimitiveSpec(primitive="p", steps=10, true_reward=True, select_by="reward")
    with pytest.raises(PrimerError, match="kept by"):
        RewardPrimitiveSpec(primitive="p", reward="land", steps=10, select_by="eye")
