"""What counts as a number in a file Primer reads: JSON's `true` is not one."""

import math
import re
from typing import Any, TypeGuard

from core.common.errors import PrimerError

WHOLE = re.compile(r"[+-]?[0-9]+")


def is_number(x: Any) -> TypeGuard[int | float]:
    """An int or float, NaN and infinities included (bool excluded)."""
    return isinstance(x, int | float) and not isinstance(x, bool)


def is_int(x: Any) -> TypeGuard[int]:
    return isinstance(x, int) and not isinstance(x, bool)


def is_finite(x: Any) -> TypeGuard[int | float]:
    """A number that is neither NaN nor infinite (a huge int is finite only if float can hold it)."""
    if not is_number(x):
        return False
    try:
        return math.isfinite(x)
    except OverflowError:  # an int past float's range
        return False


def whole_number(text: str) -> int:
    """A whole number as typed: ASCII digits with an optional sign. Python's `int` takes other
    scripts' digits ("١") and underscores too, which no one means on a command line."""
    if not WHOLE.fullmatch(text.strip()):
        raise ValueError(f"not a whole number: {text!r}")
    return int(text)


DECIMAL = re.compile(r"[+-]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?")


def decimal_number(text: str) -> float:
    """A finite number as typed: ASCII digits, a point, an exponent. Python's `float` takes
    other scripts' digits, underscores, "nan" and "inf" too, and reads 1e-400 as 0 and 1e400
    as infinity without a word."""
    t = text.strip()
    if not DECIMAL.fullmatch(t):
        raise ValueError(f"not a number: {text!r}")
    value = float(t)
    mantissa = re.split("[eE]", t)[0]
    if not math.isfinite(value) or (value == 0 and any(c in "123456789" for c in mantissa)):
        raise ValueError(f"not a number a float holds: {text!r}")  # past its range, or below it
    return value


def check_setting(
    kind: str, name: str, value: Any, lo: float, hi: float, integer: bool = False, why: str = ""
) -> None:
    """A setting of a dataclass of settings (`kind`: "PPO", "discriminator") in [lo, hi], a
    whole number if `integer`, or a `PrimerError` naming it, its range (and `why`, the reason
    for it) and what it was."""
    kinds = (int,) if integer else (int, float)
    if isinstance(value, bool) or not isinstance(value, kinds) or not (lo <= value <= hi):
        span = f"{lo:,} to {hi:,}" if integer else f"{lo:g} to {hi:g}"
        what = "an integer" if integer else "a number"
        reason = f" ({why})" if why else ""
        raise PrimerError(f"{kind} setting {name} must be {what} from {span}{reason}, not {value!r}")
