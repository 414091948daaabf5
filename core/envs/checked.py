"""An env Primer does not ship, held to Gymnasium's contract where Primer relies on it.

A user's env (or one a user's kit wraps) may raise, exit, or answer out of the API: a reset that
is not `(obs, info)`, an observation of another shape or NaN, a reward that is text or infinite.
Each is a one-line `PrimerError` naming the env and the call, at the step it happens, never a
traceback from deep in recording or training, and never a number stored that breaks a reader.
"""

import math
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

from core.common.errors import PrimerError
from core.common.text import shown
from core.envs.kits.guard import MAX_PICTURE, said

MAX_EPISODE_STEPS = 100_000
"""Steps an episode of an env without a time limit of its own runs before it is cut (truncated):
a recording, an evaluation or a preview always ends."""


class GuardedEnv(gym.Wrapper[Any, Any, Any, Any]):
    """An env Primer ships, whose code is trusted but whose settings come from a workspace's
    stored meta: a reset or step that fails on them (a wind of 1e308) is said in one line.
    Only failures are caught: a step costs one call more, no check."""

    def __init__(self, env: gym.Env[Any, Any], env_id: str) -> None:
        super().__init__(env)
        self._name = shown(env_id, 80)

    def _failed(self, call: str, exc: BaseException) -> PrimerError:
        return PrimerError(f"the env {self._name}: {call} failed ({said(exc)})")

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        try:
            return self.env.reset(**kwargs)
        except PrimerError:
            raise
        except (Exception, SystemExit) as exc:
            raise self._failed("reset()", exc) from None

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        try:
            return self.env.step(action)
        except PrimerError:
            raise
        except (Exception, SystemExit) as exc:
            raise self._failed("step()", exc) from None


class CheckedEnv(GuardedEnv):
    def _call(self, call: str, fn: Callable[[], Any]) -> Any:
        """`fn()`, the env's failing or exiting in it said as a failure of `call`."""
        try:
            return fn()
        except PrimerError:
            raise
        except (Exception, SystemExit) as exc:
            raise self._failed(call, exc) from None

    def _wrong(self, call: str, what: str) -> PrimerError:
        return PrimerError(f"the env {self._name}: {call} answered out of Gymnasium's API: {what}")

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        out = self._call("reset()", lambda: self.env.reset(**kwargs))
        if not isinstance(out, tuple) or len(out) != 2 or not isinstance(out[1], dict):
            raise self._wrong("reset()", "it must give (observation, info)")
        return self._observation(out[0], "reset()"), out[1]

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        out = self._call("step()", lambda: self.env.step(action))
        if not isinstance(out, tuple) or len(out) != 5 or not isinstance(out[4], dict):
            raise self._wrong("step()", "it must give (observation, reward, terminated, truncated, info)")
        obs, reward, terminated, truncated, info = out
        try:  # a number, or a 0-d array of one (as some envs give)
            number = not isinstance(reward, bool | str | bytes) and np.asarray(reward).dtype.kind in "iuf"
            value = float(reward) if number and np.ndim(reward) == 0 else math.nan
        except (Exception, SystemExit):
            number, value = False, math.nan
        if not number:
            raise self._wrong("step()", "its reward must be a number")
        if not math.isfinite(value):
            raise self._wrong("step()", f"its reward must be finite, not {shown(repr(reward), 40)}")
        try:
            ended = bool(terminated), bool(truncated)
        except (Exception, SystemExit) as exc:
            raise self._failed("step()'s terminated or truncated", exc) from None
        return self._observation(obs, "step()"), value, ended[0], ended[1], info

    def render(self) -> Any:
        frame = self._call("render()", self.env.render)
        if self.render_mode != "rgb_array":
            return frame
        arr = np.asarray(frame) if isinstance(frame, np.ndarray) else None
        if arr is None or arr.dtype != np.uint8 or arr.ndim != 3 or arr.shape[2] != 3:
            raise self._wrong("render()", "an rgb_array picture is a uint8 array of shape (height, width, 3)")
        if not (0 < arr.shape[0] <= MAX_PICTURE and 0 < arr.shape[1] <= MAX_PICTURE):
            raise self._wrong("render()", f"a picture has 1 to {MAX_PICTURE} pixels a side")
        return arr

    def _observation(self, obs: Any, call: str) -> Any:
        shape = getattr(self.observation_space, "shape", None)
        try:
            arr = np.asarray(obs)
        except (Exception, SystemExit):
            raise self._wrong(call, "its observation is not an array") from None
        if shape is not None and arr.shape != shape:
            raise self._wrong(call, f"its observation has shape {arr.shape}, its space {shape}")
        if arr.dtype.kind not in "biuf":
            raise self._wrong(call, "its observation must be numbers")
        with np.errstate(over="ignore", invalid="ignore"):  # as Primer stores it: float32
            stored = arr.astype(np.float32)
        if not np.isfinite(stored).all():
            raise self._wrong(call, "its observation must be finite numbers float32 can hold")
        return np.array(obs, copy=True)  # an env may hand out its own buffer and change it later
