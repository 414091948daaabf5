"""Comma-separated lists as a person types them on a command line or in a field."""

from core.common.errors import PrimerError
from core.common.text import quoted


def comma_list(text: str, what: str) -> tuple[str, ...]:
    """The items of `text`, each stripped of the spaces around it; empty text has none. An empty
    item (`a,,b`, or a comma at an end) is refused, naming `what`: a name left out between two
    commas is a slip more often than a wish, and dropping it unsaid would run something else."""
    if not text.strip():
        return ()
    parts = tuple(p.strip() for p in text.split(","))
    if not all(parts):
        raise PrimerError(f"{what} {quoted(text, 80)} has an empty entry: give each one, separated by commas")
    return parts


def index_ranges(indices: tuple[int, ...] | list[int]) -> str:
    """Sorted whole numbers as a person reads them: runs of three or more as `a-b`, the rest
    between commas (`0-191,193,194`); what `index_items` reads back."""
    out: list[str] = []
    run: list[int] = []
    for i in [*sorted(indices), None]:
        if run and (i is None or i != run[-1] + 1):
            out += [f"{run[0]}-{run[-1]}"] if len(run) >= 3 else [str(n) for n in run]
            run = []
        if i is not None:
            run.append(i)
    return ",".join(out)


def index_items(parts: tuple[str, ...] | list[str], limit: int, what: str) -> list[int]:
    """The whole numbers of items `3` and `0-191` (ASCII digits, `int()` alone would take ٣ and
    1_0), in order, each below `limit` and none twice; at most `limit` of them in all, so a list
    of ranges typed over and over is refused before it is counted. A `PrimerError` names `what`."""
    out: list[int] = []
    for part in parts:
        lo, dash, hi = (e.strip() for e in part.partition("-"))
        ends = [lo, hi] if dash else [lo]
        if not all(e.isascii() and e.isdigit() and len(e) <= 9 for e in ends):
            raise PrimerError(f"{what} are indices like 0,1 or 0-191, not {quoted(part, 40)}")
        a, b = int(ends[0]), int(ends[-1])
        if a > b:
            raise PrimerError(f"{what}: the range {quoted(part, 40)} runs backwards (write {b}-{a})")
        if b >= limit:
            raise PrimerError(f"{what}: {b} is past the last one (they run 0..{limit - 1})")
        if len(out) + b - a + 1 > limit:
            raise PrimerError(f"{what} name more than the {limit} there can be")
        out += range(a, b + 1)
    seen: set[int] = set()
    twice: set[int] = set()
    for i in out:
        (twice if i in seen else seen).add(i)
    if twice:
        typed = quoted(",".join(parts), 80)
        raise PrimerError(f"{what} {typed} name {index_ranges(sorted(twice))[:60]} twice")
    return out
