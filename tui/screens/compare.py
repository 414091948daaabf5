"""A comparison's results in the terminal: the per-method table and its two plots.

It reads what `primer compare` wrote (results.json in the comparison's folder) and
draws the same plots as the PNGs beside it, as terminal plots with axes, values and
a legend: success against PPO steps (median over seeds, with the min and max as
thin lines) and success against the feedback a person gave (each seed).
"""

from pathlib import Path
from statistics import median
from typing import Any

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.widgets import DataTable, Footer, Static
from textual_plotext import PlotextPlot

from core.common.fileio import MAX_JSON_FILE, read_bounded
from core.common.jsonl import stored_loads
from core.store.defaults import default_study
from core.study.compare.plots import COLOURS, count_text, curve_band, round_ticks
from core.study.compare.report import summary as summarise
from core.study.compare.spec import METHOD_NAMES, Row, feedback_items
from tui.markup import lit
from tui.screens.base import PrimerScreen

PLOTS = ("success against PPO steps", "success against feedback")
SIDE_BY_SIDE = 150
"""Columns from which the table and the plot stand side by side."""


def load_results(folder: Path) -> tuple[list[Row], dict[str, Any]] | str:
    """The rows and summary in `folder`, or a sentence saying why there are none."""
    path = folder / "results.json"
    if not path.exists():
        return f"no comparison in {folder} yet: run `primer compare {default_study()} -w {folder}`"
    try:
        raw = stored_loads(read_bounded(path, MAX_JSON_FILE))  # not a FIFO, a folder, nor a giant
        rows = [Row.from_json(r) for r in raw["rows"]]
        # The table is the rows' own summary, made again here: a stored one could say anything.
        summary = summarise(rows)
        return rows, summary
    except (OSError, ValueError, KeyError, TypeError, RecursionError, OverflowError) as exc:
        return f"{path} is not a comparison's results ({str(exc)[:200]})"


def rgb(colour: str) -> tuple[int, int, int]:
    """`#1f77b4` as plotext's (r, g, b)."""
    return int(colour[1:3], 16), int(colour[3:5], 16), int(colour[5:7], 16)


def legend(rows: list[Row]) -> str:
    """Every method of `rows` in its plot colour: the plot's legend, drawn beside it, never on it."""
    shown = [m for m in METHOD_NAMES if any(r.method == m for r in rows)]
    return "  ".join(f"[{COLOURS[m]}]■[/] {m}" for m in shown)


class ComparePlot(PlotextPlot):
    """One of PLOTS for the rows it is given: a colour per method (its legend is `legend`),
    success in percent on round ticks, counts written as the table writes them."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.rows: list[Row] = []
        self.which = 0

    def show(self, rows: list[Row], which: int) -> None:
        self.rows, self.which = rows, which
        plt = self.plt
        plt.clear_figure()
        top = self._steps(plt) if which == 0 else self._feedback(plt)
        ticks = round_ticks(top, 4)
        plt.xticks(ticks, [count_text(t) for t in ticks])
        plt.xlim(0, ticks[-1])
        plt.ylim(0, 100)
        plt.yticks([0, 25, 50, 75, 100], ["0%", "25%", "50%", "75%", "100%"])
        plt.title(PLOTS[which])
        self.refresh()

    def _steps(self, plt: Any) -> float:
        """Each method's median validation success by PPO steps (min and max as dots); one with
        no rounds as a level at its final success. The largest step count drawn."""
        top = 0.0
        for method in METHOD_NAMES:
            mine = [r for r in self.rows if r.method == method]
            if not mine:
                continue
            colour = rgb(COLOURS[method])
            xs, mid, lo, hi = curve_band(mine)
            if not xs:
                plt.hline(100 * median(r.success for r in mine), color=colour)
                continue
            top = max(top, *xs)
            plt.plot(xs, [100 * v for v in mid], marker="braille", color=colour)
            if len(mine) > 1:
                plt.plot(xs, [100 * v for v in lo], marker="dot", color=colour)
                plt.plot(xs, [100 * v for v in hi], marker="dot", color=colour)
        plt.xlabel("PPO steps (primitives included)")
        return top

    def _feedback(self, plt: Any) -> float:
        top = 0.0
        for method in METHOD_NAMES:
            mine = [r for r in self.rows if r.method == method]
            if mine:
                xs = [feedback_items(r) for r in mine]
                top = max(top, *xs)
                plt.scatter(xs, [100 * r.success for r in mine], color=rgb(COLOURS[method]), marker="●")
        plt.xlabel("feedback items a person gave")
        return top


class CompareScreen(PrimerScreen[None]):
    BINDINGS = [
        Binding("p", "next_plot", "other plot"),
        Binding("r", "reload", "reload"),
        Binding("q,escape", "back", "back"),
    ]

    def __init__(self, folder: Path) -> None:
        super().__init__()
        self.folder = folder
        self.which = 0

    def compose(self) -> ComposeResult:
        yield Static(f" [b]Comparison[/b] {lit(self.folder)}", id="cmp-title")
        with Horizontal(id="cmp-body"):
            yield DataTable(id="cmp-table", cursor_type="row", zebra_stripes=True)
            with Vertical(id="cmp-plots"):
                yield ComparePlot(id="cmp-plot")
                yield Static("", id="cmp-legend")
        yield Static("", id="cmp-note")
        yield Footer()

    def on_mount(self) -> None:
        table = self.query_one(DataTable)
        table.add_columns("method", "success", "range", "sampled", "feedback", "PPO steps", "seeds")
        self.action_reload()

    def on_resize(self) -> None:
        # Side by side the table (every column) and a readable plot need about 150 columns;
        # below that the table goes above the plot.
        narrow = self.size.width < SIDE_BY_SIDE
        self.query_one("#cmp-body").set_class(narrow, "-narrow")
        # Stacked in a short window the table scrolls, so the plot keeps rows enough to read.
        self.query_one(DataTable).styles.max_height = max(4, self.size.height // 4) if narrow else None

    def action_reload(self) -> None:
        loaded = load_results(self.folder)
        table = self.query_one(DataTable)
        table.clear()
        note = self.query_one("#cmp-note", Static)
        if isinstance(loaded, str):
            note.update(f" {lit(loaded, 300)}")
            self.query_one(ComparePlot).show([], self.which)
            self.query_one("#cmp-legend", Static).update("")
            return
        rows, summary = loaded
        for method, s in summary.items():
            land = s["success"]
            table.add_row(
                lit(method, 40),
                f"{100 * float(land['median']):.0f}%",
                f"{100 * float(land['min']):.0f}-{100 * float(land['max']):.0f}%",
                f"{100 * float(s['success_sampled']['median']):.0f}%",
                f"{float(s['feedback_items']['median']):.0f}",
                f"{float(s['ppo_steps']['median']):,.0f}",
                lit(",".join(map(str, s["seeds"])), 60),
            )
        note.update(
            " success: median over seeds, unseen seeds, most likely actions · range: min-max · sampled:"
            " sampled actions"
        )
        self.query_one(ComparePlot).show(rows, self.which)
        self.query_one("#cmp-legend", Static).update(legend(rows))

    def action_next_plot(self) -> None:
        self.which = (self.which + 1) % len(PLOTS)
        plot = self.query_one(ComparePlot)
        plot.show(plot.rows, self.which)

    def action_back(self) -> None:
        self.dismiss(None)
