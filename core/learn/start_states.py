"""Training episodes that start from states along the demonstrations.

A policy cloned from a few demonstrations hovers where they descend and rarely
reaches their ends, so PPO on a learned reward sees the states the reward
values most (a landing) too seldom to learn them, and can settle into the
hover for good (docs/land.md). Exact replay makes every demonstrated state a
start: reset with the demonstration's seed and replay its actions up to a
step drawn at random (Salimans & Chen 2018 start from demonstration states
too). The rest of the episodes start as the env starts them, from seeds drawn
by the wrapper's own generator: resetting to a demonstration reseeds the env,
so leaving ordinary resets to the env's generator would make every one of
them a copy of a few.

The replayed steps count towards the env's time limit, so an episode still
ends where the task would; `info["start_step"]` tells a learned reward how
much of the limit was already spent (its absorbing end depends on it).
"""

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from core.common.errors import PrimerError
from core.common.seeds import ORDINARY_SEED_BASE
from core.store.replay import env_action
from core.store.workspace import Workspace


@dataclass(frozen=True)
class StartState:
    """A state to start from: reset with `seed`, then replay `actions`."""

    seed: int
    actions: np.ndarray


def demonstration_starts(ws: Workspace) -> list[StartState]:
    """Every state of every saved demonstration from its first decision up to (not including)
    its last state, each as the action prefix that reaches it."""
    from core.store.demonstrations import list_demos
    from core.store.episodes import load_rollout

    out: list[StartState] = []
    for d in list_demos(ws):
        if d.episode_id is None or d.choices == 0:
            continue
        ro = load_rollout(ws, d.episode_id)
        acts = np.asarray(ro.actions)
        out.extend(StartState(ro.seed, acts[:t]) for t in range(d.start_step, len(acts)))
    if not out:
        raise PrimerError("no demonstrations to start from yet: `primer demo`")
    return out


class DemoStarts(gym.Wrapper[Any, Any, Any, Any]):
    """With probability `fraction` a reset puts the env at a random state in `starts`."""

    def __init__(self, env: gym.Env[Any, Any], starts: list[StartState], fraction: float) -> None:
        super().__init__(env)
        if not 0.0 <= fraction <= 1.0:
            raise PrimerError(f"the fraction of demonstration starts must be in [0, 1], not {fraction}")
        self.starts, self.fraction = starts, fraction
        self._rng: np.random.Generator | None = None
        self._offset = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        if seed is not None or self._rng is None:
            self._rng = np.random.default_rng(seed)
        rng = self._rng
        if self.starts and rng.random() < self.fraction:
            start = self.starts[int(rng.integers(len(self.starts)))]
            obs, info = self.env.reset(seed=start.seed, options=options)
            for a in start.actions:
                obs, _, term, trunc, info = self.env.step(env_action(a))
                if term or trunc:  # cannot happen for a stored prefix; an ordinary start instead
                    break
            else:
                self._offset = len(start.actions)
                return obs, {**info, "start_step": self._offset}
        self._offset = 0
        obs, info = self.env.reset(seed=int(rng.integers(ORDINARY_SEED_BASE, 2**31 - 1)), options=options)
        return obs, {**info, "start_step": 0}

    def step(self, action: Any) -> Any:
        obs, reward, term, trunc, info = self.env.step(action)
        return obs, reward, term, trunc, {**info, "start_step": self._offset}
