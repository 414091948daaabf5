"""Finding an env's kit by its id: a user's kits first, then Primer's, then the generic one.

A user adds a kit without touching Primer, one of three ways: a Python entry point in
the group `primer.envkits` (a package's `pyproject.toml`), a module named in
`PRIMER_ENVKITS` (comma-separated `module` or `module:attribute`, the attribute
`KIT` by default), or `register_kit` from their own code. A kit is an `EnvKit`
object or a class that makes one with no arguments. Kits are chosen by the env id
alone, so a workspace file never decides what code is imported.
"""

import contextlib
import importlib
import os
import pkgutil
import sys
from functools import cache
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

from core.common.errors import PrimerError
from core.common.text import quoted

from .base import EnvKit, GenericKit, Measure
from .guard import Guarded
from .guard import name_of as _name_of
from .guard import said as _said

ENTRY_POINT_GROUP = "primer.envkits"
ENV_VAR = "PRIMER_ENVKITS"
_REQUIRED = (
    "name",
    "success_name",
    "success_past",
    "task_name",
    "handles",
    "prepare",
    "wrap",
    "success",
    "thumbnailer",
    "focus",
    "action_name",
    "controllers",
    "task_ppo",
    "case_study",
    "skip_render",
)

GENERIC: EnvKit = GenericKit()
_registered: list[EnvKit] = []
_loaded: list[EnvKit] | None = None


def register_kit(kit: Any) -> EnvKit:
    """Add a kit (it is asked before every kit found so far)."""
    checked = Guarded(_checked(kit, "register_kit"))
    _registered.insert(0, checked)
    return checked


def kit_for(env_id: str) -> EnvKit:
    """The first kit that handles `env_id`; the generic kit when none does."""
    for kit in [*_registered, *_user_kits(), *built_in()]:
        try:
            handles = bool(kit.handles(env_id))
        except PrimerError:
            raise  # a guarded kit said which of its methods failed
        except (Exception, SystemExit) as exc:  # a user's kit can fail in any way: say which
            raise PrimerError(
                f"the env kit '{_name_of(kit)}': handles({quoted(env_id, 80)}) failed ({_said(exc)})"
            ) from None
        if handles:
            return kit
    return GENERIC


def measures_of(env_id: str) -> dict[str, Measure]:
    """The measures `env_id`'s kit gives presets (none from a kit written before they were)."""
    kit = kit_for(env_id)
    try:
        give = kit.measures
    except AttributeError:
        return {}
    return give()


def discriminator_fit_of(env_id: str) -> dict[str, Any]:
    """The discriminator settings `env_id`'s kit gives (none from a kit written before they
    were): checked by the discriminator's own loader where they are used."""
    kit = kit_for(env_id)
    try:
        give = kit.discriminator_fit
    except AttributeError:
        return {}
    return give()


def known_kits() -> list[EnvKit]:
    """Every kit in the order they are asked, the generic one last."""
    return [*_registered, *_user_kits(), *built_in(), GENERIC]


@cache
def built_in() -> tuple[EnvKit, ...]:
    """The kits shipped in this package: every module beside this one that defines `KIT`."""
    package = __name__.rsplit(".", 1)[0]
    found = []
    for info in sorted(pkgutil.iter_modules(_package_path()), key=lambda m: m.name):
        module = importlib.import_module(f"{package}.{info.name}")
        if hasattr(module, "KIT"):
            found.append(_checked(module.KIT, f"{package}.{info.name}"))
    return tuple(found)


def _package_path() -> list[str]:
    return [str(Path(__file__).resolve().parent)]


def _user_kits() -> list[EnvKit]:
    global _loaded
    if _loaded is None:
        found: list[EnvKit] = []
        for spec in filter(None, (s.strip() for s in os.environ.get(ENV_VAR, "").split(","))):
            module, _, attr = spec.partition(":")
            try:
                # What a module prints as it loads goes to stderr: stdout may be a command's JSON.
                with contextlib.redirect_stdout(sys.stderr):
                    obj = getattr(importlib.import_module(module), attr or "KIT")
            except BaseException as exc:  # a user's module can fail in any way, even past Exception
                if isinstance(exc, KeyboardInterrupt):
                    raise
                raise PrimerError(
                    f"{ENV_VAR}: cannot load the env kit {quoted(spec, 100)} ({_said(exc)})"
                ) from None
            found.append(Guarded(_checked(obj, f"{ENV_VAR} {spec!r}")))
        for ep in entry_points(group=ENTRY_POINT_GROUP):
            try:
                with contextlib.redirect_stdout(sys.stderr):
                    obj = ep.load()
            except BaseException as exc:  # a third-party package can fail in any way
                if isinstance(exc, KeyboardInterrupt):
                    raise
                raise PrimerError(
                    f"the env kit entry point {ep.name!r} ({ep.value}) fails to load: {_said(exc)}"
                ) from None
            found.append(Guarded(_checked(obj, f"entry point {ep.name!r}")))
        _loaded = found
    return _loaded


def _has(kit: Any, attr: str) -> bool:
    try:
        getattr(kit, attr)
    except (Exception, SystemExit):  # a property that fails is as good as missing
        return False
    return True


def _checked(obj: Any, where: str) -> EnvKit:
    try:
        what = str(getattr(obj, "__qualname__", None) or type(obj).__qualname__)
    except (Exception, SystemExit):  # an object whose every attribute fails
        what = type(obj).__qualname__
    try:
        kit = obj() if isinstance(obj, type) else obj
    except (Exception, SystemExit) as exc:  # a user's kit class can fail in any way
        raise PrimerError(f"{where}: {what} fails to construct ({_said(exc)})") from None
    missing = [a for a in _REQUIRED if not _has(kit, a)]
    if missing:
        raise PrimerError(
            f"{where}: {what} is not an env kit (it lacks, or fails to give, {', '.join(missing)}); "
            "subclass core.envs.kits.GenericKit and override what you know"
        )
    return kit  # type: ignore[no-any-return]
