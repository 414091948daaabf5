from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

from core.common.errors import PrimerError
from core.envs.env import validate_env


class _Env(gym.Env[np.ndarray, Any]):
    metadata: dict[str, Any] = {"render_modes": ["rgb_array"]}

    def __init__(self, render_mode: str | None = None, action: str = "tuple", modes: bool = True) -> None:
        self.render_mode = render_mode
        self.observation_space = spaces.Box(-1, 1, (3,), np.float32)
        self.action_space = (
            spaces.Tuple((spaces.Discrete(2), spaces.Discrete(2)))
            if action == "tuple"
            else spaces.Discrete(2)
        )
        if not modes:
            self.metadata = {"render_modes": ["human"]}


gym.register("PrimerTestTuple-v0", entry_point=_Env, kwargs={"action": "tuple"})
gym.register("PrimerTestNoRgb-v0", entry_point=_Env, kwargs={"action": "discrete", "modes": False})


def test_lunarlander_is_accepted() -> None:
    info = validate_env("LunarLander-v3")
    assert info.obs_shape == (8,)
    assert (info.action_kind, info.n_actions) == ("discrete", 4)
    assert info.max_episode_steps == 1000


def test_unknown_env_suggests_close_matches() -> None:
    with pytest.raises(PrimerError, match=r"unknown environment 'LunarLandr-v3'.*LunarLander-v3"):
        validate_env("LunarLandr-v3")


def test_env_without_rgb_array_is_refused() -> None:
    with pytest.raises(PrimerError, match=r"PrimerTestNoRgb-v0.*rgb_array"):
        validate_env("PrimerTestNoRgb-v0")


def test_action_space_ppo_cannot_drive_is_refused() -> None:
    with pytest.raises(PrimerError, match=r"PrimerTestTuple-v0.*action space"):
        validate_env("PrimerTestTuple-v0")
