"""A goal primitive trained as the option it runs as: each training episode ends where a run of
it would end, at its goal (a termination) or at its cap (a truncation)."""

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np

from core.jobs.kinds.goal_primitive import GoalPrimitiveSpec
from core.learn.option_training import EndsAsOption
from core.learn.ppo import PPOConfig, make_vec_env
from core.learn.primitive_config import GoalConfig
from core.learn.primitives import get_primitive
from core.learn.reward_wrapper import LearnedReward
from core.store.option_ends import GoalEnd
from core.store.workspace import Workspace

Run = Callable[..., tuple[int, str, str]]


class Sure:
    """A goal that holds where the cart is right of `x` (CartPole's first component)."""

    features = "obs"

    def __init__(self, x: float) -> None:
        self.x = x

    def prob(self, obs: np.ndarray, actions: np.ndarray | None = None) -> np.ndarray:
        return (np.asarray(obs)[:, 0] > self.x).astype(np.float64)

    score = prob


def _run(goal: Sure, end: GoalEnd, steps: int) -> list[tuple[bool, bool, dict[str, Any]]]:
    """(done, truncated, info) of env 0's steps, under the reward as a goal primitive trains."""
    cfg = PPOConfig(n_envs=2, n_steps=8)
    venv = LearnedReward(EndsAsOption(make_vec_env("CartPole-v1", {}, cfg), end, goal, False), goal)
    venv.reset()
    seen = []
    for _ in range(steps):
        _, _, dones, infos = venv.step(np.zeros(2, dtype=np.int64))
        seen.append((bool(dones[0]), bool(infos[0].get("TimeLimit.truncated", False)), infos[0]))
    return seen


def test_an_episode_ends_at_the_goal_held_and_is_truncated_at_the_cap() -> None:
    held = _run(Sure(-1e9), GoalEnd(0.9, 3, 50), 7)  # holds from the first step
    assert [d for d, _, _ in held] == [False, False, True, False, False, True, False]
    done = held[2]
    assert not done[1] and done[2]["episode"]["l"] == 3  # a termination, counted as an episode
    assert done[2]["terminal_observation"].shape == (4,)
    capped = _run(Sure(1e9), GoalEnd(0.9, 3, 5), 6)  # never holds: its cap
    assert [d for d, _, _ in capped] == [False] * 4 + [True, False]
    assert capped[4][1] and capped[4][2]["episode"]["l"] == 5


def test_an_end_at_the_goal_is_paid_as_staying_there_and_a_cap_is_not() -> None:
    """The goal's own setting says no absorbing end; the option's end at its goal is one all
    the same (its reward for the rest of the episode), and its cap adds nothing."""
    cfg = PPOConfig(n_envs=1, n_steps=8)
    for x, end, paid in (
        (-1e9, GoalEnd(0.9, 3, 50), 3 + 0.99 * (1 - 0.99**97) / 0.01),
        (1e9, GoalEnd(0.9, 3, 5), 0.0),
    ):
        venv = LearnedReward(
            EndsAsOption(make_vec_env("CartPole-v1", {}, cfg), end, Sure(x), False),
            Sure(x),
            absorbing=False,
            gamma=0.99,
            horizon=100,
        )
        venv.reset()
        total = 0.0
        while True:
            _, reward, dones, _ = venv.step(np.zeros(1, dtype=np.int64))
            total += float(reward[0])
            if dones[0]:
                break
        assert abs(total - paid) < 1e-3, (x, total, paid)


def test_a_goal_primitive_with_an_end_trains_as_its_option_and_says_so(
    trained: Workspace, run_cli: Run
) -> None:
    tiny = ("--steps", "256", "--n-envs", "2", "--n-steps", "128", "--candidates", "1", "--wait")
    code, _, err = run_cli("train-primitive", "o", "--goal", "stable", *tiny, "--ends-at-goal")
    assert code == 0, err
    config = get_primitive(trained, "o").config
    assert isinstance(config, GoalConfig) and config.ends == GoalEnd() and config.as_option is True
    whole = ("--ends-at-goal", "--whole-episodes")
    code, _, err = run_cli("train-primitive", "w", "--goal", "stable", *tiny, *whole)
    assert code == 0, err
    config = get_primitive(trained, "w").config
    assert isinstance(config, GoalConfig) and config.as_option is False
    code, _, err = run_cli("train-primitive", "x", "--goal", "stable", *tiny, "--whole-episodes")
    assert code == 2 and "add --ends-at-goal" in err


def test_a_job_stored_before_options_trained_as_such_resumes_on_whole_episodes() -> None:
    spec = GoalPrimitiveSpec(primitive="p", goal="g", disc_version=1, steps=256, ends=GoalEnd())
    stored = spec.to_json()
    assert GoalPrimitiveSpec.from_json(stored).as_option is True
    del stored["as_option"]
    assert GoalPrimitiveSpec.from_json(stored) == dataclasses.replace(spec, as_option=False)
