"""MiniGrid's kit (`minigrid` package): its envs registered on demand, the whole grid and the
agent's own view as a flat vector of numbers, success as reaching the goal, and the actions'
names.

MiniGrid observes a dict (the agent's 7x7 view as object, colour and state codes, its
direction, a mission text), which an MLP cannot take. The kit shows the whole grid from above
(as `FullyObsWrapper` encodes it: the agent's cell holds its direction), what the agent
carries (object and colour codes, 0 for nothing), whether a door is open (1 or 0), then the
agent's 7x7 view (the cells ahead of it, turned so that ahead is always up), each code scaled
to [0, 1], flattened: Markov, small (225 numbers on a 5x5 grid), and replayable like any
observation. The carried object and the open door say in one place what a goal such as
"holding the key" or "the door is open" is about, wherever the key and door are. The view
says what is ahead in the same numbers wherever the agent stands: from the grid alone a
policy learned no way to the key on the 8x8 grid (its most likely action was the same in
every state), with the view it walks to it (docs/doorkey.md, attempt 27).
"""

from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from core.common.errors import PrimerError
from core.common.text import shown

from .base import Controller, GenericKit, Measure

VIEW = 7
"""The side of the agent's view (MiniGrid's default `agent_view_size`)."""
VIEW_NUMBERS = VIEW * VIEW * 3
MAX_GRID_CELLS = (4096 - 3 - VIEW_NUMBERS) // 3
"""Cells of the largest grid: three numbers each, beside the carried object, the door and the
view, within the 4,096 an observation may hold."""

if TYPE_CHECKING:
    from core.envs.kits.study import Study

ACTION_NAMES = ("left", "right", "forward", "pickup", "drop", "toggle", "done")
"""Turn left, turn right, move forward, pick up, drop, toggle (open a door), done."""

# The largest object, colour and state codes (minigrid.core.constants), to scale them to [0, 1].
_SCALE = np.array([10.0, 5.0, 3.0], dtype=np.float32)


class FlatGrid(gym.ObservationWrapper):
    """The fully observed grid, what the agent carries, whether a door is open, and the agent's
    own view: a flat float32 vector in [0, 1]. It wraps the env as MiniGrid makes it, whose
    observation's image is the agent's view, and encodes the whole grid as `FullyObsWrapper`
    does."""

    def __init__(self, env: Any) -> None:
        super().__init__(env)
        u: Any = env.unwrapped
        view = env.observation_space["image"].shape
        if tuple(view) != (VIEW, VIEW, 3):
            raise PrimerError(f"Primer's MiniGrid kit shows a {VIEW}x{VIEW} view, not {view}")
        size = u.width * u.height * 3 + 3 + VIEW_NUMBERS
        self.observation_space = gym.spaces.Box(0.0, 1.0, (size,), dtype=np.float32)

    def observation(self, observation: Any) -> np.ndarray:
        from minigrid.core.constants import COLOR_TO_IDX, OBJECT_TO_IDX

        u: Any = self.env.unwrapped
        full = u.grid.encode()
        full[u.agent_pos[0]][u.agent_pos[1]] = np.array(
            [OBJECT_TO_IDX["agent"], COLOR_TO_IDX["red"], u.agent_dir]
        )
        grid = np.asarray(full, dtype=np.float32) / _SCALE
        held = getattr(u, "carrying", None)
        carried = (
            [OBJECT_TO_IDX[held.type] / _SCALE[0], COLOR_TO_IDX[held.color] / _SCALE[1]] if held else [0, 0]
        )
        door_open = float(any(c is not None and c.type == "door" and c.is_open for c in u.grid.grid))
        view = np.asarray(observation["image"], dtype=np.float32) / _SCALE
        out = np.concatenate(
            [grid.reshape(-1), np.asarray([*carried, door_open], dtype=np.float32), view.reshape(-1)]
        )
        flat: np.ndarray = np.clip(out, 0.0, 1.0).astype(np.float32)
        return flat


# Object codes (minigrid.core.constants.OBJECT_TO_IDX) as the flat grid scales them.
_AGENT, _KEY, _DOOR, _GOAL = (code / _SCALE[0] for code in (10, 5, 4, 8))


def distance_to(code: float) -> Measure:
    """Cells the agent is from the object of `code` (Manhattan, on the flat grid of a square
    DoorKey-like grid): 0 when it stands on it or carries it, so that none is on the grid."""

    def measure(obs: np.ndarray) -> np.ndarray:
        obs = np.atleast_2d(obs)
        side = round(float(np.sqrt(max(0, obs.shape[1] - 3 - VIEW_NUMBERS) / 3)))
        if side * side * 3 + 3 + VIEW_NUMBERS != obs.shape[1]:
            raise PrimerError(
                f"a distance on the grid needs a square grid and a {VIEW}x{VIEW} view, not"
                f" {obs.shape[1]} numbers"
            )
        kinds = obs[:, : side * side * 3 : 3].reshape(len(obs), side, side)  # [x, y] as the grid encodes it
        out = np.zeros(len(obs), dtype=np.float64)
        for n, cells in enumerate(kinds):
            agent, there = np.argwhere(cells == _AGENT), np.argwhere(cells == code)
            if len(agent) and len(there):
                out[n] = float(np.abs(there - agent[0]).sum(axis=1).min())
        return out

    return measure


_DIRS = ((1, 0), (0, 1), (-1, 0), (0, -1))  # MiniGrid's directions 0-3: right, down, left, up
LEFT, RIGHT, FORWARD, PICKUP, TOGGLE = 0, 1, 2, 3, 5


def planner(env: Any, obs: np.ndarray) -> int:
    """A scripted controller for key-and-door grids: to the key and pick it up while the door is
    locked, then to the door and open it, then to the goal, each by a shortest path (breadth
    first over the cells it can enter). It reads the grid, not the observation."""
    u = env.unwrapped
    cells = [(i, j, u.grid.get(i, j)) for j in range(u.height) for i in range(u.width)]
    doors = [c for c in cells if c[2] is not None and c[2].type == "door"]
    keys = [c for c in cells if c[2] is not None and c[2].type == "key"]
    locked = any(d[2].is_locked for d in doors)
    shut = [d for d in doors if not d[2].is_open]
    if locked and u.carrying is None and keys:
        target, act = keys[0][:2], PICKUP
    elif shut:
        target, act = shut[0][:2], TOGGLE
    else:
        goals = [c for c in cells if c[2] is not None and c[2].type == "goal"]
        if not goals:
            return FORWARD
        target, act = goals[0][:2], FORWARD
    return _step_towards(u, (int(u.agent_pos[0]), int(u.agent_pos[1])), int(u.agent_dir), target, act)


def _step_towards(u: Any, pos: tuple[int, int], facing: int, target: tuple[int, int], act: int) -> int:
    """The action that moves along a shortest path until `target` is the cell ahead, then `act`
    (FORWARD onto a goal)."""
    from collections import deque

    def free(c: tuple[int, int]) -> bool:
        cell = u.grid.get(*c)
        return cell is None or cell.can_overlap()

    # Breadth first over cells the agent can stand on; stop at a cell next to the target.
    prev: dict[tuple[int, int], tuple[int, int] | None] = {pos: None}
    queue = deque([pos])
    end = None
    while queue:
        c = queue.popleft()
        if abs(c[0] - target[0]) + abs(c[1] - target[1]) == 1:
            end = c
            break
        for dx, dy in _DIRS:
            n = (c[0] + dx, c[1] + dy)
            if n not in prev and 0 <= n[0] < u.width and 0 <= n[1] < u.height and free(n):
                prev[n] = c
                queue.append(n)
    if end is None:
        return LEFT  # nowhere to go: look around
    path = [end]
    while prev[path[-1]] is not None:
        path.append(prev[path[-1]])  # type: ignore[arg-type]
    path.reverse()
    nxt = path[1] if len(path) > 1 else target
    want = _DIRS.index((nxt[0] - pos[0], nxt[1] - pos[1]))
    if want != facing:
        return RIGHT if (want - facing) % 4 == 1 else LEFT
    return act if nxt == target else FORWARD


class MiniGridKit(GenericKit):
    name = "minigrid"
    success_name = "goal reached"
    success_past = "reached the goal"
    task_name = "task"
    prefixes = ("MiniGrid-",)

    def prepare(self) -> None:
        try:
            import minigrid  # noqa: F401  (registers the MiniGrid-* ids)
        except ImportError:
            raise PrimerError("MiniGrid envs need the minigrid package: pip install minigrid") from None

    def check_settings(self, settings: dict[str, Any]) -> None:
        # A grid is allocated when the env is made: a stored `size` of 20000 takes gigabytes.
        size = settings.get("size")
        width, height = (size, size) if size is not None else (settings.get("width"), settings.get("height"))
        sides = [v for v in (width, height) if isinstance(v, int) and not isinstance(v, bool)]
        cells = sides[0] * sides[1] if len(sides) == 2 else max((v * v for v in sides), default=0)
        if cells > MAX_GRID_CELLS:
            raise PrimerError(
                f"a MiniGrid grid of {shown(str(width), 20)}x{shown(str(height), 20)} cells is more"
                f" than the {MAX_GRID_CELLS:,} Primer's observations hold; give a smaller size"
            )

    def wrap(self, env: Any) -> Any:
        return FlatGrid(env)

    def success(
        self, env: Any, obs: Any, reward: float, terminated: bool, info: dict[str, Any]
    ) -> bool | None:
        # MiniGrid pays only on reaching the goal (1 - 0.9 * steps / max_steps > 0).
        return bool(terminated and reward > 0)

    def action_name(self, action: int) -> str | None:
        return ACTION_NAMES[action] if 0 <= action < len(ACTION_NAMES) else None

    def controllers(self) -> dict[str, Controller]:
        return {"minigrid-planner": planner}

    def measures(self) -> dict[str, Measure]:
        return {
            "key_distance": distance_to(_KEY),
            "door_distance": distance_to(_DOOR),
            "goal_distance": distance_to(_GOAL),
        }

    def discriminator_fit(self) -> dict[str, Any]:
        # A grid's goal is a relation between cells ("next to the key"): fitted on 200 labels
        # (one gradient step an epoch) it sits on a plateau for more than the default's 40
        # epochs, and stopped there it knows only the phase (`near`: held-out accuracy 0.97, ECE
        # 0.23; `key` 0.83). Run on, both reach 0.99-1.00 (docs/doorkey.md, attempt 20).
        # Its observation is already in [0, 1], and a cell set in few frames would be scaled
        # up past the one component a goal is about (docs/doorkey.md, attempts 22-24).
        return {"patience": 400, "max_epochs": 4000, "normalize": False}

    def task_ppo(self) -> dict[str, Any]:
        # rl-zoo's MiniGrid settings (8 envs x 128 steps, 10 epochs, gamma 0.99): on the env's own
        # reward they reach the goal of DoorKey-5x5 on 0.98 [0.90, 1.00] of unseen seeds after
        # 200k steps, where the generic whole-task settings (16 x 1,024 steps, gamma 0.999) reach
        # it 0 times (docs/doorkey.md). The generic absorbing end and starts along demonstrations.
        return super().task_ppo() | MINIGRID_PPO

    def case_study(self) -> "Study":
        """DoorKey: `key` (holding it) labelled on random episodes, `fetch` trained on it; `open`
        (the door open) labelled on episodes of `fetch`, `unlock` trained on it; scripted
        demonstrations with the two and single turns and steps, five steps a choice; `reach`
        (the goal square) learned from them. The env pays only at the goal, so the scripted
        judge looks ahead with the planner, as a person sees progress the reward does not pay."""
        return self._doorkey("doorkey", "MiniGrid-DoorKey-5x5-v0", "minigrid-doorkey", "5x5")

    def case_studies(self) -> "tuple[Study, ...]":
        """DoorKey on the 5x5 grid (`doorkey`) and on the 8x8 grid (`doorkey-8x8`), whose own
        reward PPO has not learned from in 1M steps (docs/doorkey.md), and on the 8x8 grid as a
        curriculum of goals (`doorkey-8x8-curriculum`)."""
        return (
            self.case_study(),
            self._doorkey(
                "doorkey-8x8", "MiniGrid-DoorKey-8x8-v0", "minigrid-doorkey-8x8", "8x8", judge="judge"
            ),
            self._curriculum(
                "doorkey-8x8-curriculum", "MiniGrid-DoorKey-8x8-v0", "minigrid-doorkey-8x8", "8x8"
            ),
        )

    def _curriculum(self, name: str, env_id: str, presets: str, grid: str) -> "Study":
        """DoorKey as a curriculum of goals, each primitive an option that ends at its goal and
        trained from where the one before ends: `key` labelled on random episodes, `fetch` on
        it; `open` labelled on episodes of `fetch`, `unlock` trained after it; `goal` (the goal
        square) labelled on episodes of `fetch` then `unlock`, `finish` trained after them; the
        task a policy over the three on the reward learned from the demonstrations."""
        from dataclasses import replace

        from core.envs.kits.study import Stage

        return replace(
            self._doorkey(name, env_id, presets, grid, judge="judge"),
            stages=(Stage(("key",)), Stage(("open",), on="fetch"), Stage(("goal",), on="unlock")),
            primitives={"fetch": "key", "unlock": "open", "finish": "goal"},
            about=f"MiniGrid DoorKey {grid} as a curriculum: fetch, unlock and finish as options, the task"
            " over them",
            ends_at_goal=True,
            after={"unlock": "fetch", "finish": "unlock"},
            task_over=("fetch", "unlock", "finish"),
            settings=DOORKEY_SETTINGS | {"primitive_steps": 300_000, "ppo": dict(MINIGRID_PPO)},
        )

    @staticmethod
    def _doorkey(name: str, env_id: str, presets: str, grid: str, judge: str = "reach") -> "Study":
        from core.envs.kits.study import Stage, Study

        return Study(
            name=name,
            env_id=env_id,
            presets=presets,
            stages=(Stage(("key",)), Stage(("open",), on="fetch")),
            primitives={"fetch": "key", "unlock": "open"},
            plan=f"{presets}:reach",
            task="reach",
            about=f"MiniGrid DoorKey {grid}: fetch the key, unlock the door, reach the goal square",
            segment=5,
            repeats=(0, 1, 2),
            judge_plan=f"{presets}:{judge}",
            settings=DOORKEY_SETTINGS,
        )


MINIGRID_PPO = {
    "n_envs": 8,
    "n_steps": 128,
    "batch_size": 64,
    "n_epochs": 10,
    "gamma": 0.99,
    "gae_lambda": 0.95,
    "ent_coef": 0.0,
    "learning_rate": 2.5e-4,
}
"""rl-zoo's PPO settings for MiniGrid."""

DOORKEY_SETTINGS = {
    "labels": 200,
    "primitive_steps": 100_000,
    "candidates": 1,
    "task_steps": 400_000,
    "task_rounds": 4,
}
"""DoorKey's budgets (docs/doorkey.md, attempt 7): 200 labels a goal, the goal primitives at one
PPO run of 100k steps (they hold a goal on 0.2 of steps at most, yet open the menu's way to the
door), `reach` at 400k steps in 4 rounds (200k left it at 0-43% on seeds where 400k reached
72-100%)."""

KIT = MiniGridKit
