"""The batched discriminator reward: terminal observations, absorbing ends, log rewards."""

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from stable_baselines3.common.vec_env import DummyVecEnv

from core.learn.reward_wrapper import DiscriminatorReward


class Line(gym.Env[np.ndarray, int]):
    """x moves by the action (0: -1, 1: +1); the episode ends at |x| = 3 or after 10 steps."""

    def __init__(self) -> None:
        self.observation_space = spaces.Box(-10, 10, (1,), np.float32)
        self.action_space = spaces.Discrete(2)
        self.x = 0.0
        self.t = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self.x, self.t = 0.0, 0
        return np.array([self.x], np.float32), {}

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict]:
        self.x += 1.0 if action else -1.0
        self.t += 1
        return np.array([self.x], np.float32), -1.0, abs(self.x) >= 3, self.t >= 10, {}


class FakeDisc:
    """P(goal) = 1 where x > 0, else 0; counts calls to prove batching."""

    features = "obs"

    def __init__(self) -> None:
        self.calls = 0
        self.rows: list[np.ndarray] = []

    def score(self, obs: np.ndarray, actions: np.ndarray | None = None) -> np.ndarray:
        self.calls += 1
        self.rows.append(np.array(obs))
        return (np.asarray(obs)[:, 0] > 0).astype(np.float64)


def venv(n: int = 3) -> DummyVecEnv:
    return DummyVecEnv([Line for _ in range(n)])


def test_one_batched_call_per_vector_step_and_terminal_obs() -> None:
    disc = FakeDisc()
    env = DiscriminatorReward(venv(), disc)  # type: ignore[arg-type]
    env.reset()
    for _ in range(3):
        _obs, reward, dones, infos = env.step(np.array([1, 1, 0]))
    assert disc.calls == 3 and disc.rows[-1].shape == (3, 1)
    # The third step ended episodes 0 and 1 at x = 3 (and 2 at x = -3): the reward saw x = 3, not the reset.
    assert dones.tolist() == [True, True, True]
    assert reward.tolist() == [1.0, 1.0, 0.0]
    assert infos[0]["env_reward"] == -1.0


def test_absorbing_end_counts_the_rest_of_the_horizon() -> None:
    env = DiscriminatorReward(venv(2), FakeDisc(), absorbing=True, gamma=0.9, horizon=10)  # type: ignore[arg-type]
    env.reset()
    for _ in range(3):
        _, reward, _dones, _ = env.step(np.array([1, 0]))
    tail = sum(0.9**k for k in range(1, 8))  # 7 steps left after ending at t = 3
    assert reward[0] == pytest.approx(1.0 + tail)
    assert reward[1] == 0.0  # a non-goal end is worth nothing, however early


def test_truncation_adds_no_tail() -> None:
    env = DiscriminatorReward(venv(1), FakeDisc(), absorbing=True, gamma=0.9, horizon=10)  # type: ignore[arg-type]
    env.reset()
    rewards = []
    for a in [1, 0] * 5:  # oscillates between x = 1 and 0: never terminates
        _, reward, dones, _ = env.step(np.array([a]))
        rewards.append(float(reward[0]))
    assert dones[0] and rewards[-1] == 0.0 and rewards[-2] == 1.0


def test_log_reward_is_floored() -> None:
    env = DiscriminatorReward(venv(1), FakeDisc(), log_floor=1e-4)  # type: ignore[arg-type]
    env.reset()
    _, reward, _, _ = env.step(np.array([0]))
    assert reward[0] == pytest.approx(np.log(1e-4))
    _, reward, _, _ = env.step(np.array([1]))
    assert reward[0] == pytest.approx(np.log(1e-4))  # back at x = 0: not > 0
    _, reward, _, _ = env.step(np.array([1]))
    assert reward[0] == pytest.approx(0.0)


class LateLine(Line):
    """Line whose episodes start 4 steps into the time limit (as a demonstration start does)."""

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict]:
        obs, r, term, trunc, info = super().step(action)
        return obs, r, term, trunc, {**info, "start_step": 4}


def test_absorbing_end_counts_the_steps_a_started_episode_had_spent() -> None:
    env = DiscriminatorReward(DummyVecEnv([LateLine]), FakeDisc(), absorbing=True, gamma=0.9, horizon=10)  # type: ignore[arg-type]
    env.reset()
    for _ in range(3):
        _, reward, _, _ = env.step(np.array([1]))
    tail = sum(0.9**k for k in range(1, 4))  # ended at step 4 + 3 of 10: 3 steps left
    assert reward[0] == pytest.approx(1.0 + tail)
