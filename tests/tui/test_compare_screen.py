"""The compare screen: the per-method table and the terminal plots of a comparison's results."""

from collections.abc import Callable
from pathlib import Path

import pytest

from core.study.compare.report import write
from core.study.compare.spec import CompareConfig, Feedback, Row
from tests.tui.conftest import until
from tui.app import PrimerApp
from tui.screens.compare import ComparePlot, CompareScreen
from tui.screens.goals import GoalsScreen


def row(method: str, seed: int, landing: float, steps: int) -> Row:
    return Row(
        method=method,
        seed=seed,
        success=landing,
        success_ci95=(max(0.0, landing - 0.05), min(1.0, landing + 0.05)),
        success_sampled=landing / 2,
        success_sampled_ci95=(0.0, 1.0),
        mean_return=100.0 * landing,
        episodes=100,
        feedback=Feedback(labels=600, demonstration_choices=120, judged_pairs=200 * (method == "primer")),
        ppo_steps=steps,
        wall_seconds=60.0,
        curve=((steps // 2, landing / 2), (steps, landing)) if method != "bc" else (),
    )


def results(folder: Path) -> None:
    folder.mkdir()
    rows = [
        row(m, s, 0.9 - 0.3 * k + 0.02 * s, 1_000_000)
        for k, m in enumerate(("primer", "drlhp", "bc"))
        for s in (0, 1, 2)
    ]
    write(folder, CompareConfig(methods=("primer", "drlhp", "bc")), rows)


async def test_the_table_and_both_plots(make_app: Callable[..., PrimerApp], tmp_path: Path) -> None:
    results(tmp_path / "cmp")
    app = make_app(screen="goals", compare=tmp_path / "cmp")
    async with app.run_test(size=(160, 40)) as pilot:
        assert isinstance(app.screen, GoalsScreen)
        await pilot.press("C")
        assert await until(pilot, lambda: isinstance(app.screen, CompareScreen))
        assert not app.screen.query_one("#cmp-body").has_class("-narrow")  # side by side
        table = app.screen.query_one("#cmp-table")
        cells = [str(table.get_row_at(i)) for i in range(table.row_count)]  # type: ignore[attr-defined]
        assert table.row_count == 3 and "primer" in cells[0] and "92%" in cells[0]  # median of 90, 92, 94
        plot = app.screen.query_one(ComparePlot)
        assert plot.which == 0 and len(plot.rows) == 9
        # Every method is named, bc too (it has no rounds: a level, not a curve).
        legend = str(app.screen.query_one("#cmp-legend").render())
        assert all(m in legend for m in ("primer", "drlhp", "bc"))
        await pilot.press("p")
        assert await until(pilot, lambda: plot.which == 1)
        await pilot.press("q")
        assert isinstance(app.screen, GoalsScreen)


async def test_no_comparison_yet_says_how_to_make_one(
    make_app: Callable[..., PrimerApp], tmp_path: Path
) -> None:
    app = make_app(screen="compare", compare=tmp_path / "none")
    async with app.run_test(size=(80, 24)) as pilot:
        assert await until(pilot, lambda: isinstance(app.screen, CompareScreen))
        note = str(app.screen.query_one("#cmp-note").render())
        assert "primer compare lunarlander" in note
        assert app.screen.query_one("#cmp-body").has_class("-narrow")  # the table above the plot


def test_a_missing_comparison_folder_is_refused_in_one_line(
    ws_path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from core.cli import main

    missing = tmp_path / "missing"
    for extra in (["--compare", str(missing)], ["--screen", "compare", "--compare", str(missing)]):
        assert main(["tui", "-w", str(ws_path), *extra]) == 2
        err = capsys.readouterr().err
        assert "no comparison at" in err and len(err.strip().splitlines()) == 1


async def test_at_both_sizes_every_column_and_every_method_shows(
    make_app: Callable[..., PrimerApp], tmp_path: Path
) -> None:
    results(tmp_path / "cmp")
    for size in ((120, 40), (80, 24)):
        app = make_app(screen="compare", compare=tmp_path / "cmp")
        async with app.run_test(size=size) as pilot:
            await pilot.pause()
            screen = app.screen
            assert isinstance(screen, CompareScreen) and screen.query_one("#cmp-body").has_class("-narrow")
            table = screen.query_one("#cmp-table")
            assert table.region.width <= size[0] and table.virtual_size.width <= size[0]
            legend = str(screen.query_one("#cmp-legend").render())
            assert all(m in legend for m in ("primer", "drlhp", "bc"))
            assert screen.query_one(ComparePlot).region.height >= 8


def test_ticks_are_round_and_written_as_the_table_writes_counts() -> None:
    from core.study.compare.plots import count_text, round_ticks

    assert round_ticks(4_628_480, 4) == [0, 2_000_000, 4_000_000, 6_000_000]
    assert round_ticks(3826, 4) == [0, 1000, 2000, 3000, 4000]
    assert [count_text(t) for t in round_ticks(250, 5)] == ["0", "50", "100", "150", "200", "250"]


def test_the_table_is_the_rows_own_summary_whatever_the_file_says(tmp_path: Path) -> None:
    """A stored summary changed to say bc lands always, or to name a method with no rows, is
    not what the table shows: it is made again from the checked rows."""
    import json

    from core.study.compare.report import summary
    from tui.screens.compare import load_results

    folder = tmp_path / "cmp"
    results(folder)
    path = folder / "results.json"
    raw = json.loads(path.read_text())
    truth = summary([Row.from_json(r) for r in raw["rows"]])
    raw["summary"]["bc"]["success"] = {"median": 1.0, "min": 1.0, "max": 1.0}
    raw["summary"]["evil\x1b[31m"] = raw["summary"]["bc"]
    path.write_text(json.dumps(raw))
    loaded = load_results(folder)
    assert not isinstance(loaded, str) and loaded[1] == truth
