"""Typed job specs: frozen dataclasses stored as JSON and read back into the same type.

A spec's fields carry their defaults and a docstring each; `to_json` writes them all, and
`from_json` reads a stored spec back checking every value's type, filling defaults only for
fields added since it was stored, and refusing names it does not know (so a typo in a spec
someone wrote by hand is an error, not a default).
"""

import dataclasses
import types
import typing
from collections.abc import Callable
from typing import Any, ClassVar, Self

from core.common.errors import PrimerError
from core.jobs.context import JobContext


class JobSpec:
    """Base of every job kind's spec (a frozen dataclass)."""

    kind: ClassVar[str]
    legacy: ClassVar[dict[str, str | None]] = {}
    """Names a stored spec may use from before, and the field each became (None: dropped)."""

    cpus: int
    """CPUs each unit of the job's work asks of a Ray cluster (a local job uses one)."""

    def to_json(self) -> dict[str, Any]:
        return {f.name: _dump(getattr(self, f.name)) for f in dataclasses.fields(self)}  # type: ignore[arg-type]

    @classmethod
    def from_json(cls, raw: Any) -> Self:
        if not isinstance(raw, dict):
            raise PrimerError(f"a {cls.kind} job's spec must be an object, not {type(raw).__name__}")
        raw = dict(raw)
        for old, new in cls.legacy.items():
            if old in raw:
                value = raw.pop(old)
                if new is not None:
                    raw.setdefault(new, value)
        spec: Self = _load(cls, raw, f"{cls.kind} job")
        return spec

    def total(self) -> int:
        """The job's steps in all (its progress bar's length)."""
        raise NotImplementedError


def _dump(value: Any) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        to_json = getattr(value, "to_json", None)
        raw = to_json() if to_json else dataclasses.asdict(value)
        return {k: _dump(v) for k, v in raw.items()}
    if isinstance(value, tuple | list):
        return [_dump(v) for v in value]
    return value


def _load(cls: type, raw: dict[str, Any], where: str) -> Any:
    hints = typing.get_type_hints(cls)
    known = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(raw) - set(known))
    if unknown:
        raise PrimerError(f"{where}: unknown setting{'s' * (len(unknown) > 1)} {', '.join(unknown)}")
    values = {name: _value(hints[name], raw[name], f"{where} {name}") for name in raw}
    missing = [
        n
        for n, f in known.items()
        if n not in values and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
    ]
    if missing:
        raise PrimerError(f"{where}: missing {', '.join(missing)}")
    return cls(**values)


def _value(hint: Any, value: Any, where: str) -> Any:
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        options = typing.get_args(hint)
        if value is None and type(None) in options:
            return None
        errors = []
        for option in options:
            if option is type(None):
                continue
            try:
                return _value(option, value, where)
            except PrimerError as exc:
                errors.append(str(exc))
        raise PrimerError(errors[0] if errors else f"{where}: {value!r} is not allowed")
    if dataclasses.is_dataclass(hint):
        if not isinstance(value, dict):
            raise PrimerError(f"{where} must be an object, not {value!r}")
        from_json = getattr(hint, "from_json", None)
        return from_json(value) if from_json else _load(hint, value, where)  # type: ignore[arg-type]
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise PrimerError(f"{where} must be a list, not {value!r}")
        (item, *_) = typing.get_args(hint) or (Any,)
        return tuple(_value(item, v, where) for v in value)
    if origin is dict:
        if not isinstance(value, dict):
            raise PrimerError(f"{where} must be an object, not {value!r}")
        return value
    if hint is Any:
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise PrimerError(f"{where} must be a number, not {value!r}")
        return float(value)
    if hint is int and (isinstance(value, bool) or not isinstance(value, int)):
        raise PrimerError(f"{where} must be a whole number, not {value!r}")
    if isinstance(hint, type) and not isinstance(value, hint):
        raise PrimerError(f"{where} must be {hint.__name__}, not {value!r}")
    return value


@dataclasses.dataclass(frozen=True)
class JobKind:
    """A job kind: its spec's type (whose `kind` is the name in a job's row) and its code."""

    spec: type[JobSpec]
    run: Callable[[JobContext, Any], dict[str, Any]]
    """Runs a job of this kind in the process that owns the workspace; its result for the row."""
    makes_primitive: bool = False
    """Its job ends by registering a primitive under the job's name."""

    @property
    def name(self) -> str:
        return self.spec.kind
