"""The judge screen: two clips of a primitive's behaviour; an answer is stored at once with its
seconds, a skip stores nothing, undo removes the last answer."""

from pathlib import Path
from typing import Any

import pytest

from core.store.comparisons import list_comparisons
from core.store.effort import effort_summary
from core.store.workspace import Workspace
from tests.tui.conftest import settle, until
from tui.app import PrimerApp
from tui.screens.judge import JudgeScreen


async def test_judge_skip_undo_and_leave(demo_ws_path: Path, halfcell: type[Any]) -> None:
    app = PrimerApp(demo_ws_path, halfcell, screen="judge", primitives=["p1"])
    async with app.run_test(size=(80, 24)) as pilot:
        await settle(pilot)
        screen = app.screen
        assert isinstance(screen, JudgeScreen) and len(screen.pairs) == 10 and not screen.busy
        assert await until(pilot, lambda: all(view.image is not None for view in screen.views))
        await pilot.press("2")  # the right clip is better
        await pilot.press("s")  # too close to call
        await pilot.press("left")
        await pilot.pause()
        assert (len(screen.answers), screen.skipped, screen.index) == (2, 1, 3)
        with Workspace.open(demo_ws_path) as ws:
            judged = list_comparisons(ws, ("judge",))
            assert [c.who for c in judged] == ["person", "person"]
            assert all(c.seconds is not None and c.seconds >= 0 for c in judged)
            assert effort_summary(ws)["choices"]["judge"] == 3  # the skip took a person's time too
        first = screen.pairs[0]
        with Workspace.open(demo_ws_path) as ws:
            assert (
                ws.query("SELECT seed FROM segments WHERE id = ?", (judged[0].better,))[0][0] == first[1].seed
            )
        await pilot.press("u")
        await pilot.pause()
        assert screen.index == 2 and len(screen.answers) == 1
        with Workspace.open(demo_ws_path) as ws:
            assert len(list_comparisons(ws, ("judge",))) == 1
        title = str(screen.query_one("#judge-title").render())
        assert "pair 3 of 10" in title and "1 judged" in title
        with Workspace.open(demo_ws_path) as ws, ws.transaction() as db:  # another command removes it
            db.execute("DELETE FROM comparisons WHERE source = 'judge'")
        await pilot.press("u")
        await pilot.pause()
        assert any("is gone (removed by another command)" in n.message for n in app._notifications)
        assert not screen.answers and "0 judged" in str(screen.query_one("#judge-title").render())
        await pilot.press("q")
        assert not isinstance(app.screen, JudgeScreen)


async def test_judge_screen_refuses_a_primitive_that_is_not_there(
    demo_ws_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from core.cli import main

    assert main(["tui", "-w", str(demo_ws_path), "--screen", "judge"]) == 2
    assert "--primitives NAME" in capsys.readouterr().err
    assert main(["tui", "-w", str(demo_ws_path), "--screen", "judge", "--primitives", "nope"]) == 2
    assert "nope" in capsys.readouterr().err


async def test_judge_screen_at_80x24(demo_ws_path: Path, halfcell: type[Any]) -> None:
    from tests.tui.test_small_terminal import footer_fits, help_lists_every_key

    app = PrimerApp(demo_ws_path, halfcell, screen="judge", primitives=["p1"])
    async with app.run_test(size=(80, 24)) as pilot:
        await settle(pilot)
        footer_fits(app)
        status = str(app.screen.query_one("#judge-status").render())
        assert "2/→ right better" in status and "s can't tell" in status
        await help_lists_every_key(pilot)
