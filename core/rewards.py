"""Learned rewards inside PPO: one batched forward pass per vector step.

`DiscriminatorReward` replaces the env's reward by the goal discriminator's
probability for all envs at once (a per-env reward wrapper would call the
network once per env step and runs about 3x slower here). It uses the true
terminal observation SB3 keeps in `infos`, and keeps the env's own reward in
`infos[i]["env_reward"]` for logging.
"""

from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn

from core.discriminator import Discriminator


class DiscriminatorReward(VecEnvWrapper):
    """reward_t = P(goal | s_{t+1}) for `obs` goals, P(goal | s_t, a_t) for `obs+action` goals."""

    def __init__(self, venv: VecEnv, disc: Discriminator) -> None:
        super().__init__(venv)
        self.disc = disc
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
        obs, env_reward, dones, infos = self.venv.step_wait()
        if self.disc.features == "obs+action":
            assert self._obs is not None and self._actions is not None
            reward = self.disc.prob(self._obs, self._actions)
        else:
            reached = np.array(obs, copy=True)
            for i in np.flatnonzero(dones).tolist():
                reached[i] = infos[i]["terminal_observation"]
            reward = self.disc.prob(reached)
        for i, info in enumerate(infos):
            info["env_reward"] = float(env_reward[i])
        self._obs = np.asarray(obs)
        return obs, reward.astype(np.float32), dones, infos
