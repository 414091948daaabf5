"""Which Gymnasium environments Primer can work with, and how to make them.

Primer needs three things of an env: pictures (`rgb_array`), a flat vector
observation for goal discriminators, and an action space PPO can drive. Checking
them up front turns a deep stack trace later into one clear sentence now.
"""

import difflib
import functools
import inspect
import math
import os
import warnings
from dataclasses import dataclass
from typing import Any, Protocol

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.wrappers import TimeLimit

from core.common.errors import PrimerError
from core.common.text import quoted, shown

# Pictures are only ever rgb_array renders. Without these, SDL (under pygame's renderers, e.g.
# CartPole's) probes for a display and a sound server, and on a machine without them writes
# "XDG_RUNTIME_DIR is invalid" over the app's screen.
for _name in ("SDL_VIDEODRIVER", "SDL_AUDIODRIVER"):
    os.environ.setdefault(_name, "dummy")

MAX_OBS_SIZE = 4096
MAX_ACTIONS = 4096
"""The most discrete actions Primer handles: a policy's last layer and a discriminator's one-hot
action features grow with them, and every preview menu lists them."""


class EnvSource(Protocol):
    """Anything that names an env: a workspace, or an `EnvRef` where there is none (a Ray
    worker)."""

    @property
    def env_id(self) -> str: ...

    @property
    def env_kwargs(self) -> dict[str, Any]: ...


@dataclass(frozen=True)
class EnvRef:
    """An env id and its keyword arguments, without a workspace."""

    env_id: str
    env_kwargs: dict[str, Any]


@dataclass(frozen=True)
class EnvInfo:
    """What Primer knows about a validated environment."""

    env_id: str
    obs_shape: tuple[int, ...]
    action_kind: str  # "discrete" or "box"
    n_actions: int  # number of discrete actions, or the Box dimension
    max_episode_steps: int | None


def check_env_id(env_id: Any, kwargs: Any = None) -> None:
    """Refuse an env id Gymnasium would act on beyond looking it up: `module:Env` imports
    `module` (a workspace's stored id must never run code), and unregistered ids. The env's kit
    may register its ids first (a known package, chosen by the id's name). Settings are a JSON
    object of plain values (`_plain_setting`)."""
    if not _known(env_id):
        raise PrimerError(f"{env_id!r} is not a registered Gymnasium environment id")
    if kwargs is not None and (not isinstance(kwargs, dict) or not all(isinstance(k, str) for k in kwargs)):
        raise PrimerError(f"env settings must be a JSON object, not {shown(repr(kwargs), 200)}")
    if "render_mode" in (kwargs or {}):
        raise PrimerError("the env setting 'render_mode' is Primer's to choose (it draws each frame itself)")
    for key, value in (kwargs or {}).items():
        if not _plain_setting(value):
            raise PrimerError(
                f"env setting {quoted(key, 80)} is {shown(repr(value), 80)}: a setting is a finite"
                " number, true or false, printable text of at most 200 characters, null, or a short"
                " list of those"
            )


def _plain_setting(value: Any, nested: bool = False) -> bool:
    if value is None or isinstance(value, bool):
        return True
    if isinstance(value, int):
        return abs(value) < 2**63
    if isinstance(value, float):
        return math.isfinite(value)
    if isinstance(value, str):
        return len(value) <= 200 and value.isprintable()
    if isinstance(value, list) and not nested:
        return len(value) <= 100 and all(_plain_setting(v, True) for v in value)
    return False


def check_setting_types(env_id: str, kwargs: dict[str, Any]) -> None:
    """Each setting of the type of its parameter's default in the env's constructor, where it
    has one: an env takes `"enable_wind": "no"` as true, or fails deep inside on `"size": 8.5`."""
    if not kwargs:
        return
    params = _constructor_defaults(env_id)
    for key, value in kwargs.items():
        default = params.get(key, inspect.Parameter.empty)
        if default is inspect.Parameter.empty or default is None:
            continue
        if isinstance(default, bool):
            ok = isinstance(value, bool)
        elif isinstance(default, int):
            ok = isinstance(value, int) and not isinstance(value, bool)
        elif isinstance(default, float):
            ok = isinstance(value, int | float) and not isinstance(value, bool)
        elif isinstance(default, str):
            ok = isinstance(value, str)
        else:
            continue
        if not ok:
            raise PrimerError(
                f"env setting {quoted(key, 80)} is {shown(repr(value), 80)}, where {env_id} takes"
                f" {type(default).__name__} (its default is {shown(repr(default), 40)})"
            )


@functools.cache
def _constructor_defaults(env_id: str) -> dict[str, Any]:
    """The env constructor's parameters with a default, by name (none known: empty)."""
    try:
        creator = gym.envs.registration.load_env_creator(gym.spec(env_id).entry_point)  # type: ignore[arg-type]
        params = inspect.signature(creator).parameters.values()
    except (Exception, SystemExit):  # a constructor that hides its signature: nothing to compare
        return {}
    return {p.name: p.default for p in params if p.default is not inspect.Parameter.empty}


def make_env(env_id: str, kwargs: dict[str, Any] | None = None, render: bool = False) -> gym.Env[Any, Any]:
    """A fresh env as its kit presents it; `render=True` gives an `rgb_array` one for pictures."""
    check_env_id(env_id, kwargs)
    check_setting_types(env_id, kwargs or {})
    kit = _kit(env_id)
    if (check_settings := getattr(kit, "check_settings", None)) is not None:  # optional for a kit
        check_settings(dict(kwargs or {}))
    shipped = _shipped(kit)
    # Gymnasium's own checker of a user's env warns in colour on the terminal; `CheckedEnv`
    # checks what Primer relies on instead, in Primer's words.
    checker = {} if shipped else {"disable_env_checker": True}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            env = gym.make(
                env_id, render_mode="rgb_array" if render else None, **{**(kwargs or {}), **checker}
            )
    except PrimerError:
        raise
    except (Exception, SystemExit) as exc:  # an env's constructor can refuse its settings in any way
        first = (str(exc).splitlines() or [type(exc).__name__])[0][:300]
        raise PrimerError(
            f"cannot create {env_id} with the settings {str(kwargs or {})[:200]}: {first}"
        ) from None
    from core.envs.checked import MAX_EPISODE_STEPS, CheckedEnv, GuardedEnv

    # A user's env, or a user's kit's, is held to the API where it is used; a shipped one's
    # failures on its stored settings are said. Every episode is cut at the bound whatever the
    # spec or the settings say: a kit's wrapper may hide the env's own limit, and a stored
    # setting (MiniGrid's max_steps of 1e9) may put it past any recording's end.
    guard = GuardedEnv if shipped else CheckedEnv
    return TimeLimit(guard(kit.wrap(env), env_id), MAX_EPISODE_STEPS)


def usable_env(env_id: str, kwargs: dict[str, Any] | None = None) -> gym.Env[Any, Any]:
    """`make_env`, reset once: some settings are refused only by the reset (LunarLander's
    wind_power of 1e308), and a command checks them before it claims a seed or writes."""
    env = make_env(env_id, kwargs)
    try:
        env.reset(seed=0)
    except BaseException:
        env.close()
        raise
    return env


def _shipped(kit: Any) -> bool:
    from core.envs.kits.registry import built_in

    return any(kit is k for k in built_in())


def _known(env_id: Any) -> bool:
    """A plain registered id (no `module:` part), after its kit has had the chance to register it."""
    if not isinstance(env_id, str) or ":" in env_id:
        return False
    if env_id not in gym.envs.registry:
        _kit(env_id).prepare()
    return env_id in gym.envs.registry


def _kit(env_id: str) -> Any:
    from core.envs.kits import kit_for

    return kit_for(env_id)


def validate_env(env_id: str, kwargs: dict[str, Any] | None = None) -> EnvInfo:
    """Check `env_id` is usable by Primer or raise a `PrimerError` that says why."""
    if not _known(env_id):
        close = difflib.get_close_matches(env_id, list(gym.envs.registry), n=3, cutoff=0.5)
        hint = f"; did you mean {', '.join(close)}?" if close else ""
        raise PrimerError(f"unknown environment {env_id!r}{hint}")
    try:
        env = make_env(env_id, kwargs)
    except Exception as exc:  # an env's constructor can fail in many ways
        raise PrimerError(f"cannot create environment {env_id!r}: {exc}") from None
    try:
        modes = env.metadata.get("render_modes", [])
        if "rgb_array" not in modes:
            raise PrimerError(
                f"environment {env_id!r} has no 'rgb_array' render mode (it offers "
                f"{modes or 'none'}), so its frames cannot be shown for labelling"
            )
        obs_space = env.observation_space
        if not isinstance(obs_space, spaces.Box) or int(np.prod(obs_space.shape)) > MAX_OBS_SIZE:
            raise PrimerError(
                f"environment {env_id!r} has observation space {obs_space}; Primer's goal "
                f"discriminators and policies need a Box of at most {MAX_OBS_SIZE} numbers. Give the "
                "env a kit whose wrap() turns its observations into one (README, 'Any environment: "
                "env kits'), e.g. with gymnasium.wrappers.FlattenObservation"
            )
        act = env.action_space
        if isinstance(act, spaces.Discrete):
            kind, n = "discrete", int(act.n)
            if not 1 <= n <= MAX_ACTIONS:
                raise PrimerError(
                    f"environment {env_id!r} has {n} actions; Primer handles 1 to {MAX_ACTIONS}"
                )
            if int(act.start) != 0:  # SB3's PPO acts 0..n-1, as Primer's menus and stores do
                raise PrimerError(
                    f"environment {env_id!r} numbers its actions from {int(act.start)}; Primer's PPO"
                    " acts from 0: give the env a kit whose wrap() renumbers them (README, 'Any"
                    " environment: env kits')"
                )
        elif isinstance(act, spaces.Box) and len(act.shape) == 1:
            kind, n = "box", int(act.shape[0])
        else:
            raise PrimerError(
                f"environment {env_id!r} has action space {act}; Primer's PPO drives "
                "Discrete or one-dimensional Box actions"
            )
        from core.envs.checked import MAX_EPISODE_STEPS

        # The env's own limit (none: None), not the bound `make_env` cuts every episode at: its
        # spec's, or one it keeps instead of Gymnasium's TimeLimit (MiniGrid's max_steps).
        spec = env.env.spec if isinstance(env, TimeLimit) else env.spec  # inside `make_env`'s bound
        steps = (spec.max_episode_steps if spec else None) or getattr(env.unwrapped, "max_steps", None)
        limit = min(int(steps), MAX_EPISODE_STEPS) if isinstance(steps, int | float) and steps > 0 else None
        return EnvInfo(env_id, tuple(obs_space.shape), kind, n, limit)
    finally:
        env.close()


_SPACES: dict[tuple[str, str], spaces.Space[Any]] = {}


def action_space_of(env_id: str, kwargs: dict[str, Any] | None = None) -> spaces.Space[Any]:
    """The env's action space (made once per id and settings)."""
    import json

    key = (env_id, json.dumps(kwargs or {}, sort_keys=True))
    if key not in _SPACES:
        env = make_env(env_id, kwargs)
        _SPACES[key] = env.action_space
        env.close()
    return _SPACES[key]


def as_actions(actions: Any, space: spaces.Space[Any]) -> np.ndarray:
    """Actions as stored: one int64 per step for Discrete, float32 rows for Box (also when
    there are none, so an empty prefix still joins with the steps after it)."""
    if isinstance(space, spaces.Discrete):
        return np.asarray(actions, dtype=np.int64).reshape(-1)
    shape = space.shape or ()
    return as_float32(actions, "actions").reshape(-1, *shape)


F32_MAX = float(np.finfo(np.float32).max)


def as_float32(values: Any, what: str) -> np.ndarray:
    """`values` as float32, or a PrimerError if any is not a finite number float32 can hold (a
    cast would make it inf, with a warning on stderr)."""
    try:
        wide = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):  # text, objects, rows of unequal lengths
        raise PrimerError(f"{what} must be numbers, in rows of one length each") from None
    if not np.all(np.abs(wide) <= F32_MAX):  # NaN compares false too
        raise PrimerError(f"{what} must be finite numbers within float32's range")
    return wide.astype(np.float32)


def join_actions(first: np.ndarray, then: np.ndarray) -> np.ndarray:
    """`first` then `then`, where either may be an empty array of the wrong shape."""
    if len(first) == 0:
        return np.array(then)
    if len(then) == 0:
        return np.array(first)
    return np.concatenate([first, then])
