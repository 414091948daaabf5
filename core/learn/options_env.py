"""The env a policy over primitives acts in: each of its actions runs one primitive to its end.

An action picks a menu item, which runs from the current state until it ends: a primitive that
ends at its goal (`core.store.option_ends`) when its goal holds or at its cap, any other primitive
after `segment` steps, and either when the episode ends. The action's reward is the sum of the
rewards of the steps it ran (the env's own, or a learned per-step reward's). This is the
options framework's semi-Markov decision process with one decision per run; PPO discounts per
decision, not per step, the usual simplification (a long run is discounted as one step).

Each primitive samples its actions with its own generator, seeded from the episode's reset
seed, so a run is exact given the seed and the choices: the same as a demonstration's preview.
"""

from dataclasses import dataclass
from typing import Any, Protocol

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from core.common.errors import PrimerError
from core.envs.env import make_env
from core.learn.goal_options import Option, option_of
from core.learn.primitives import load_policy
from core.learn.reward_wrapper import StepScorer
from core.store.option_ends import RunEnd, run_seed
from core.store.replay import env_action
from core.store.workspace import Workspace


class Acting(Protocol):
    """What a menu item runs: a primitive, or a policy over primitives (`core.learn.over_policy`)."""

    def reset(self, seed: int) -> None: ...

    def act_batch(self, obs: np.ndarray) -> np.ndarray: ...


@dataclass
class MenuRun:
    """One action of the policy over primitives: a primitive (and its end, if it is an option)."""

    name: str
    policy: Acting
    option: Option | None = None


def menu_runs(ws: Workspace, names: list[str], deterministic: bool = False) -> list[MenuRun]:
    """The primitives `names` as actions, each with its rule where it ends at its goal."""
    if not names:
        raise PrimerError("a policy over primitives needs at least one primitive to choose")
    if len(set(names)) != len(names):
        raise PrimerError("a primitive appears twice among the choices")
    return [MenuRun(n, load_policy(ws, n, deterministic), option_of(ws, n)) for n in names]


class OptionsEnv(gym.Env[np.ndarray, np.int64]):
    """`env_id`'s env with one action per menu run (see the module's note)."""

    def __init__(
        self,
        env_id: str,
        env_kwargs: dict[str, Any],
        runs: list[MenuRun],
        segment: int,
        scorer: StepScorer | None = None,
    ) -> None:
        if segment < 1:
            raise PrimerError(f"a fixed primitive runs at least one step, not {segment}")
        self.env = make_env(env_id, env_kwargs)
        self.runs, self.segment, self.scorer = runs, segment, scorer
        self.observation_space = self.env.observation_space
        self.action_space = spaces.Discrete(len(runs))
        self._obs: np.ndarray | None = None
        self._decision = 0
        self._seed = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        if seed is None:  # SB3 seeds the first reset only: the next episodes draw theirs here
            seed = int(self.np_random.integers(0, 2**31))
        obs, info = self.env.reset(seed=seed)
        self._obs, self._decision, self._seed = np.asarray(obs), 0, int(seed)
        return self._obs, info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._obs is None:
            raise PrimerError("reset the env before stepping it")
        run = self.runs[int(action)]
        run.policy.reset(run_seed(self._seed, self._decision))
        self._decision += 1
        end = RunEnd(run.option, self.segment)
        obs = self._obs
        seen, acts, env_return = [obs], [], 0.0
        term = trunc = False
        info: dict[str, Any] = {}
        while True:
            a = run.policy.act_batch(np.asarray(obs)[None])[0]
            before = obs
            obs, r, term, trunc, info = self.env.step(env_action(np.asarray(a)))
            obs = np.asarray(obs)
            seen.append(obs)
            acts.append(a)
            env_return += float(r)
            if term or trunc or end.step(before, a, obs):
                break
        self._obs = obs
        reward = env_return if self.scorer is None else float(self._learned(seen, acts).sum())
        info = {
            **info,
            "run_steps": len(acts),
            "at_goal": end.at_goal,
            "env_return": env_return,
        }
        return obs, reward, bool(term), bool(trunc), info

    def _learned(self, seen: list[np.ndarray], acts: list[Any]) -> np.ndarray:
        """The learned reward of each step of a run: of what it led to, or of the state and action."""
        assert self.scorer is not None
        obs = np.asarray(seen, dtype=np.float32)
        if self.scorer.features == "obs+action":
            return np.asarray(self.scorer.score(obs[:-1], np.asarray(acts)))
        return np.asarray(self.scorer.score(obs[1:]))

    def close(self) -> None:
        self.env.close()
