"""A comparison's results in the terminal: the per-method table and its two plots.

It reads what `primer compare` wrote (results.json in the comparison's folder) and
draws the same plots as the PNGs beside it, as terminal plots with axes, values and
a legend: success against PPO steps (median over seeds, with the min and max as
thin lines) and success against the feedback a person gave (each seed).
"""

import json
from pathlib import Path
from typing import Any

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal
from textual.widgets import DataTable, Footer, Static
from textual_plotext import PlotextPlot

from core.compare.plots import curve_band
from core.compare.report import feedback_items
from core.compare.spec import METHODS, Row
from core.defaults import default_study
from tui.screens.base import PrimerScreen

PLOTS = ("success against PPO steps", "success against feedback")


def load_results(folder: Path) -> tuple[list[Row], dict[str, Any]] | str:
    """The rows and summary in `folder`, or a sentence saying why there are none."""
    path = folder / "results.json"
    if not path.exists():
        return f"no comparison in {folder} yet: run `primer compare {default_study()} -w {folder}`"
    try:
        raw = json.loads(path.read_text(encoding="utf-8"))
        return [Row.from_json(r) for r in raw["rows"]], dict(raw["summary"])
    except (ValueError, KeyError, TypeError) as exc:
        return f"{path} is not a comparison's results ({exc})"


class ComparePlot(PlotextPlot):
    """One of PLOTS for the rows it is given."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.rows: list[Row] = []
        self.which = 0

    def show(self, rows: list[Row], which: int) -> None:
        self.rows, self.which = rows, which
        plt = self.plt
        plt.clear_figure()
        if which == 0:
            self._steps(plt)
        else:
            self._feedback(plt)
        plt.ylim(0, 100)
        plt.ylabel("success %")
        plt.title(PLOTS[which])
        self.refresh()

    def _steps(self, plt: Any) -> None:
        for method in METHODS:
            mine = [r for r in self.rows if r.method == method]
            xs, mid, lo, hi = curve_band(mine)
            if not xs:
                continue
            plt.plot(xs, [100 * v for v in mid], label=f"{method} median", marker="braille")
            if len(mine) > 1:
                plt.plot(xs, [100 * v for v in lo], marker="dot")
                plt.plot(xs, [100 * v for v in hi], marker="dot")
        plt.xlabel("PPO steps (primitives included)")

    def _feedback(self, plt: Any) -> None:
        for method in METHODS:
            mine = [r for r in self.rows if r.method == method]
            if mine:
                plt.scatter([feedback_items(r) for r in mine], [100 * r.success for r in mine], label=method)
        plt.xlabel("feedback items a person gave")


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
        yield Static(f" [b]Comparison[/b] {self.folder}", id="cmp-title")
        with Horizontal(id="cmp-body"):
            yield DataTable(id="cmp-table", cursor_type="row", zebra_stripes=True)
            yield ComparePlot(id="cmp-plot")
        yield Static("", id="cmp-note")
        yield Footer()

    def on_mount(self) -> None:
        table = self.query_one(DataTable)
        table.add_columns("method", "success", "range", "sampled", "feedback", "PPO steps", "seeds")
        self.action_reload()

    def on_resize(self) -> None:
        # Side by side the plot needs about 110 columns; below that the table goes above it.
        self.query_one("#cmp-body").set_class(self.size.width < 110, "-narrow")

    def action_reload(self) -> None:
        loaded = load_results(self.folder)
        table = self.query_one(DataTable)
        table.clear()
        note = self.query_one("#cmp-note", Static)
        if isinstance(loaded, str):
            note.update(f" {loaded}")
            self.query_one(ComparePlot).show([], self.which)
            return
        rows, summary = loaded
        for method, s in summary.items():
            land = s["success"]
            table.add_row(
                method,
                f"{100 * land['median']:.0f}%",
                f"{100 * land['min']:.0f}-{100 * land['max']:.0f}%",
                f"{100 * s['success_sampled']['median']:.0f}%",
                f"{s['feedback_items']['median']:.0f}",
                f"{s['ppo_steps']['median']:,.0f}",
                ",".join(map(str, s["seeds"])),
            )
        note.update(
            " success: median over seeds on unseen evaluation seeds, most likely actions; range: min-max"
            " over seeds; sampled: with sampled actions. p: other plot"
        )
        self.query_one(ComparePlot).show(rows, self.which)

    def action_next_plot(self) -> None:
        self.which = (self.which + 1) % len(PLOTS)
        plot = self.query_one(ComparePlot)
        plot.show(plot.rows, self.which)

    def action_back(self) -> None:
        self.dismiss(None)
