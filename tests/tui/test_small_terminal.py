"""At 80x24 what a person needs is on screen: state first, no word or number cut, `?` lists every key."""

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from textual.pilot import Pilot
from textual.widgets import DataTable, Footer, Label, Static

from core.store.workspace import Workspace
from tests.tui.conftest import settle
from tui.app import PrimerApp
from tui.screens.help import KeysHelp

MakeApp = Callable[..., PrimerApp]
SIZE = (80, 24)


def footer_fits(app: PrimerApp) -> None:
    """Every key the footer shows ends inside the terminal: nothing is cut mid-word."""
    footer = app.screen.query_one(Footer)
    keys = list(footer.children)
    assert keys, "the footer shows keys"
    used = sum(k.outer_size.width for k in keys)
    assert used <= SIZE[0] and footer.virtual_size.width <= SIZE[0], [str(k.render()) for k in keys]


def text_of(widget: Static) -> str:
    return str(widget.render())


async def help_lists_every_key(pilot: Pilot[Any]) -> None:
    screen = pilot.app.screen
    bindings = [b for bs in screen._bindings.key_to_bindings.values() for b in bs]
    expected = {b.tooltip or b.description for b in bindings if not b.action.startswith(("app.", "screen."))}
    await pilot.press("question_mark")
    await pilot.pause()
    overlay = pilot.app.screen
    assert isinstance(overlay, KeysHelp)
    listed = {what for _, what in overlay.keys}
    assert expected - listed == {"keys"}  # all but `?` itself
    await pilot.press("escape")
    await pilot.pause()
    assert pilot.app.screen is screen


@pytest.mark.parametrize("start", ["episodes", "goals", "jobs"])
async def test_footer_fits_and_help_lists_every_key(make_app: MakeApp, start: str) -> None:
    app = make_app(screen=start)
    async with app.run_test(size=SIZE) as pilot:
        await settle(pilot)
        footer_fits(app)
        await help_lists_every_key(pilot)


async def test_label_screen_at_80x24(make_app: MakeApp, ws_path: Path) -> None:
    from core.feedback.autolabel import label_auto
    from core.learn.discriminator import DiscriminatorConfig, train_discriminator

    with Workspace.open(ws_path) as ws:
        label_auto(ws, "stable", "lunarlander:stable", 80, seed=0)
        train_discriminator(ws, "stable", DiscriminatorConfig(max_epochs=20, patience=5))
    app = make_app(screen="label", goal="stable", episode=2)
    async with app.run_test(size=SIZE) as pilot:
        await settle(pilot)
        await pilot.press("right", "right", "space", "right")
        await pilot.pause()
        title = app.screen.query_one("#label-title", Static)
        assert text_of(title).startswith(" step 3/")  # the step survives any cut at the end
        status = app.screen.query_one("#label-status", Static)
        text = text_of(status)
        assert "range 2..3" in text and "p(goal) 0." in text and "this frame" in text
        # The status wraps instead of being cut: its rows hold all of it.
        assert status.size.height >= 2 and status.size.height * status.size.width >= len(text)
        footer_fits(app)
        await help_lists_every_key(pilot)


async def test_primitive_numbers_are_never_cut(demo_ws_path: Path, halfcell: type[Any]) -> None:
    from tui.screens.goals import GoalsScreen

    app = PrimerApp(demo_ws_path, halfcell, screen="goals")
    async with app.run_test(size=SIZE) as pilot:
        screen = app.screen
        assert isinstance(screen, GoalsScreen)
        from core.learn.evaluation import EvalReport, HoldRate, Mean, Success

        report = EvalReport(
            "p1",
            100,
            (1, 100),
            Mean(-733.6, (-800.0, -700.0)),
            300.0,
            hold_rate=HoldRate(0.571, (0.5, 0.6), "lunarlander:stable", (50, 400), 100, 35_000),
            success=Success(0.0, 0, (0.0, 0.04), "landing"),
        )
        for name in ("p1", "p2", "p3", "p4"):
            screen.evals[name] = report
        screen.refresh_tables()
        await pilot.pause()
        for table in screen.query(DataTable):
            assert table.virtual_size.width <= table.size.width, table.id  # nothing off the edge
        cells = [str(c) for c in screen.query_one("#prim-table", DataTable).get_row("p1")]
        assert any("ret -734 · 100 ep @1" in c for c in cells), cells


async def test_dialog_titles_wrap_at_80x24(make_app: MakeApp) -> None:
    app = make_app()
    async with app.run_test(size=SIZE) as pilot:
        await settle(pilot)
        await pilot.press("g")
        await pilot.pause()
        label = app.screen.query(Label).first()
        text = text_of(label)
        assert "esc: cancel" in text
        assert label.size.height * label.size.width >= len(text), (label.size, text)


async def test_demo_title_fits_at_80x24(demo_ws_path: Path, halfcell: type[Any]) -> None:
    from tests.tui.test_demo_screen import wait_previews
    from tui.screens.demo import DemoScreen

    app = PrimerApp(
        demo_ws_path, halfcell, screen="demo", primitives=["p1", "p2", "repeat:2"], segment=5, seed=1234
    )
    async with app.run_test(size=SIZE) as pilot:
        screen = app.screen
        assert isinstance(screen, DemoScreen)
        await wait_previews(pilot, screen)
        screen.show_title()
        title = text_of(screen.query_one("#demo-title", Static))
        assert title.rstrip().endswith("seed 1234") and len(title) <= SIZE[0]
        status = text_of(screen.query_one("#demo-status", Static))
        assert "previews in" in status[: SIZE[0]]  # what it measured is not cut off
        footer_fits(app)
        await help_lists_every_key(pilot)


async def test_where_a_job_runs_is_on_screen_at_80x24(make_app: MakeApp, ws_path: Path) -> None:
    from core.jobs import create_job, update_job

    # The widest row a case study makes: the longest kind, a four-digit time, a 24-character place.
    with Workspace.open(ws_path) as ws:
        create_job(ws, "discriminator", "stable", {}, total=1, backend="ray")
        job = create_job(ws, "ppo", "stabilize", {}, total=900_000, backend="ray")
        update_job(
            ws,
            job.id,
            state="done",
            step=900_000,
            place="3 tasks on vm/1a5981",
            started_at=0.0,
            finished_at=1570.0,
        )
    app = make_app(screen="jobs")
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        table = app.screen.query_one("#jobs-table", DataTable)
        columns = list(table.columns.values())
        upto = next(i for i, c in enumerate(columns) if str(c.label) == "where")
        right_edge = sum(c.get_render_width(table) for c in columns[: upto + 1])
        assert right_edge <= SIZE[0], [(str(c.label), c.get_render_width(table)) for c in columns]
        assert any(str(c).startswith("ray: 3 tasks on vm/1a") for c in table.get_row(str(job.id)))


async def test_a_window_grown_past_what_is_drawn_keeps_the_app(make_app: MakeApp) -> None:
    """Grown to 5000x5000 (a pseudo-terminal set so, a font made tiny): drawn in the top-left
    2000x1000 and said once; the app goes on."""
    app = make_app()
    async with app.run_test(size=SIZE) as pilot:
        await settle(pilot)
        for _ in range(2):
            await pilot.resize_terminal(5000, 5000)
        assert app.size == (2000, 1000) and app.is_running
        said = [n.message for n in app._notifications if "top-left corner" in n.message]
        assert len(said) == 1 and "5000x5000" in said[0]
        await pilot.resize_terminal(*SIZE)
        assert app.size == SIZE
