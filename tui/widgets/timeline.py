"""The episode at a glance: labels along the steps, the cursor and a pending range.

Each cell stands for a bucket of steps; its colour says what labels the bucket
holds (green positive, red negative, yellow both, grey none), so a person sees
where they have and have not labelled without scrolling.
"""

from rich.text import Text
from textual.reactive import reactive
from textual.widget import Widget

POSITIVE = "#3fb950"
NEGATIVE = "#f85149"
MIXED = "#d29922"
EMPTY = "#484f58"


class Timeline(Widget):
    """Two lines: label colours per bucket of steps, then the cursor and range."""

    DEFAULT_CSS = "Timeline { height: 2; width: 100%; }"

    length: reactive[int] = reactive(0)
    cursor: reactive[int] = reactive(0)
    range_start: reactive[int | None] = reactive(None)

    def __init__(self, **kwargs: object) -> None:
        super().__init__(**kwargs)  # type: ignore[arg-type]
        self.labels: dict[int, bool] = {}

    def set_labels(self, labels: dict[int, bool]) -> None:
        self.labels = dict(labels)
        self.refresh()

    def bucket_of(self, step: int, width: int) -> int:
        frames = self.length + 1
        return min(width - 1, step * width // frames) if frames else 0

    def render(self) -> Text:
        width = max(1, self.size.width)
        frames = self.length + 1
        pos = [0] * width
        neg = [0] * width
        for step, positive in self.labels.items():
            if 0 <= step < frames:
                b = self.bucket_of(step, width)
                (pos if positive else neg)[b] += 1
        text = Text(no_wrap=True, overflow="crop")
        for b in range(width):
            colour = MIXED if pos[b] and neg[b] else POSITIVE if pos[b] else NEGATIVE if neg[b] else EMPTY
            text.append("▆" if (pos[b] or neg[b]) else "▁", style=colour)
        text.append("\n")
        marks = [" "] * width
        if self.range_start is not None:
            lo, hi = sorted((self.range_start, self.cursor))
            for b in range(self.bucket_of(lo, width), self.bucket_of(hi, width) + 1):
                marks[b] = "─"
        marks[self.bucket_of(self.cursor, width)] = "▲"
        text.append("".join(marks), style="bold")
        return text
