"""Measures: quantities of an observation a kit names for presets' clauses ("next to the key")."""

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from core.common.errors import PrimerError
from core.envs import kits as envkits
from core.envs.env import make_env
from core.envs.kits import GenericKit
from core.envs.kits import registry as reg
from core.envs.kits.minigrid import planner
from core.envs.kits.registry import measures_of
from core.store.presets import load_preset

DOORKEY = "MiniGrid-DoorKey-8x8-v0"


@pytest.fixture
def fresh_registry(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(reg, "_registered", [])
    monkeypatch.setattr(reg, "_loaded", None)


def _truth(env: Any, kind: str) -> int:
    u = env.unwrapped
    there = [
        (i, j) for j in range(u.height) for i in range(u.width) if (c := u.grid.get(i, j)) and c.type == kind
    ]
    ax, ay = (int(v) for v in u.agent_pos)
    return min((abs(i - ax) + abs(j - ay) for i, j in there), default=0)


def test_the_doorkey_distances_are_the_grids_own_along_the_planner_and_random_steps() -> None:
    measures = measures_of(DOORKEY)
    env, rng = make_env(DOORKEY), np.random.default_rng(0)
    near = load_preset("minigrid-doorkey-8x8:near")
    seen = set()
    for seed, scripted in ((3, True), (4, False)):
        obs, _ = env.reset(seed=seed)
        for _ in range(150):
            for kind in ("key", "door", "goal"):
                got = measures[f"{kind}_distance"](obs[None])[0]
                want = _truth(env, kind)
                assert got == want, (kind, got, want)
                seen.add((kind, int(got)))
            assert bool(near.holds(obs[None])[0]) == (_truth(env, "key") <= 1)
            obs, _, term, trunc, _ = env.step(planner(env, obs) if scripted else int(rng.integers(0, 7)))
            if term or trunc:
                break
    assert ("key", 0) in seen and ("key", 1) in seen and ("key", 3) in seen  # carried, next to, away


def test_a_clause_on_a_measure_its_kit_does_not_give_is_refused(tmp_path: Path) -> None:
    def write(env_id: str, clause: Any) -> None:
        goals = {"g": {"features": "obs", "description": "", "all": [clause]}}
        (tmp_path / "mine.json").write_text(json.dumps({"env_id": env_id, "goals": goals}))

    write(DOORKEY, {"measure": "key_distance", "le": 1})
    assert load_preset("mine:g", tmp_path).holds(np.zeros((2, 342), dtype=np.float32)).tolist() == [
        True,
        True,
    ]
    write(DOORKEY, {"measure": "keydistance", "le": 1})
    with pytest.raises(
        PrimerError, match=r"measures 'keydistance'.*it gives door_distance, goal_distance, key_dis"
    ):
        load_preset("mine:g", tmp_path)
    write("CartPole-v1", {"measure": "key_distance", "le": 1})
    with pytest.raises(PrimerError, match="does not give \\(it gives none\\)"):
        load_preset("mine:g", tmp_path)
    for bad in ({"measure": ["x"], "le": 1}, {"measure": "key_distance", "le": float("inf")}):
        write(DOORKEY, bad)
        with pytest.raises(PrimerError, match="clause"):
            load_preset("mine:g", tmp_path)


class Unmade:
    def __float__(self) -> float:
        raise RuntimeError("no number")


class PastException(BaseException):
    pass


class UnmadeBeyond:
    def __float__(self) -> float:
        raise PastException("no number, past Exception")


class Measuring(GenericKit):
    name = "measuring"

    def __init__(self, answer: str) -> None:
        self.answer = answer

    def handles(self, env_id: str) -> bool:
        return env_id.startswith("CartPole")

    def measures(self) -> Any:
        if self.answer == "not a dict":
            return ["height"]

        def height(obs: np.ndarray) -> Any:
            if self.answer == "fails":
                return 1 / 0
            if self.answer == "writes":
                obs[:, 0] = 0.0
            return {
                "good": obs[:, 0],
                "short": obs[:1, 0],
                "nan": obs[:, 0] * np.nan,
                "text": ["a"] * len(obs),
                "objects": [Unmade()] * len(obs),
                "objects beyond": [UnmadeBeyond()] * len(obs),
                "writes": obs[:, 0],
            }[self.answer]

        return {"height": height}


@pytest.mark.parametrize(
    "answer", ["good", "short", "nan", "text", "objects", "objects beyond", "writes", "fails", "not a dict"]
)
def test_a_user_kits_measure_answering_out_of_its_protocol_is_one_line(
    fresh_registry: None, answer: str
) -> None:
    envkits.register_kit(Measuring(answer))
    rows = np.ones((3, 4), dtype=np.float32)
    try:
        got = measures_of("CartPole-v1")["height"](rows)
    except PrimerError as exc:
        assert rows.tolist() == np.ones((3, 4)).tolist()  # what it was given is never written
        assert answer != "good" and "'measuring'" in str(exc) and "\n" not in str(exc)
        assert ("measures()" if answer == "not a dict" else "its measure 'height'") in str(exc)
        assert answer != "nan" or "finite numbers (it gave NaN" in str(exc)
        return
    assert answer == "good" and got.tolist() == [1.0, 1.0, 1.0]


def test_a_kit_written_before_measures_gives_none(fresh_registry: None) -> None:
    parts = {a: getattr(GenericKit, a) for a in reg._REQUIRED}
    old = type("Old", (), {**parts, "name": "old", "handles": lambda self, env_id: env_id == "CartPole-v1"})
    envkits.register_kit(old())
    assert measures_of("CartPole-v1") == {}
