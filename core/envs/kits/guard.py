"""A user's kit, held to the kit protocol: whatever one of its methods does (fails, exits,
answers with the wrong type), the caller gets a one-line `PrimerError` naming the kit and the
method, or an answer of the protocol's type; never a traceback from deep in Primer.
"""

import math
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

from core.common.errors import PrimerError
from core.common.text import quoted, shown

from .base import EnvKit
from .study import Stage, Study

TEXTS = ("name", "success_name", "success_past", "task_name")
"""A kit's words, which Primer prints and formats."""
MAX_PICTURE = 4096
"""Pixels on a side of a thumbnail a kit draws (previews are 240 wide)."""


class Guarded:
    """A user's kit whose every method failing (in any way: a bug, `sys.exit`) or answering out
    of its protocol is a one-line `PrimerError` naming the kit and the method."""

    def __init__(self, kit: EnvKit) -> None:
        self._kit = kit

    def __getattr__(self, attr: str) -> Any:
        try:
            value = getattr(self._kit, attr)
        except AttributeError:
            raise
        except (Exception, SystemExit) as exc:  # a property of a user's kit can fail too
            raise PrimerError(
                f"the env kit '{name_of(self._kit)}': its {attr} failed ({said(exc)})"
            ) from None
        if attr in TEXTS:  # a str subclass could act up where it is formatted: plain text only
            if not isinstance(value, str):
                raise PrimerError(f"the env kit '{name_of(self._kit)}': its {attr} is not text")
            return shown(str.__str__(value), 80)
        if not callable(value) or attr.startswith("_"):
            return value
        where = f"the env kit '{name_of(self._kit)}': {attr}()"
        return guarded_call(value, where, ANSWERS.get(attr))


def guarded_call(
    fn: Callable[..., Any], where: str, answer: Callable[[Any, str], Any] | None = None
) -> Callable[..., Any]:
    """`fn` whose failure is a `PrimerError` saying `where`, its result passed through `answer`
    (which checks it against the protocol and gives it as Primer uses it)."""

    def call(*args: Any, **kwargs: Any) -> Any:
        try:
            result = fn(*args, **kwargs)
            return answer(result, where) if answer else result
        except PrimerError:
            raise
        except KeyboardInterrupt:
            raise
        except BaseException as exc:  # a user's kit may raise anything, even past Exception
            raise PrimerError(f"{where} failed ({said(exc)})") from None

    return call


def _kit_part(where: str) -> str:
    """ "the env kit 'k'" of "the env kit 'k': method()"."""
    return where.rsplit(": ", 1)[0]


def _wrong(where: str, what: str) -> PrimerError:
    return PrimerError(f"{where} answered out of the kit protocol: it must give {what}")


def _yes_no(value: Any, where: str) -> bool:
    """True or False (numpy's too, or 0 and 1): `"no"` or NaN would read as yes."""
    if isinstance(value, bool | np.bool_) or (type(value) is int and value in (0, 1)):
        return bool(value)
    raise _wrong(where, "True or False")


def _yes_no_or_none(value: Any, where: str) -> bool | None:
    if value is None:
        return None
    if isinstance(value, bool | np.bool_) or (type(value) is int and value in (0, 1)):
        return bool(value)
    raise _wrong(where, "True, False or None")


def _words_or_none(value: Any, where: str) -> str | None:
    if value is None:
        return None
    if not isinstance(value, str):
        raise _wrong(where, "text or None")
    return shown(str.__str__(value), 40)


def _focus(value: Any, where: str) -> tuple[float, float] | None:
    if value is None:
        return None
    if isinstance(value, str | bytes) or not hasattr(value, "__len__") or len(value) != 2:
        raise _wrong(where, "a point (x, y) or None")
    try:
        x, y = float(value[0]), float(value[1])
    except (TypeError, ValueError, OverflowError):
        raise _wrong(where, "a point (x, y) of numbers or None") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise _wrong(where, "a point (x, y) of finite numbers or None")
    return x, y


def _controllers(value: Any, where: str) -> dict[str, Callable[..., Any]]:
    return _by_name(value, where, "controller", lambda fn, label: fn)


def _measures(value: Any, where: str) -> dict[str, Callable[[np.ndarray], np.ndarray]]:
    return _by_name(value, where, "measure", _checked_measure)


def _by_name(
    value: Any, where: str, kind: str, checked: Callable[[Callable[..., Any], str], Callable[..., Any]]
) -> dict[str, Callable[..., Any]]:
    """A kit's dict of callables by name, each guarded where it is called (and its answer
    `checked`, given the label that names it)."""
    if not isinstance(value, dict):
        raise _wrong(where, f"a dict of {kind}s by name")
    out = {}
    for name, fn in value.items():
        if not isinstance(name, str) or not callable(fn):
            raise _wrong(where, f"a dict of {kind}s (callables) by name (text)")
        label = f"{_kit_part(where)}: its {kind} {quoted(name, 40)}"
        out[str.__str__(name)] = checked(guarded_call(fn, label), label)
    return out


def _checked_measure(measure: Callable[[np.ndarray], Any], where: str) -> Callable[[np.ndarray], np.ndarray]:
    """`measure` whose answer must be one finite number for each row it was given; it reads a
    read-only copy, so a measure that writes to what it is given changes nothing it is asked."""

    def call(obs: np.ndarray) -> np.ndarray:
        given = np.array(obs, copy=True)
        given.flags.writeable = False
        value = measure(given)
        try:  # a user's objects may fail in any way as they are made numbers
            out = np.asarray(value, dtype=np.float64)
        except KeyboardInterrupt:
            raise
        except BaseException:
            raise _wrong(where, "one number a row") from None
        if out.shape != (len(obs),):
            raise _wrong(where, f"{len(obs)} numbers, one a row, not an array of shape {out.shape}")
        if not np.isfinite(out).all():
            raise _wrong(where, "finite numbers (it gave NaN or an infinity)")
        return out

    return call


def _settings(value: Any, where: str) -> dict[str, Any]:
    # The values are checked by `PPOConfig`'s loader, which names each field it refuses.
    return _named_settings(value, where, "PPO")


def _fit_settings(value: Any, where: str) -> dict[str, Any]:
    # The values are checked by the discriminator settings' loader, as `--fit` is.
    return _named_settings(value, where, "discriminator")


def _named_settings(value: Any, where: str, what: str) -> dict[str, Any]:
    if not isinstance(value, dict) or not all(isinstance(k, str) for k in value):
        raise _wrong(where, f"a dict of {what} settings by name")
    return {str.__str__(k): v for k, v in value.items()}


def _env(value: Any, where: str) -> Any:
    if not isinstance(value, gym.Env):
        raise _wrong(where, "a Gymnasium env")
    return value


def _study(value: Any, where: str) -> Study:
    if not isinstance(value, Study):
        raise _wrong(where, "a core.envs.kits.study.Study")
    texts = (value.name, value.env_id, value.presets, value.plan, value.task)
    if not all(isinstance(t, str) and t for t in texts):
        raise _wrong(where, "a Study whose name, env_id, presets, plan and task are text")
    if not isinstance(value.stages, tuple) or not all(
        isinstance(s, Stage) and isinstance(s.goals, tuple) and all(isinstance(g, str) for g in s.goals)
        for s in value.stages
    ):
        raise _wrong(where, "a Study whose stages are a tuple of Stages of goal names")
    prims = value.primitives
    if not isinstance(prims, dict) or not all(_texts(*kv) for kv in prims.items()):
        raise _wrong(where, "a Study whose primitives are a dict of goal names by primitive")
    if not isinstance(value.settings, dict) or not all(isinstance(k, str) for k in value.settings):
        raise _wrong(where, "a Study whose settings are a dict by name")
    return value


def _texts(*values: Any) -> bool:
    return all(isinstance(v, str) for v in values)


def _study_or_none(value: Any, where: str) -> Study | None:
    return None if value is None else _study(value, where)


def _studies(value: Any, where: str) -> tuple[Study, ...]:
    if not isinstance(value, tuple | list):
        raise _wrong(where, "a tuple of Studies")
    return tuple(_study(s, where) for s in value)


def _thumbnailer(value: Any, where: str) -> Any:
    if value is None:
        return None
    try:
        needs = value.needs_render_mode
        draw = value.draw
    except (Exception, SystemExit):
        raise _wrong(where, "None or a thumbnailer (needs_render_mode, draw)") from None
    if not isinstance(needs, bool) or not callable(draw):
        raise _wrong(where, "None or a thumbnailer (needs_render_mode: bool, draw: callable)")
    label = f"{_kit_part(where)}: its thumbnailer's draw()"
    return GuardedThumbnailer(needs, guarded_call(draw, label, _picture))


class GuardedThumbnailer:
    """A kit's thumbnailer, its pictures checked where they are drawn."""

    def __init__(self, needs_render_mode: bool, draw: Callable[[Any, Any], np.ndarray]) -> None:
        self.needs_render_mode = needs_render_mode
        self.draw = draw


def _picture(value: Any, where: str) -> np.ndarray:
    if not isinstance(value, np.ndarray) or value.dtype != np.uint8 or value.ndim != 3 or value.shape[2] != 3:
        raise _wrong(where, "a picture: a uint8 array of shape (height, width, 3)")
    if not (0 < value.shape[0] <= MAX_PICTURE and 0 < value.shape[1] <= MAX_PICTURE):
        raise _wrong(where, f"a picture of 1 to {MAX_PICTURE} pixels a side")
    return value


ANSWERS: dict[str, Callable[[Any, str], Any]] = {
    "handles": _yes_no,
    "in_view": _yes_no,
    "success": _yes_no_or_none,
    "action_name": _words_or_none,
    "focus": _focus,
    "controllers": _controllers,
    "measures": _measures,
    "task_ppo": _settings,
    "discriminator_fit": _fit_settings,
    "wrap": _env,
    "case_study": _study_or_none,
    "case_studies": _studies,
    "thumbnailer": _thumbnailer,
}
"""Each kit method's answer as the protocol types it, checked (`prepare` and `skip_render`
answer nothing Primer uses)."""


def said(exc: BaseException) -> str:
    """An exception in words, even one whose own `str` fails (a user's kit may raise anything)."""
    try:
        text = str(exc)
    except (Exception, SystemExit):
        text = "its message cannot be shown"
    return f"{type(exc).__name__}: {shown(text, 200)}"


def name_of(kit: Any) -> str:
    """The kit's name, and for a kit of a user's module that module's class too (a subclass of
    a built-in kit keeps its name)."""
    try:
        name = shown(str(kit.name), 40)
    except (Exception, SystemExit):
        name = "?"
    cls = type(kit)
    named_by = next((c for c in cls.__mro__ if "name" in vars(c)), cls)
    if named_by.__module__.startswith("core.") and not cls.__module__.startswith("core."):
        name += f" ({shown(cls.__module__, 60)}.{shown(cls.__qualname__, 40)})"  # not its own name
    return name
