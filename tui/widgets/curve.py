"""A training curve with its axes: what is plotted, its scale, and the steps it spans.

A sparkline shows a shape but no values; a person deciding whether a job is
learning needs the numbers. Columns of eighth-blocks, a y axis labelled with
the lowest, middle and highest value, an x axis from the first to the last step.
"""

from rich.text import Text
from textual.widgets import Static

_BLOCKS = " ▁▂▃▄▅▆▇█"
_AXIS = 9  # width of the y labels


def _short(v: float) -> str:
    """A value in at most 8 characters, never cut: 0.123, -733.6, 1.2e+06."""
    for text in (f"{v:.3f}", f"{v:.2f}", f"{v:.1f}", f"{v:.0f}", f"{v:.2g}", f"{v:.1e}"):
        if len(text) <= _AXIS - 1:
            return text
    return f"{v:.0e}"  # -2e+308: 7 characters


def _steps(n: int) -> str:
    if n >= 10**9:
        return f"{n:.2g}"
    return f"{n / 1e6:.2f}M" if n >= 1_000_000 else f"{n / 1e3:.0f}k" if n >= 10_000 else str(n)


def plot(name: str, steps: list[int], values: list[float], width: int, height: int) -> Text:
    """`height` rows of plot plus a title row and an x-axis row, `width` cells wide."""
    out = Text()
    out.append(f"{name}", style="bold")
    if not values:
        out.append("  (no points yet)", style="dim")
        return out
    out.append(f"  latest {_short(values[-1])} at step {steps[-1]:,}\n", style="dim")
    cols = max(1, width - _AXIS - 1)
    # One point per column, evenly spread and always including the first and the last.
    if len(values) <= cols:
        picked = values
    elif cols == 1:  # a window too narrow for more: the latest
        picked = values[-1:]
    else:
        picked = [values[round(c * (len(values) - 1) / (cols - 1))] for c in range(cols)]
    lo, hi = min(values), max(values)
    # Halves: finite values a whole float range apart (-1e308, 1e308) overflow a difference.
    half = (hi / 2 - lo / 2) or 0.5
    levels = [round((v / 2 - lo / 2) / half * (height * 8 - 1)) + 1 for v in picked]
    for row in range(height - 1, -1, -1):
        label = _short(hi) if row == height - 1 else _short(lo) if row == 0 else ""
        if height > 2 and row == height // 2:
            f = (row + 0.5) / height
            label = _short(lo * (1 - f) + hi * f)  # between the two, whatever their size
        if hi == lo:  # flat: its one value, beside the bars that show it, and no scale to read
            label = _short(lo) if row == 0 else ""
        out.append(f"{label:>{_AXIS - 1}} │", style="dim")
        out.append("".join(_BLOCKS[max(0, min(8, lv - row * 8))] for lv in levels), style="#58a6ff")
        out.append("\n")
    left, right = f"step {_steps(steps[0])}", _steps(steps[-1]) if steps[-1] != steps[0] else ""
    gap = max(1, min(cols, len(picked)) - len(left) - len(right))
    out.append(" " * _AXIS + "└" + left + " " * gap + right, style="dim")
    return out


class Curve(Static):
    """Shows `plot(...)` of the points it is given, redrawn to its own size."""

    def __init__(self, name: str, *, id: str | None = None) -> None:
        super().__init__(id=id)
        self.name_text = name
        self.points: tuple[list[int], list[float]] = ([], [])

    def on_mount(self) -> None:
        self.display = False  # no room taken until there is something to plot

    def set_points(self, name: str, steps: list[int], values: list[float]) -> None:
        self.name_text, self.points = name, (steps, values)
        self.display = bool(values)
        self._draw()

    def on_resize(self) -> None:
        self._draw()

    def _draw(self) -> None:
        width = self.size.width or 80
        height = max(1, (self.size.height or 4) - 2)
        self.update(plot(self.name_text, *self.points, width=width, height=height))
