"""Finding an env's kit by its id: a user's kits first, then Primer's, then the generic one.

A user adds a kit without touching Primer, one of three ways: a Python entry point in
the group `primer.envkits` (a package's `pyproject.toml`), a module named in
`PRIMER_ENVKITS` (comma-separated `module` or `module:attribute`, the attribute
`KIT` by default), or `register_kit` from their own code. A kit is an `EnvKit`
object or a class that makes one with no arguments. Kits are chosen by the env id
alone, so a workspace file never decides what code is imported.
"""

import importlib
import os
from importlib.metadata import entry_points
from typing import Any

from core.errors import PrimerError

from .base import EnvKit, GenericKit
from .lunarlander import LunarLanderKit
from .minigrid import MiniGridKit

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
    "skip_render",
)

BUILT_IN: tuple[EnvKit, ...] = (LunarLanderKit(), MiniGridKit())
GENERIC: EnvKit = GenericKit()
_registered: list[EnvKit] = []
_loaded: list[EnvKit] | None = None


def register_kit(kit: Any) -> EnvKit:
    """Add a kit (it is asked before every kit found so far)."""
    checked = _checked(kit, "register_kit")
    _registered.insert(0, checked)
    return checked


def kit_for(env_id: str) -> EnvKit:
    """The first kit that handles `env_id`; the generic kit when none does."""
    for kit in [*_registered, *_user_kits(), *BUILT_IN]:
        if kit.handles(env_id):
            return kit
    return GENERIC


def known_kits() -> list[EnvKit]:
    """Every kit in the order they are asked, the generic one last."""
    return [*_registered, *_user_kits(), *BUILT_IN, GENERIC]


def _user_kits() -> list[EnvKit]:
    global _loaded
    if _loaded is None:
        found: list[EnvKit] = []
        for spec in filter(None, (s.strip() for s in os.environ.get(ENV_VAR, "").split(","))):
            module, _, attr = spec.partition(":")
            try:
                obj = getattr(importlib.import_module(module), attr or "KIT")
            except (ImportError, AttributeError) as exc:
                raise PrimerError(f"{ENV_VAR}: cannot load the env kit {spec!r} ({exc})") from None
            found.append(_checked(obj, f"{ENV_VAR} {spec!r}"))
        for ep in entry_points(group=ENTRY_POINT_GROUP):
            try:
                obj = ep.load()
            except Exception as exc:  # a third-party package can fail to import in any way
                raise PrimerError(
                    f"the env kit entry point {ep.name!r} ({ep.value}) fails to load: {exc}"
                ) from None
            found.append(_checked(obj, f"entry point {ep.name!r}"))
        _loaded = found
    return _loaded


def _checked(obj: Any, where: str) -> EnvKit:
    kit = obj() if isinstance(obj, type) else obj
    missing = [a for a in _REQUIRED if not hasattr(kit, a)]
    if missing:
        raise PrimerError(
            f"{where}: {obj!r} is not an env kit (it lacks {', '.join(missing)}); "
            "subclass core.envkits.GenericKit and override what you know"
        )
    return kit  # type: ignore[no-any-return]
