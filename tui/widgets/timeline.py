"""The episode at a glance: labels along the steps, the cursor and a pending range.

Each cell stands for a bucket of steps; its colour says what labels the bucket
holds (green positive, red negative, yellow both, grey none), so a person sees
where they have and have not labelled without scrolling. Drawn through the
line API with equal cells merged, because it repaints on every key press.
"""

from itertools import groupby

from rich.segment import Segment
from rich.style import Style
from textual.reactive import reactive
from textual.strip import Strip
from textual.widget import Widget

POSITIVE = "#3fb950"
NEGATIVE = "#f85149"
MIXED = "#d29922"
EMPTY = "#484f58"
_STYLE = {c: Style(color=c) for c in (POSITIVE, NEGATIVE, MIXED, EMPTY)}
_MARK = Style(bold=True)
_PROB = Style(color="#58a6ff")
_DIM = Style(color="#6e7681", italic=True)
NO_DISCRIMINATOR = "no discriminator yet (train one on the Goals screen)"
COMPUTING = "p(goal): the discriminator is being read…"
UNREADABLE = "p(goal): the discriminator or the episode could not be read (the toast says why)"
_LEVELS = " ▁▂▃▄▅▆▇█"


class Timeline(Widget):
    """Three lines: label colours per bucket of steps, the cursor and range, and the
    discriminator's probability (the highest in each bucket)."""

    DEFAULT_CSS = "Timeline { height: 3; width: 100%; }"

    length: reactive[int] = reactive(0)
    cursor: reactive[int] = reactive(0)
    range_start: reactive[int | None] = reactive(None)

    def __init__(self, **kwargs: object) -> None:
        super().__init__(**kwargs)  # type: ignore[arg-type]
        self.labels: dict[int, bool] = {}
        self.probs: list[float] | None = None
        self.note = NO_DISCRIMINATOR
        self._bar: tuple[int, Strip] | None = None
        self._prob_strip: tuple[int, Strip] | None = None

    def set_labels(self, labels: dict[int, bool]) -> None:
        self.labels = dict(labels)
        self._bar = None
        self.refresh()

    def set_probs(self, probs: list[float] | None, note: str = NO_DISCRIMINATOR) -> None:
        """The discriminator's probability per step, drawn as a third line; without them,
        `note` says why (none trained yet, still being computed, unreadable)."""
        self.probs = probs
        self.note = note
        self._prob_strip = None
        self.refresh()

    def prob_line(self, width: int) -> Strip:
        if self._prob_strip is None or self._prob_strip[0] != width:
            self._prob_strip = (width, self._build_prob_line(width))
        return self._prob_strip[1]

    def _build_prob_line(self, width: int) -> Strip:
        if not self.probs:
            # Padded to the width: a strip shorter than its line leaves what was drawn there before.
            note = Segment(self.note, _DIM)
            return Strip([note]).adjust_cell_length(width)
        cells = []
        for b in range(width):
            r = self.span(b, width)
            cells.append(_LEVELS[min(8, round(8 * max(self.probs[r.start : r.stop] or [0.0])))])
        return Strip([Segment("".join(cells), _PROB)], width)

    def watch_length(self) -> None:
        self._bar = None

    def bucket_of(self, step: int, width: int) -> int:
        """The cell the cursor at `step` is drawn in: the last one whose `span` holds it."""
        frames = self.length + 1
        return max(0, min(width - 1, ((step + 1) * width - 1) // frames))

    def span(self, cell: int, width: int) -> range:
        """The steps cell `cell` stands for: every step is in one cell, and where there are
        fewer steps than cells a step fills all the cells it spans (no gaps in a range)."""
        frames = self.length + 1
        lo = cell * frames // width
        return range(lo, max(lo + 1, (cell + 1) * frames // width))

    def colours(self, width: int) -> list[str]:
        frames = self.length + 1
        pos = [0] * (frames + 1)  # prefix counts, so each cell is two lookups
        neg = [0] * (frames + 1)
        for step, positive in self.labels.items():
            if 0 <= step < frames:
                (pos if positive else neg)[step + 1] += 1
        for i in range(frames):
            pos[i + 1] += pos[i]
            neg[i + 1] += neg[i]
        out = []
        for cell in range(width):
            r = self.span(cell, width)
            hi = min(r.stop, frames)
            p, n = pos[hi] - pos[r.start], neg[hi] - neg[r.start]
            out.append(MIXED if p and n else POSITIVE if p else NEGATIVE if n else EMPTY)
        return out

    def marks(self, width: int) -> str:
        cells = [" "] * width
        if self.range_start is not None:
            lo, hi = sorted((self.range_start, self.cursor))
            for b in range(self.bucket_of(lo, width), self.bucket_of(hi, width) + 1):
                cells[b] = "─"
        cells[self.bucket_of(self.cursor, width)] = "▲"
        return "".join(cells)

    def render_line(self, y: int) -> Strip:
        width = max(1, self.size.width)
        if y == 0:
            if self._bar is None or self._bar[0] != width:
                segments = [
                    Segment(("▁" if colour == EMPTY else "▆") * len(list(run)), _STYLE[colour])
                    for colour, run in groupby(self.colours(width))
                ]
                self._bar = (width, Strip(segments, width))
            return self._bar[1]
        if y == 1:
            return Strip([Segment(self.marks(width), _MARK)], width)
        if y == 2:
            return self.prob_line(width)
        return Strip.blank(width)
