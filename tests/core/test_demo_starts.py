"""Training episodes that start along the demonstrations: exact states, fresh ordinary starts."""

from pathlib import Path

import numpy as np
import pytest

from core.common.errors import PrimerError
from core.envs.env import make_env
from core.learn.ppo import PPOConfig, make_vec_env
from core.learn.start_states import DemoStarts, StartState, demonstration_starts
from core.store.replay import replay_rollout
from core.store.workspace import Workspace

ENV = "LunarLander-v3"


def test_a_demonstration_start_is_the_replayed_state_and_counts_towards_the_limit() -> None:
    acts = np.random.default_rng(0).integers(0, 4, 60)
    ro = replay_rollout(ENV, {}, 7, acts)
    env = DemoStarts(make_env(ENV), [StartState(7, acts[:40])], fraction=1.0)
    obs, info = env.reset(seed=3)
    assert np.array_equal(obs, ro.observations[40]) and info["start_step"] == 40
    _, _, _, _, info = env.step(0)
    assert info["start_step"] == 40
    assert env.get_wrapper_attr("_elapsed_steps") == 41  # the env's own time limit saw the replay


def test_ordinary_starts_stay_diverse_and_seeded() -> None:
    acts = np.zeros(5, dtype=np.int64)

    def firsts(seed: int) -> list[np.ndarray]:
        env = DemoStarts(make_env(ENV), [StartState(7, acts)], fraction=0.5)
        out = [env.reset(seed=seed)[0]]
        out += [env.reset()[0] for _ in range(11)]
        return out

    a, b = firsts(1), firsts(1)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))  # reproducible
    demo = replay_rollout(ENV, {}, 7, acts).observations[5]
    ordinary = [x for x in a if not np.array_equal(x, demo)]
    assert 2 <= len(ordinary) <= 11  # both kinds occur
    assert len({x.tobytes() for x in ordinary}) == len(ordinary)  # never the same ordinary start


def test_demonstration_starts_need_demonstrations(ws_path: Path) -> None:
    with Workspace.open(ws_path) as ws, pytest.raises(PrimerError, match="no demonstrations"):
        demonstration_starts(ws)
    with pytest.raises(PrimerError, match="need demonstrations"):
        make_vec_env(ENV, {}, PPOConfig(n_envs=1, demo_starts=0.5))
    with pytest.raises(PrimerError, match=r"\[0, 1\]"):
        DemoStarts(make_env(ENV), [], fraction=1.5)
