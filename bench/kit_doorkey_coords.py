"""An experiment's env kit for DoorKey 8x8: the MiniGrid kit's observation with coordinates
appended, loaded the way a user's kit is (`PRIMER_ENVKITS=bench.kit_doorkey_coords`).

The MiniGrid kit shows the grid cell by cell, so "two cells from the key" is a relation between
two one-hot-like patches of 195 numbers, which a reward model learns from a few hundred
comparisons only by phase (docs/doorkey.md, attempt 10). This kit adds, each scaled to [0, 1],
the agent's column, row and facing (one of four), and for the key, the door and the goal their
column and row and their offset from the agent (a key that is carried sits on the agent). The
grid numbers come first and unchanged, so the presets' predicates (which read the carried
object and the open door) still hold.
"""

from typing import Any

import gymnasium as gym
import numpy as np

from core.envs.kits.base import Measure
from core.envs.kits.minigrid import MiniGridKit


class Coordinates(gym.ObservationWrapper):
    """The kit's flat observation, then where the agent, key, door and goal are."""

    EXTRA = 2 + 4 + 3 * 4

    def __init__(self, env: Any) -> None:
        super().__init__(env)
        size = env.observation_space.shape[0] + self.EXTRA
        self.observation_space = gym.spaces.Box(0.0, 1.0, (size,), dtype=np.float32)

    def observation(self, observation: Any) -> np.ndarray:
        u: Any = self.env.unwrapped
        span = np.array([u.width - 1, u.height - 1], dtype=np.float32)
        agent = np.asarray(u.agent_pos, dtype=np.float32)
        facing = np.zeros(4, dtype=np.float32)
        facing[int(u.agent_dir)] = 1.0
        where = {"key": agent, "door": agent, "goal": agent}
        for j in range(u.height):
            for i in range(u.width):
                cell = u.grid.get(i, j)
                if cell is not None and cell.type in where:
                    where[cell.type] = np.array([i, j], dtype=np.float32)
        extra = [agent / span, facing]
        for name in ("key", "door", "goal"):
            extra += [where[name] / span, (where[name] - agent + span) / (2 * span)]
        out = np.concatenate([np.asarray(observation, dtype=np.float32), *extra])
        flat: np.ndarray = np.clip(out, 0.0, 1.0).astype(np.float32)
        return flat


class CoordinatesKit(MiniGridKit):
    prefixes = ("MiniGrid-DoorKey-8x8",)

    def wrap(self, env: Any) -> Any:
        return Coordinates(super().wrap(env))

    def measures(self) -> dict[str, Measure]:
        # The grid's measures read the grid numbers, which come first and unchanged.
        return {name: _on_grid(m) for name, m in super().measures().items()}


def _on_grid(measure: Measure) -> Measure:
    def on_grid(obs: np.ndarray) -> np.ndarray:
        return measure(np.atleast_2d(obs)[:, : -Coordinates.EXTRA])

    return on_grid


KIT = CoordinatesKit
