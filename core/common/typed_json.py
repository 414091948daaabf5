"""One strict reader and writer of stored settings: frozen dataclasses as JSON objects.

Every spec and config Primer stores goes through `load`, so each refuses the names it does not
know, checks each value's type, and maps the names it had before (`legacy`) the same way.
"""

import dataclasses
import math
import types
import typing
from typing import Any, TypeVar

from core.common.errors import PrimerError
from core.common.numbers import is_finite
from core.common.text import shown

T = TypeVar("T")


def dump(value: Any) -> Any:
    """A dataclass (its own `to_json` where it has one), tuple or value as JSON data."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        to_json = getattr(value, "to_json", None)
        raw = to_json() if to_json else dataclasses.asdict(value)
        return {k: dump(v) for k, v in raw.items()}
    if isinstance(value, tuple | list):
        return [dump(v) for v in value]
    return value


def load(cls: type[T], raw: Any, where: str, legacy: dict[str, str | None] | None = None) -> T:
    """`raw` read back into the dataclass `cls`: every value checked against its field's type
    (nested dataclasses by their own `from_json` where they have one), defaults filled only for
    fields missing from it, names it does not know refused. `legacy` maps names a stored object
    may use from before to the field each became (None: dropped)."""
    if not isinstance(raw, dict):
        raise PrimerError(f"{where} must be an object, not {type(raw).__name__}")
    raw = dict(raw)
    for old, new in (legacy or {}).items():
        if old in raw:
            value = raw.pop(old)
            if new is not None:
                if new in raw:
                    raise PrimerError(f"{where} gives {new} under two names ({old}, {new})")
                raw[new] = value
    hints = typing.get_type_hints(cls)
    known = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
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
    try:
        return cls(**values)
    except PrimerError as exc:  # the record's own check of its values: said where they were read
        raise PrimerError(f"{where}: {exc}") from None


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
        raise PrimerError(errors[0] if errors else f"{where}: {_brief(value)} is not allowed")
    if dataclasses.is_dataclass(hint):
        if not isinstance(value, dict):
            raise PrimerError(f"{where} must be an object, not {_brief(value)}")
        from_json = getattr(hint, "from_json", None)
        if not from_json:
            return load(hint, value, where)  # type: ignore[arg-type]
        try:
            return from_json(value)
        except PrimerError as exc:  # its own reader says what is wrong; this says where
            raise PrimerError(f"{where}: {exc}") from None
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise PrimerError(f"{where} must be a list, not {_brief(value)}")
        args = typing.get_args(hint) or (Any, ...)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_value(args[0], v, where) for v in value)
        if len(value) != len(args):
            raise PrimerError(f"{where} must be a list of {len(args)}, not {len(value)}")
        return tuple(_value(a, v, where) for a, v in zip(args, value, strict=True))
    if origin is dict:
        if not isinstance(value, dict):
            raise PrimerError(f"{where} must be an object, not {_brief(value)}")
        return value
    if hint is Any:
        return value
    if hint is float:
        # Nothing Primer stores is infinite (NaN is: a rate of no episodes); a file that says
        # so, or gives an integer past float's range, was changed outside it.
        if not (is_finite(value) or (isinstance(value, float) and math.isnan(value))):
            raise PrimerError(f"{where} must be a finite number, not {_brief(value)}")
        return float(value)
    if hint is int and (isinstance(value, bool) or not isinstance(value, int)):
        raise PrimerError(f"{where} must be a whole number, not {_brief(value)}")
    if isinstance(hint, type) and not isinstance(value, hint):
        raise PrimerError(f"{where} must be {hint.__name__}, not {_brief(value)}")
    return value


def _brief(value: Any) -> str:
    """A value as a message shows it: short, and even an integer too long to print."""
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 64:
        return "an integer out of range"
    return shown(repr(value), 40)
