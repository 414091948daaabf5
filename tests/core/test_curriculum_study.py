"""A case study whose primitives are options trained each after the one before (a curriculum):
its stages label on a chain's episodes and its primitives store what they were trained after."""

from dataclasses import replace
from pathlib import Path

import pytest

from core.common.errors import PrimerError
from core.envs.kits.study import Stage, Study
from core.learn.primitive_config import GoalConfig, OverConfig
from core.learn.primitives import get_primitive
from core.store.episodes import list_episodes
from core.store.labels import list_labels
from core.store.workspace import Workspace
from core.study.casestudy import run_casestudy
from tests.core.casestudy_helpers import TINY

CURRICULUM = Study(
    name="tiny-curriculum",
    env_id="LunarLander-v3",
    presets="lunarlander",
    stages=(Stage(("off",)), Stage(("stable",), on="drop"), Stage(("left",), on="stabilize")),
    primitives={"drop": "off", "stabilize": "stable", "sideleft": "left"},
    plan="lunarlander:land",
    task="land",
    ends_at_goal=True,
    after={"stabilize": "drop"},  # a tiny `stabilize` rarely ends at its goal: `sideleft` from the start
    task_over=("drop", "stabilize", "sideleft"),
    repeats=(0, 2),  # more items a choice: more comparisons from a few short demonstrations
)


def test_a_curriculum_trains_each_primitive_after_the_one_before_and_the_task_over_them(
    tmp_path: Path,
) -> None:
    cfg = replace(
        TINY,
        random_episodes=6,
        labels=40,
        suggested=(),
        stage_episodes=2,
        candidates=1,
        task_decisions=128,
        demonstrations=3,
    )
    with Workspace.create(tmp_path / "ws", CURRICULUM.env_id) as ws:
        report = run_casestudy(ws, cfg, lambda *_: None, CURRICULUM)
        configs = {n: get_primitive(ws, n).config for n in CURRICULUM.primitives}
        assert all(isinstance(c, GoalConfig) and c.ends is not None for c in configs.values())
        assert {n: c.after for n, c in configs.items() if isinstance(c, GoalConfig)} == {
            "drop": None,
            "stabilize": "drop",
            "sideleft": None,
        }
        # `stable` is labelled on episodes of `drop`, `left` on its chain's: `drop` to its goal,
        # then `stabilize` to the episode's end (and random ones where a class was short).
        policies = {e.id: e.policy for e in list_episodes(ws)}
        assert "drop" in {policies[x.episode] for x in list_labels(ws, "stable")} <= {"drop", "random"}
        left = {policies[x.episode] for x in list_labels(ws, "left")}
        assert "drop+stabilize" in left <= {"drop+stabilize", "random"}
        # The task is a policy over the three, on the reward the demonstrations' choices taught.
        land = get_primitive(ws, "land")
        assert land.kind == "over" and land.config_as(OverConfig).menu == CURRICULUM.task_over
        (phase,) = [p for p in report.phases if p["phase"] == "primitive land"]
        assert phase["decisions"] == 128 and phase["ppo_steps"] > 128  # each decision a whole run
        assert set(report.final) == {"land", "bc"}


def test_a_study_that_names_a_primitive_it_does_not_make_is_refused() -> None:
    with pytest.raises(PrimerError, match="does not make: nope"):
        replace(CURRICULUM, after={"nope": "drop"})
    with pytest.raises(PrimerError, match="must end at their goal"):
        replace(CURRICULUM, ends_at_goal=False)
