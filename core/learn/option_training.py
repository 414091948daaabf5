"""A goal primitive trained as the option it runs as: each training episode ends where a run of
the option would end.

PPO on a goal's reward over the env's whole episode learns what pays most there: to hold the
goal for the rest of the episode. For a goal that is reached (DoorKey's key held), holding it is
easy and reaching it is the hard part, and a policy paid mostly for holding learns to reach the
goal no better than random actions (docs/doorkey.md, attempt 26: `fetch` trained on whole
episodes pressed "pick up" everywhere and found the key as a random walk does). Ended where the
option ends, a training episode is about reaching the goal: at the goal (its discriminator at
`GoalEnd.prob` for `GoalEnd.hold` steps) it terminates, an absorbing end whatever the goal's
setting (`LearnedReward` pays the rest of the episode at the goal's reward: `OPTION_AT_GOAL`),
and after `GoalEnd.max_steps` it is truncated.

The probabilities are the discriminator's, for all envs in one batched pass, as a run of the
option computes them (`core.store.option_ends`: the observation a step led to, with the action
for an `obs+action` goal). An env whose option ends is reset here, and its episode's statistics
are given as SB3's `Monitor` gives them for an episode that ends by itself.
"""

import time
from typing import Any, Protocol

import numpy as np
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn

from core.learn.reward_wrapper import OPTION_AT_GOAL, StepsSeen
from core.store.option_ends import EndWatch, GoalEnd


class GoalProb(Protocol):
    """A goal's calibrated probability (`core.learn.discriminator.Discriminator.prob`)."""

    def prob(self, obs: np.ndarray, actions: np.ndarray | None = None) -> np.ndarray: ...


class EndsAsOption(StepsSeen):
    """Ends each env's episode where a run of the option would end (goal held, or its cap)."""

    def __init__(self, venv: VecEnv, end: GoalEnd, goal: GoalProb, with_action: bool) -> None:
        super().__init__(venv)
        self.end, self.goal, self.with_action = end, goal, with_action
        n = venv.num_envs
        self._watches = [EndWatch(end) for _ in range(n)]
        self._return = np.zeros(n)
        self._t0 = time.time()  # `Monitor`'s "t": seconds since it began

    def reset(self) -> Any:
        self._watches = [EndWatch(self.end) for _ in range(self.num_envs)]
        self._return[:] = 0
        return super().reset()

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = self.venv.step_wait()
        obs = np.array(obs, copy=True)
        probs = (
            self.goal.prob(*self.seen())
            if self.with_action
            else self.goal.prob(self.reached(obs, dones, infos))
        )
        self._return += rewards
        for i in range(self.num_envs):
            watch = self._watches[i]
            ends = watch.step(float(probs[i]))
            if not dones[i] and ends:
                self._end_here(i, obs, infos, at_goal=watch.at_goal)
                dones[i] = True
            if dones[i]:
                self._watches[i] = EndWatch(self.end)
                self._return[i] = 0
        self._obs = obs
        return obs, rewards, dones, infos

    def _end_here(self, i: int, obs: np.ndarray, infos: list[dict[str, Any]], at_goal: bool) -> None:
        """End env `i`'s episode after this step: at the goal a termination, else a truncation."""
        info = infos[i]
        info["terminal_observation"] = obs[i].copy()
        if at_goal:
            info[OPTION_AT_GOAL] = True
        else:
            info["TimeLimit.truncated"] = True
        since = round(time.time() - self._t0, 6)
        info["episode"] = {"r": float(self._return[i]), "l": self._watches[i].steps, "t": since}
        fresh, _ = self.venv.env_method("reset", indices=[i])[0]
        obs[i] = fresh
