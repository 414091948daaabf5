"""Reading JSON from files a user hands over: every way it can be malformed is one error.

Strict JSON only: `NaN` and `Infinity` (which Python's `json` accepts by
default) are refused, as are integers of over 100 digits, numbers too large
for a float, bytes that are not UTF-8, nesting deep enough to
exhaust the parser, and lines too long to be a record. Errors name the line.
"""

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from core.common.errors import PrimerError

MAX_LINE = 64 * 2**20


MAX_DIGITS = 100
"""Digits an integer may have. Every count, id, seed and time Primer stores fits in 20, and the
readers name the field of one out of range; a much longer one would break the reader first
(a float of 400 digits overflows), so it is refused here."""
MAX_NUMBER_TEXT = 40


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a JSON number")


def _bounded_int(text: str) -> int:
    if len(text.lstrip("-")) > MAX_DIGITS:
        raise ValueError(f"an integer of {len(text.lstrip('-'))} digits (at most {MAX_DIGITS})")
    return int(text)


def _bounded_float(text: str) -> float:
    if len(text) > MAX_NUMBER_TEXT:
        raise ValueError(f"a number written with {len(text)} characters (at most {MAX_NUMBER_TEXT})")
    value = float(text)
    if value in (float("inf"), float("-inf")):
        raise ValueError(f"{text[:12]}… is too large for a number")
    return value


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    """An object whose keys are all different: with a key twice, which one counts would be a guess."""
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"the key {key[:40]!r} appears twice in one object")
        out[key] = value
    return out


def loads(text: str | bytes, where: str, bad: str = "not valid JSON") -> Any:
    """One strict JSON value, or a `PrimerError` that starts with `where`. A `\\ud800` escape
    alone (half of a pair) is no character: text holding one could never be stored or shown."""
    try:
        value = json.loads(
            text,
            parse_constant=_no_constant,
            parse_int=_bounded_int,
            parse_float=_bounded_float,
            object_pairs_hook=_unique_keys,
        )
        escaped = b"\\u" in text if isinstance(text, bytes) else "\\u" in text  # only an escape makes one
        if escaped:
            json.dumps(value, ensure_ascii=False).encode("utf-8")
        return value
    except UnicodeEncodeError:
        raise PrimerError(
            f"{where}: {bad} (a \\u escape of half a surrogate pair, which is no character)"
        ) from None
    except json.JSONDecodeError as exc:
        raise PrimerError(f"{where}: {bad} ({exc.msg})") from None
    except (ValueError, UnicodeDecodeError) as exc:
        raise PrimerError(f"{where}: {bad} ({exc})") from None
    except RecursionError:
        raise PrimerError(f"{where}: JSON nested too deeply") from None


def stored_loads(data: str | bytes) -> Any:
    """JSON that Primer wrote itself and someone may have changed: `NaN` and `Infinity` are
    allowed (a Box space's bounds are infinite), integers longer than `MAX_DIGITS` are a
    ValueError in Primer's words, not Python's advice to raise its limit; a key twice in one
    object is a ValueError too (Primer never writes one)."""
    return json.loads(data, parse_int=_bounded_int, object_pairs_hook=_unique_keys)


def input_file(path: Path) -> Path:
    path = Path(path)
    if not path.exists():
        raise PrimerError(f"no such file: {path}")
    if not path.is_file():
        raise PrimerError(f"{path} is not a file")
    return path


MAX_BLANK = 100_000
"""Blank lines a JSONL file may hold: Primer writes none, a person's edits a few."""


def _too_blank(path: Path) -> PrimerError:
    return PrimerError(f"{path} holds more than {MAX_BLANK:,} blank lines: not a file Primer reads")


def count_lines(path: Path, stop: int, max_line: int = MAX_LINE) -> int:
    """Non-blank lines of a text file, counted up to `stop` (more are not read): a file too
    long for an import is refused before its first line is checked at length. Blank lines are
    bounded as `read_jsonl` bounds them."""
    path = input_file(path)
    n = blank = 0
    try:
        with open(path, "rb") as fh:
            for raw in iter(lambda: fh.readline(max_line + 1), b""):
                if raw.strip():
                    n += 1
                else:
                    blank += 1
                if n >= stop:
                    break
                if blank > MAX_BLANK:
                    raise _too_blank(path)
    except OSError as exc:
        raise PrimerError(f"cannot read {path}: {exc.strerror or exc}") from None
    return n


def read_jsonl(
    path: Path, bad: str = "not valid JSON", max_line: int = MAX_LINE
) -> Iterator[tuple[int, Any]]:
    """(line number, value) for every non-blank line of a JSONL file, each at most `max_line`
    bytes (its parsed objects take some 25 times that in memory), and at most `MAX_BLANK` blank
    lines in all (a file of newlines alone would otherwise be read to its end, minutes of it)."""
    path = input_file(path)
    blank = 0
    try:
        with open(path, "rb") as fh:
            # readline with a limit: a file of one endless line is never held in memory whole.
            for lineno, raw in enumerate(iter(lambda: fh.readline(max_line + 1), b""), 1):
                where = f"{path}:{lineno}"
                if len(raw) > max_line:
                    raise PrimerError(f"{where}: line too long (more than {max_line:,} bytes)")
                if lineno == 1:  # a byte-order mark, as some editors save UTF-8: not part of the text
                    raw = raw.removeprefix(b"\xef\xbb\xbf")
                try:
                    line = raw.decode("utf-8")
                except UnicodeDecodeError:
                    raise PrimerError(f"{where}: not UTF-8 text") from None
                if line.strip():
                    yield lineno, loads(line, where, bad)
                else:
                    blank += 1
                    if blank > MAX_BLANK:
                        raise _too_blank(path)
    except OSError as exc:
        raise PrimerError(f"cannot read {path}: {exc.strerror or exc}") from None
