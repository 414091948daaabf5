"""What counts as a number in a file Primer reads: JSON's `true` is not one."""

import math
import re
from typing import Any, TypeGuard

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
