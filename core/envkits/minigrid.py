"""MiniGrid's kit (`minigrid` package): its envs registered on demand, the whole grid as a flat
vector of numbers, success as reaching the goal, and the actions' names.

MiniGrid observes a dict (the agent's 7x7 view as object, colour and state codes, its
direction, a mission text), which an MLP cannot take. The kit shows the agent the whole
grid instead (`FullyObsWrapper`: the agent's cell holds its direction) and what it
carries (object and colour codes, 0 for nothing), each code scaled to [0, 1], flattened:
Markov, small (77 numbers on a 5x5 grid), and replayable like any observation.
"""

from typing import Any

import gymnasium as gym
import numpy as np

from core.errors import PrimerError

from .base import GenericKit

ACTION_NAMES = ("left", "right", "forward", "pickup", "drop", "toggle", "done")
"""Turn left, turn right, move forward, pick up, drop, toggle (open a door), done."""

# The largest object, colour and state codes (minigrid.core.constants), to scale them to [0, 1].
_SCALE = np.array([10.0, 5.0, 3.0], dtype=np.float32)


class FlatGrid(gym.ObservationWrapper):  # type: ignore[type-arg]
    """The fully observed grid and what the agent carries, a flat float32 vector in [0, 1]."""

    def __init__(self, env: Any) -> None:
        super().__init__(env)
        size = int(np.prod(env.observation_space["image"].shape)) + 2
        self.observation_space = gym.spaces.Box(0.0, 1.0, (size,), dtype=np.float32)

    def observation(self, observation: Any) -> np.ndarray:
        from minigrid.core.constants import COLOR_TO_IDX, OBJECT_TO_IDX

        grid = np.asarray(observation["image"], dtype=np.float32) / _SCALE
        held = getattr(self.env.unwrapped, "carrying", None)
        carried = (
            [OBJECT_TO_IDX[held.type] / _SCALE[0], COLOR_TO_IDX[held.color] / _SCALE[1]] if held else [0, 0]
        )
        out = np.concatenate([grid.reshape(-1), np.asarray(carried, dtype=np.float32)])
        flat: np.ndarray = np.clip(out, 0.0, 1.0).astype(np.float32)
        return flat


class MiniGridKit(GenericKit):
    name = "minigrid"
    success_name = "goal reached"
    success_past = "reached the goal"
    task_name = "task"

    def handles(self, env_id: str) -> bool:
        return env_id.startswith("MiniGrid-")

    def prepare(self) -> None:
        try:
            import minigrid  # noqa: F401  (registers the MiniGrid-* ids)
        except ImportError:
            raise PrimerError("MiniGrid envs need the minigrid package: pip install minigrid") from None

    def wrap(self, env: Any) -> Any:
        from minigrid.wrappers import FullyObsWrapper

        return FlatGrid(FullyObsWrapper(env))  # type: ignore[no-untyped-call]

    def success(
        self, env: Any, obs: Any, reward: float, terminated: bool, info: dict[str, Any]
    ) -> bool | None:
        # MiniGrid pays only on reaching the goal (1 - 0.9 * steps / max_steps > 0).
        return bool(terminated and reward > 0)

    def action_name(self, action: int) -> str | None:
        return ACTION_NAMES[action] if 0 <= action < len(ACTION_NAMES) else None
