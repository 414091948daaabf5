"""Learned rewards inside PPO: one batched forward pass per vector step.

`LearnedReward` replaces the env's reward by a learned per-step reward (a goal
discriminator's probability, or a reward model's output) for all envs at once
(a per-env reward wrapper would call the network once per env step and runs
about 3x slower here). It uses the true
terminal observation SB3 keeps in `infos`, and keeps the env's own reward in
`infos[i]["env_reward"]` for logging.

Termination: a reward in [0, 1] per step makes every early end a loss, so a
primitive whose goal ends episodes ("drop") would learn to fire its engines
just to live longer. With `absorbing=True` a terminated episode is treated as
staying in its last state until the time limit: the final step also earns the
discounted sum of that state's reward over the steps left. A crash that is not
the goal is then worth what it is (nothing), and a goal that ends the episode
is not punished for ending it. Truncation (the time limit) adds nothing. An episode
that an option's run ended at its goal (`core.learn.option_training`, which marks
its last step's info with `OPTION_AT_GOAL`) is absorbed whatever the goal's setting:
reaching the goal is what the option is for.
"""

from typing import Any, Protocol

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn

OPTION_AT_GOAL = "option_at_goal"
"""The info key of a step at which an option's run ended at its goal."""


class StepScorer(Protocol):
    """A learned per-step reward: a goal discriminator's probability or a reward model's output."""

    features: str

    def score(self, obs: np.ndarray, actions: np.ndarray | None = None) -> np.ndarray: ...


class StepsSeen(VecEnvWrapper):
    """A wrapper that scores steps: it keeps the observations the last actions were taken in and
    those actions, and gives what each step reached (the true terminal observation where an
    episode ended, as SB3 keeps it in `infos`)."""

    def __init__(self, venv: VecEnv) -> None:
        super().__init__(venv)
        self._obs: np.ndarray | None = None
        self._actions: np.ndarray | None = None

    def reset(self) -> Any:
        obs = self.venv.reset()
        self._obs = np.asarray(obs)
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)
        self.venv.step_async(actions)

    def step_wait(self) -> VecEnvStepReturn:
        return self.venv.step_wait()

    def seen(self) -> tuple[np.ndarray, np.ndarray]:
        """The observations the last actions were taken in, and those actions."""
        assert self._obs is not None and self._actions is not None
        return self._obs, self._actions

    @staticmethod
    def reached(obs: Any, dones: np.ndarray, infos: list[dict[str, Any]]) -> np.ndarray:
        """What each env's last step led to: `obs`, with an ended episode's terminal observation."""
        out = np.array(obs, copy=True)
        for i in np.flatnonzero(dones).tolist():
            out[i] = infos[i]["terminal_observation"]
        return out


class LearnedReward(StepsSeen):
    """reward_t = score(s_{t+1}) for `obs` features, score(s_t, a_t) for `obs+action` ones, or
    its log (floored at `log_floor`) when `log_floor` is set (for probabilities)."""

    def __init__(
        self,
        venv: VecEnv,
        disc: StepScorer,
        absorbing: bool = False,
        gamma: float = 0.999,
        horizon: int = 1000,
        log_floor: float | None = None,
    ) -> None:
        super().__init__(venv)
        self.disc = disc
        self.log_floor = log_floor
        self.absorbing = absorbing
        self.gamma = gamma
        self.horizon = horizon
        self._t = np.zeros(venv.num_envs, dtype=np.int64)

    def reset(self) -> Any:
        self._t[:] = 0
        return super().reset()

    def step_wait(self) -> VecEnvStepReturn:
        obs, env_reward, dones, infos = self.venv.step_wait()
        if self.disc.features == "obs+action":
            reward = self.disc.score(*self.seen())
        else:
            reward = self.disc.score(self.reached(obs, dones, infos))
        if self.log_floor is not None:
            reward = np.log(np.maximum(reward, self.log_floor))
        self._t += 1
        for i, info in enumerate(infos):
            info["env_reward"] = float(env_reward[i])
            if dones[i]:
                absorbed = self.absorbing or info.get(OPTION_AT_GOAL, False)
                if absorbed and not info.get("TimeLimit.truncated", False):
                    # An episode started along a demonstration had spent part of its limit.
                    elapsed = int(self._t[i]) + int(info.get("start_step", 0))
                    reward[i] += reward[i] * self.tail(elapsed)
                self._t[i] = 0
        self._obs = np.asarray(obs)
        return obs, reward.astype(np.float32), dones, infos

    def tail(self, t: int) -> float:
        """sum_{k=1}^{horizon - t} gamma^k: the discounted steps an absorbed end stands for."""
        n = max(0, self.horizon - t)
        return float(self.gamma * (1 - self.gamma**n) / (1 - self.gamma))


DiscriminatorReward = LearnedReward
