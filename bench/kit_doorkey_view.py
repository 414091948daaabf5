"""An experiment's env kit for DoorKey 8x8: the MiniGrid kit's observation with the agent's own
view appended, loaded the way a user's kit is (`PRIMER_ENVKITS=bench.kit_doorkey_view`).

The MiniGrid kit shows the whole grid cell by cell from above, so "a wall ahead" is a relation
between the agent's cell, its facing and a neighbouring cell, different at each of the grid's
places. MiniGrid's own observation is the agent's view: the 7x7 cells in front of it, turned so
that ahead is always up, where "a wall ahead" is always the same inputs. This kit appends that
view (object, colour and state codes scaled as the grid's are). The grid numbers come first and
unchanged, so the presets' predicates and the kit's measures still hold.
"""

from typing import Any

import gymnasium as gym
import numpy as np

from core.envs.kits.base import Measure
from core.envs.kits.minigrid import _SCALE, MiniGridKit


class AgentView(gym.ObservationWrapper):
    """The kit's flat observation, then the agent's 7x7 view, flat."""

    EXTRA = 7 * 7 * 3

    def __init__(self, env: Any) -> None:
        super().__init__(env)
        size = env.observation_space.shape[0] + self.EXTRA
        self.observation_space = gym.spaces.Box(0.0, 1.0, (size,), dtype=np.float32)

    def observation(self, observation: Any) -> np.ndarray:
        u: Any = self.env.unwrapped
        view = np.asarray(u.gen_obs()["image"], dtype=np.float32) / _SCALE
        out = np.concatenate([np.asarray(observation, dtype=np.float32), view.reshape(-1)])
        flat: np.ndarray = np.clip(out, 0.0, 1.0).astype(np.float32)
        return flat


class AgentViewKit(MiniGridKit):
    prefixes = ("MiniGrid-DoorKey-8x8",)

    def wrap(self, env: Any) -> Any:
        return AgentView(super().wrap(env))

    def measures(self) -> dict[str, Measure]:
        # The grid's measures read the grid numbers, which come first and unchanged.
        return {name: _on_grid(m) for name, m in super().measures().items()}


def _on_grid(measure: Measure) -> Measure:
    def on_grid(obs: np.ndarray) -> np.ndarray:
        return measure(np.atleast_2d(obs)[:, : -AgentView.EXTRA])

    return on_grid


KIT = AgentViewKit
