"""The demonstration screen driven with keys: previews, choices, comparisons, the saved episode."""

import sys
import time
from pathlib import Path
from typing import Any

from textual.pilot import Pilot

from core.store.comparisons import list_comparisons
from core.store.demonstrations import list_demos
from core.store.episodes import get_episode
from core.store.workspace import Workspace
from tests.tui.conftest import until
from tui.app import PrimerApp
from tui.screens.demo import DemoScreen
from tui.widgets.frame_view import FrameView


async def wait_previews(pilot: Pilot[Any], screen: DemoScreen, timeout: float = 60) -> None:
    deadline = time.monotonic() + timeout
    while (not screen.previews or screen.busy) and time.monotonic() < deadline:
        await pilot.pause(0.05)
    assert screen.previews, f"no previews after {timeout} s ({screen.busy})"


async def test_choose_resample_and_leave(demo_ws_path: Path, halfcell: type[Any]) -> None:
    app = PrimerApp(
        demo_ws_path, halfcell, screen="demo", primitives=["p1", "p2", "repeat:0"], segment=10, seed=40
    )
    async with app.run_test(size=(120, 40)) as pilot:
        screen = app.screen
        assert isinstance(screen, DemoScreen)
        await wait_previews(pilot, screen)
        assert [s.label for s in screen.previews] == ["p1", "p2", "repeat:0"]
        # The footer offers the menu's digits as one group, and no digit past it.
        offered = {b.key for _, b, _, _ in screen.active_bindings.values() if b.action.startswith("choose")}
        assert offered == {"1", "2", "3"}
        preview = screen.query_one("#preview-1", FrameView)
        first = preview.image
        assert await until(
            pilot, lambda: preview.image is not None and preview.image is not first
        )  # it plays
        assert "p2" in preview.caption
        before = [s.actions.tolist() for s in screen.previews]
        await pilot.press("r")
        await wait_previews(pilot, screen)
        assert [s.actions.tolist() for s in screen.previews] != before
        for key in ("1", "2", "3"):
            await pilot.press(key)
            await wait_previews(pilot, screen)
        await pilot.press("9")  # not in the menu: nothing happens
        assert screen.session is not None and screen.session.decision == 3
        assert "decision 4" in str(screen.query_one("#demo-title").render())
        await pilot.press("q")
        await pilot.pause()
    with Workspace.open(demo_ws_path) as ws:
        [demo] = list_demos(ws)
        assert demo.state == "stopped" and demo.choices == 3 and demo.who == "person"
        comps = list_comparisons(ws, demo_id=demo.id)
        assert len(comps) == 6
        assert [c.better_label for c in comps[::2]] == ["p1", "p2", "repeat:0"]
        assert get_episode(ws, demo.episode_id or 0).source == "demo"


async def test_end_then_start_another(demo_ws_path: Path, halfcell: type[Any]) -> None:
    app = PrimerApp(demo_ws_path, halfcell, screen="demo", primitives=["p1", "p2"], segment=10, seed=50)
    async with app.run_test(size=(80, 24)) as pilot:
        screen = app.screen
        assert isinstance(screen, DemoScreen)
        await wait_previews(pilot, screen)
        await pilot.press("2")
        await wait_previews(pilot, screen)
        await pilot.press("e")
        await pilot.pause()
        assert screen.session is not None and screen.session.done
        assert "n: new demonstration" in str(screen.query_one("#demo-status").render())
        await pilot.press("n")
        await wait_previews(pilot, screen)
        assert screen.session.seed == 51
        await pilot.press("q")
        await pilot.pause()
    with Workspace.open(demo_ws_path) as ws:
        demos = list_demos(ws)
        assert [(d.seed, d.choices, d.state) for d in demos] == [(50, 1, "stopped")]  # nothing chosen in 51


async def test_reached_from_the_goals_screen(demo_ws_path: Path, halfcell: type[Any]) -> None:
    from tui.screens.demo_setup import DemoSetup

    app = PrimerApp(demo_ws_path, halfcell, screen="goals")
    async with app.run_test(size=(120, 40)) as pilot:
        await pilot.press("D")
        await pilot.pause()
        assert isinstance(app.screen, DemoSetup)
        await pilot.press("down", "space")  # drop p2 from the menu
        await pilot.click("#demo-segment")
        await pilot.press("end", "backspace", "backspace", *"1001", "enter")  # kept, and refused
        await pilot.pause()
        assert isinstance(app.screen, DemoSetup)
        assert any(
            "N must be from 1 to 1,000" in str(n.message) and "not 1001" in str(n.message)
            for n in app._notifications
        )
        await pilot.press(*["backspace"] * 4, *"15", "enter")
        await pilot.pause()
        screen = app.screen
        assert isinstance(screen, DemoScreen)
        assert screen.labels == ["p1", "p3", "p4"] and screen.segment == 15
        await wait_previews(pilot, screen)
        assert all(len(s.actions) == 15 for s in screen.previews)
        await pilot.press("q")
        await pilot.pause()


async def test_reward_model_and_a_primitive_on_it_from_the_goals_screen(
    demo_ws_path: Path, halfcell: type[Any]
) -> None:
    from core.feedback.previews import parse_menu
    from core.jobs import list_jobs
    from tui.screens.goals import GoalsScreen
    from tui.screens.reward_setup import RewardPrimitiveModal

    with Workspace.open(demo_ws_path) as ws:
        from core.feedback.demonstration import DemoSession

        s = DemoSession(ws, parse_menu(ws, "p1,p2,p3"), segment=10, seed=3)
        for k in range(6):
            s.previews()
            s.choose(k % 3)
        s.stop()
        s.close()
    app = PrimerApp(demo_ws_path, halfcell, screen="goals")
    async with app.run_test(size=(120, 40)) as pilot:
        screen = app.screen
        assert isinstance(screen, GoalsScreen)
        await pilot.press("W")
        deadline = time.monotonic() + 60
        while "held-out accuracy" not in str(screen.query_one("#eval-line").render()):
            assert time.monotonic() < deadline
            await pilot.pause(0.2)
        await pilot.press("P")
        await pilot.pause()
        assert isinstance(app.screen, RewardPrimitiveModal)
        await pilot.click("#rw-steps")
        await pilot.press("end", *["backspace"] * 7, *"512")
        await pilot.click("#rw-learners")
        await pilot.press("end", *["backspace"] * 3, "2", "enter")
        await pilot.pause()
        with Workspace.open(demo_ws_path) as ws:
            [job] = list_jobs(ws)
        assert job.kind == "preference" and job.config["bc_init"] is True
        # 512 steps each run one whole rollout of the task's PPO settings (16 envs x 1024 steps).
        assert job.config["steps"] == 512 and job.config["candidates"] == 2 and job.total == 2 * 16 * 1024
        from core.jobs import cancel_job

        with Workspace.open(demo_ws_path) as ws:
            cancel_job(ws, job.id)


async def test_evaluation_view_reports_and_plays(demo_ws_path: Path, halfcell: type[Any]) -> None:
    from tui.screens.evaluation import EvaluationScreen

    app = PrimerApp(demo_ws_path, halfcell, screen="goals")
    async with app.run_test(size=(120, 40)) as pilot:
        await pilot.press("tab", "v")
        await pilot.pause()
        screen = app.screen
        assert isinstance(screen, EvaluationScreen) and screen.primitive == "p1"
        deadline = time.monotonic() + 90
        while not screen.recorded or screen.step < 3:
            assert time.monotonic() < deadline, "no playback"
            await pilot.pause(0.2)
        report = str(screen.query_one("#eval-report").render())
        assert "landing" in report and "return" in report and "unseen seeds" in report
        assert screen.query_one(FrameView).image is not None
        assert screen.query_one("#eval-episodes").option_count == 20  # type: ignore[attr-defined]
        await pilot.press("down", "down")
        await pilot.pause()
        assert screen.current is screen.recorded[2]
        await pilot.press("q")
        await pilot.pause()
    with Workspace.open(demo_ws_path) as ws:
        from core.store.episodes import list_episodes

        # Every evaluation episode of the view is listed and can be played back.
        assert [e.source for e in list_episodes(ws)][-20:] == ["eval"] * 20


async def test_preview_workers_start_inside_the_running_app(
    demo_ws_path: Path, halfcell: type[Any], monkeypatch: Any
) -> None:
    """Inside the app sys.stderr is Textual's stand-in (fileno -1): the workers still start."""
    from multiprocessing import resource_tracker

    from core.feedback.preview_worker import PreviewPool

    # A tracker that is not running yet: the pool's first spawn starts it, as in a fresh `primer tui`.
    fresh = resource_tracker.ResourceTracker()
    monkeypatch.setattr(resource_tracker, "_resource_tracker", fresh)
    for name in ("ensure_running", "getfd", "register", "unregister"):  # all bound to the tracker
        monkeypatch.setattr(resource_tracker, name, getattr(fresh, name))
    app = PrimerApp(demo_ws_path, halfcell, screen="demo", primitives=["p1", "p2"], segment=5, seed=70)
    try:
        async with app.run_test(size=(120, 40)) as pilot:
            screen = app.screen
            assert isinstance(screen, DemoScreen)
            await wait_previews(pilot, screen)
            assert isinstance(screen.previewer, PreviewPool), [n.message for n in app._notifications]
            assert sys.stderr.fileno() == -1  # still the app's stand-in once the workers are up
            assert not [n for n in app._notifications if "in-process" in n.message]
            await pilot.press("q")
            await pilot.pause()
    finally:
        fresh._stop()


async def test_the_menu_dialog_offers_the_envs_own_actions(demo_ws_path: Path, halfcell: type[Any]) -> None:
    from textual.widgets import SelectionList

    from tui.screens.demo_setup import DemoSetup

    repeats = ["repeat:0", "repeat:1", "repeat:2", "repeat:3"]
    for keep, chosen in ((4, ["p1", "p2", "p3", "p4"]), (1, ["p1", *repeats])):
        with Workspace.open(demo_ws_path) as ws, ws.transaction() as db:
            for name in ["p1", "p2", "p3", "p4"][keep:]:
                db.execute("DELETE FROM primitives WHERE name = ?", (name,))
        app = PrimerApp(demo_ws_path, halfcell, screen="goals")
        async with app.run_test(size=(120, 40)) as pilot:
            await pilot.press("D")
            await pilot.pause()
            assert isinstance(app.screen, DemoSetup)
            menu = app.screen.query_one(SelectionList)
            values = [menu.get_option_at_index(i).value for i in range(menu.option_count)]
            assert values[keep:] == repeats
            assert "repeat:2 (main)" in str(menu.get_option_at_index(keep + 2).prompt)
            # With one primitive the env's actions are chosen too: a menu of one compares nothing.
            assert list(menu.selected) == chosen
            await pilot.press("escape")


async def test_keys_before_the_previews_are_refused_with_one_note(
    demo_ws_path: Path, halfcell: type[Any]
) -> None:
    app = PrimerApp(demo_ws_path, halfcell, screen="demo", primitives=["p1", "p2"], segment=10, seed=41)
    async with app.run_test(size=(120, 40)) as pilot:
        screen = app.screen
        assert isinstance(screen, DemoScreen)
        screen.previews = []  # as while they are computed
        for _ in range(50):
            screen.action_choose(0)
        await pilot.pause()
        notes = [n for n in app._notifications if "not shown yet" in str(n.message)]
        assert len(notes) == 1 and (screen.session is None or screen.session.decision == 0)


async def test_a_demonstration_deleted_while_it_is_shown(demo_ws_path: Path, halfcell: type[Any]) -> None:
    """Its row deleted by another program: the next choice and leaving are said, not the end."""
    import sqlite3

    app = PrimerApp(demo_ws_path, halfcell, screen="demo", primitives=["p1", "p2"], segment=10, seed=41)
    async with app.run_test(size=(120, 40)) as pilot:
        screen = app.screen
        assert isinstance(screen, DemoScreen)
        await wait_previews(pilot, screen)
        assert screen.session is not None
        conn = sqlite3.connect(demo_ws_path / "primer.sqlite")
        conn.execute("PRAGMA foreign_keys = ON")
        with conn:
            conn.execute("DELETE FROM demonstrations WHERE id = ?", (screen.session.id,))
        conn.close()
        await pilot.press("1")
        await pilot.pause(0.5)
        assert app.is_running
        await pilot.press("q")
        await pilot.pause(0.5)
        assert app.is_running


async def test_previews_that_failed_are_tried_again_with_r_and_r_while_computing_is_said(
    demo_ws_path: Path, halfcell: type[Any]
) -> None:
    from core.common.errors import PrimerError
    from core.feedback.demonstration import DemoSession

    app = PrimerApp(demo_ws_path, halfcell, screen="demo", primitives=["p1", "p2"], segment=10, seed=41)
    async with app.run_test(size=(120, 40)) as pilot:
        screen = app.screen
        assert isinstance(screen, DemoScreen)
        assert await until(pilot, lambda: bool(screen.previews), timeout=60)
        real = DemoSession.resample

        def fails(self: DemoSession, width: int) -> Any:
            raise PrimerError("a worker said no")

        DemoSession.resample = fails  # type: ignore[method-assign]
        try:
            await pilot.press("r")
            assert await until(
                pilot, lambda: "r tries again" in str(screen.query_one("#demo-status").render())
            )
        finally:
            DemoSession.resample = real  # type: ignore[method-assign]
        assert not screen.previews
        screen.action_resample()  # r: tried again
        screen.action_resample()  # r again while they are computed: said, not kept
        assert await until(pilot, lambda: bool(screen.previews), timeout=60)
        notes = [str(n.message) for n in app._notifications]
        assert any("resample once they are" in n for n in notes), notes
        await pilot.press("1")
        assert screen.session is not None and screen.session.decision == 1
