"""Printing for the CLI: aligned tables for people, JSON for scripts."""

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence
from typing import Any, TextIO

from core.common.errors import Bound
from core.common.numbers import decimal_number, whole_number
from core.common.text import number_text, shown


def strict(data: Any) -> Any:
    """`data` with every NaN or infinite number as null: strict JSON readers refuse them."""
    if isinstance(data, float):
        return data if math.isfinite(data) else None
    if isinstance(data, dict):
        return {k: strict(v) for k, v in data.items()}
    if isinstance(data, list | tuple):
        return [strict(v) for v in data]
    return data


def integer(text: str) -> int:
    """argparse's type for whole numbers: ASCII digits only (`whole_number`)."""
    return whole_number(text)


integer.__name__ = "whole number"  # what argparse's refusal calls it: "invalid whole number value"


def decimal(text: str) -> float:
    """argparse's type for numbers with a point: ASCII digits, a point, an exponent, finite
    (`decimal_number`: Python's `float` takes "0_5" as 5 and "1e-400" as 0)."""
    return decimal_number(text)


decimal.__name__ = "number"  # "invalid number value: '0_5'"


def typed(default: object) -> Any:
    """argparse's type for a flag whose default is `default`: `integer`, `decimal`, or its own."""
    return integer if type(default) is int else decimal if type(default) is float else type(default)


def bounded(action: argparse.Action, bound: Bound) -> None:
    """Check this flag's number against `bound` before the command runs (the generic check
    would name the range of what Primer stores instead of the flag's own)."""
    action.bound = bound  # type: ignore[attr-defined]


def emit_json(data: Any) -> None:
    json.dump(strict(data), sys.stdout, indent=None, default=str, allow_nan=False)
    sys.stdout.write("\n")


def plural(n: int, word: str, many: str | None = None) -> str:
    """`1 episode`, `3 episodes`."""
    return f"{n:,} {word if n == 1 else many or word + 's'}"


def when(epoch: float) -> str:
    """A stored time as people read it (local time); one no clock can show (a crafted row's
    1e300, NaN) reads as a dash."""
    try:
        return time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(epoch))
    except (OverflowError, OSError, ValueError, TypeError):
        return "—"


def table(rows: Sequence[Sequence[Any]], headers: Sequence[str]) -> str:
    cells = [[str(h) for h in headers]] + [[_fmt(c) for c in row] for row in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(headers))]
    lines = [
        "  ".join(c.rjust(w) if _numeric(c) else c.ljust(w) for c, w in zip(r, widths, strict=True))
        for r in cells
    ]
    return "\n".join(line.rstrip() for line in lines)


CELL_CHARS = 80
"""The longest text a table cell shows (the rest is `…`): a stored name never floods a table."""


_CONTROLS = {c: f"\\x{c:02x}" for c in [*range(0, 32), *range(127, 160)] if chr(c) not in "\n\t"}


class OutputError(Exception):
    """Writing a command's output failed (stdout is a full device, a closed file): not the
    workspace's disk, which is what an OSError elsewhere would mean."""

    def __init__(self, cause: OSError) -> None:
        super().__init__(cause.strerror or str(cause))


class TerminalSafe:
    """A text stream that writes every control character but newline and tab as its escape, so
    nothing a workspace stores (a name, a policy, a source) can move the cursor, retitle the
    window or clear the screen when a command prints it. JSON is unchanged by it (json escapes
    control characters itself)."""

    def __init__(self, stream: TextIO) -> None:
        self._stream = stream

    def write(self, text: str) -> int:
        try:
            return self._stream.write(text.translate(_CONTROLS))
        except BrokenPipeError:
            raise
        except OSError as exc:
            raise OutputError(exc) from None

    def flush(self) -> None:
        try:
            self._stream.flush()
        except BrokenPipeError:
            raise
        except OSError as exc:
            raise OutputError(exc) from None

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


def _fmt(value: Any) -> str:
    if value is None:
        return "—"
    if isinstance(value, float):
        return number_text(value, 2) if math.isfinite(value) else "—"  # no model yet, or nothing counted
    if isinstance(value, bool):
        return "yes" if value else "no"
    return shown(str(value), CELL_CHARS)


def _numeric(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def said_damaged(damaged: list[str]) -> None:
    """Each damaged row a listing left out, one line on stderr (`primer doctor` names them too)."""
    for problem in damaged:
        print(f"primer: {shown(problem, 400)}", file=sys.stderr)
