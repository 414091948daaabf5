"""What a newcomer meets: checks before a job starts, the picker, late results, the jobs screen,
empty demonstrations, the undo message, the remembered goal."""

import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from textual.widgets import Input, Static

from core.jobs import create_job, list_jobs, update_job
from core.store.workspace import Workspace
from tests.tui.conftest import settle, until
from tui.app import PrimerApp
from tui.screens.confirm import Confirm
from tui.screens.goal_picker import GoalPicker
from tui.screens.goals import GoalsScreen
from tui.screens.jobs import JobsScreen, job_detail
from tui.screens.label import LabelScreen

MakeApp = Callable[..., PrimerApp]


async def test_discriminator_without_labels_is_refused_before_any_job(
    make_app: MakeApp, ws_path: Path
) -> None:
    app = make_app(screen="goals")
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("d")
        await pilot.pause()
        assert any("label at least" in n.message for n in app._notifications)
    with Workspace.open(ws_path) as ws:
        assert list_jobs(ws) == []


async def test_training_dialog_keeps_what_was_typed_on_an_error(
    demo_ws_path: Path, halfcell: type[Any]
) -> None:
    from core.feedback.autolabel import label_auto
    from core.learn.discriminator import DiscriminatorConfig, train_discriminator

    with Workspace.open(demo_ws_path) as ws:
        label_auto(ws, "stable", "lunarlander:stable", 60, seed=0)
        train_discriminator(ws, "stable", DiscriminatorConfig(max_epochs=10, patience=5))
        # A job is already training `stable`. (A queued job would do only until the screen
        # starts it: its empty config fails at once, which frees the name.)
        _, proc = hold_the_job_slot(ws, "stable")
    app = PrimerApp(demo_ws_path, halfcell, screen="goals")
    try:
        async with app.run_test(size=(80, 24)) as pilot:
            await pilot.press("t")
            await pilot.pause()
            dialog = app.screen
            name = dialog.query_one("#prim-name", Input)
            assert name.value == "stable-2"  # a free name, not one in use
            name.value = "p1"  # a primitive of that name exists
            name.focus()
            await pilot.press("enter")
            await pilot.pause()
            assert app.screen is dialog  # still open, with the error in it
            assert "already exists" in str(dialog.query_one("#train-error", Static).render())
            assert dialog.query_one("#prim-name", Input).value == "p1"
            # A number typed with a point is kept as typed and refused, quoted, not read as
            # the digits alone (2048.0 as 20480).
            name.value = "p9"
            steps = dialog.query_one("#prim-steps", Input)
            steps.value = ""
            steps.focus()
            await pilot.press(*"2048.0", "enter")
            await pilot.pause()
            assert app.screen is dialog and steps.value == "2048.0"
            said = str(dialog.query_one("#train-error", Static).render())
            assert "PPO steps must be a whole number, not '2048.0'" in said, said
            await pilot.press("escape")
    finally:
        proc.kill()
        proc.wait()
    with Workspace.open(demo_ws_path) as ws:
        assert len(list_jobs(ws)) == 1


def hold_the_job_slot(ws: Workspace, name: str = "busy") -> tuple[int, subprocess.Popen[bytes]]:
    """A job `running` in a process that looks like this workspace's runner of it (and sleeps):
    reconcile keeps it, and no queued job starts beside it."""
    job = create_job(ws, "ppo", name, {}, total=100)
    code = "import time; time.sleep(120)"
    root = str(ws.root.resolve())
    proc = subprocess.Popen([sys.executable, "-c", code, "-m", "core.jobs.runner", root, str(job.id)])
    cmdline = Path(f"/proc/{proc.pid}/cmdline")
    deadline = time.monotonic() + 10
    while b"core.jobs.runner" not in cmdline.read_bytes() and time.monotonic() < deadline:
        time.sleep(0.01)  # until the child has exec'd and looks like a runner
    update_job(ws, job.id, state="running", pid=proc.pid, started_at=time.time())
    return job.id, proc


async def test_cancel_asks_first_and_details_are_words(make_app: MakeApp, ws_path: Path) -> None:
    with Workspace.open(ws_path) as ws:
        old = create_job(ws, "ppo", "old", {}, total=100)
        update_job(ws, old.id, state="cancelled", result={"steps": 9280})
        busy, proc = hold_the_job_slot(ws)
    app = make_app(screen="jobs")
    try:
        async with app.run_test(size=(80, 24)) as pilot:
            screen = app.screen
            assert isinstance(screen, JobsScreen)
            table = screen.query_one("#jobs-table")
            table.move_cursor(row=1)  # type: ignore[attr-defined]

            def detail() -> str:
                return str(screen.query_one("#job-detail", Static).render())

            assert await until(pilot, lambda: "cancelled" in detail()), detail()
            assert "cancelled — steps 9,280" in detail() and "{" not in detail()
            table.move_cursor(row=0)  # type: ignore[attr-defined]
            assert await until(pilot, lambda: "running" in detail()), detail()
            assert screen.selected() is not None and screen.selected().state == "running"  # type: ignore[union-attr]
            await pilot.press("c")
            await pilot.pause()
            assert isinstance(app.screen, Confirm)
            await pilot.press("n")
            await pilot.pause()
            assert app.screen is screen
            # Asked again; meanwhile the job is removed outside Primer and another takes its id.
            await pilot.press("c")
            await pilot.pause()
            with Workspace.open(ws_path) as ws, ws.transaction() as db:
                db.execute("UPDATE jobs SET created_at = created_at + 1 WHERE id = ?", (busy,))
            await pilot.press("y")
            said = lambda: [str(n.message) for n in app._notifications]  # noqa: E731
            assert await until(pilot, lambda: any("no longer the job asked" in m for m in said())), said()
    finally:
        with Workspace.open(ws_path) as ws:
            states = {j.id: j.state for j in list_jobs(ws)}
            update_job(ws, busy, state="cancelled")
        proc.kill()
        proc.wait()
    assert states[busy] == "running"  # n kept it, and y was not for the job of its id now


def test_a_resumed_job_shows_no_stale_outcome(ws_path: Path) -> None:
    from core.jobs import get_job, resume_job

    with Workspace.open(ws_path) as ws:
        job = create_job(ws, "discriminator", "stable", {"goal": "stable"}, total=1)
        update_job(ws, job.id, state="cancelled", result={"steps": 9280})
        busy, proc = hold_the_job_slot(ws)
        try:
            resume_job(ws, job.id)
            again = get_job(ws, job.id)
        finally:
            update_job(ws, busy, state="cancelled")
            proc.kill()
            proc.wait()
    assert again.state == "queued" and again.result == {}
    assert "9,280" not in job_detail(again)


async def test_picker_sends_typed_text_to_the_name(make_app: MakeApp, ws_path: Path) -> None:
    app = make_app(screen="label", goal="stable", episode=1)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("g")
        await pilot.pause()
        assert isinstance(app.screen, GoalPicker)
        await pilot.press(*"hover", "enter")  # no click: typing goes to the name
        await pilot.pause()
        screen = app.screen
        assert isinstance(screen, LabelScreen) and screen.goal_name == "hover"
        await pilot.press("g")
        await pilot.pause()
        await pilot.press("up", "enter")  # empty name: the highlighted goal
        await pilot.pause()
        assert screen.goal_name != "hover"


async def test_a_late_suggestion_does_not_move_the_person(make_app: MakeApp) -> None:
    app = make_app(screen="label", goal="stable", episode=1)
    async with app.run_test(size=(80, 24)) as pilot:
        screen = app.screen
        assert isinstance(screen, LabelScreen)
        screen._asked_at = ("stable", 1, 0)  # `s` was pressed at step 0 ...
        await pilot.press("right", "right")  # ... and the person moved on before the answer came
        screen._suggested([(3, 7)])
        await pilot.pause()
        assert (screen.episode_id, screen.step) == (1, 2)
        assert any("press s" in n.message for n in app._notifications)
        await pilot.press("s")  # now it is wanted
        await settle(pilot)
        assert (screen.episode_id, screen.step) == (3, 7)


async def test_undo_says_where_frames_went(make_app: MakeApp) -> None:
    app = make_app(screen="label", goal="stable", episode=1)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("space", "right", "right", "p", "u")
        await pilot.pause()
        assert any("3 frames back to unlabelled" in n.message for n in app._notifications)


async def test_the_goal_is_remembered_across_starts(make_app: MakeApp) -> None:
    app = make_app(screen="label", goal=None, episode=1)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.pause()
        assert isinstance(app.screen, GoalPicker)
        await pilot.press(*"off", "enter")
        await pilot.pause()
    app = make_app()
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.pause()
        assert app.goal == "off"


async def test_l_on_goals_labels_the_episode_selected_below(make_app: MakeApp) -> None:
    app = make_app()
    async with app.run_test(size=(80, 24)) as pilot:
        await settle(pilot)
        await pilot.press("down", "down")
        await settle(pilot)
        browser = app.screen
        chosen = browser.current.id  # type: ignore[attr-defined]
        await pilot.press("G")
        await pilot.pause()
        assert isinstance(app.screen, GoalsScreen)
        await pilot.press("l")
        await pilot.pause()
        screen = app.screen
        assert isinstance(screen, LabelScreen) and screen.episode_id == chosen


async def test_demonstrations_with_no_choice_leave_nothing(demo_ws_path: Path, halfcell: type[Any]) -> None:
    from core.store.demonstrations import list_demos
    from tests.tui.test_demo_screen import wait_previews
    from tui.screens.demo import DemoScreen

    app = PrimerApp(demo_ws_path, halfcell, screen="demo", primitives=["repeat:2"], segment=5, seed=3)
    async with app.run_test(size=(80, 24)) as pilot:
        screen = app.screen
        assert isinstance(screen, DemoScreen)
        await wait_previews(pilot, screen)
        assert "repeat:2 (main)" in screen.views[0].caption  # LunarLander's action names
        assert "no comparisons" in str(screen.query_one("#demo-status", Static).render())
        await pilot.press("e")
        await pilot.pause()
        shown = str(screen.query_one("#demo-title", Static).render())
        time.sleep(1.2)
        screen.show_title()
        assert str(screen.query_one("#demo-title", Static).render()) == shown  # the clock stopped
        await pilot.press("q")
        await pilot.pause()
    with Workspace.open(demo_ws_path) as ws:
        assert list_demos(ws) == []


async def test_evaluations_are_kept_with_the_primitive(demo_ws_path: Path, halfcell: type[Any]) -> None:
    from core.store.episodes import list_episodes
    from tui.screens.evaluation import PLAYBACK, EvaluationScreen

    for _ in range(2):  # a second start shows what the first measured, and records nothing new
        app = PrimerApp(demo_ws_path, halfcell, screen="goals")
        async with app.run_test(size=(120, 40)) as pilot:
            await pilot.press("tab", "v")
            await pilot.pause()
            screen = app.screen
            assert isinstance(screen, EvaluationScreen)
            deadline = time.monotonic() + 90
            while not screen.recorded:
                assert time.monotonic() < deadline, "no playback"
                await pilot.pause(0.2)
            await pilot.press("q")
            await pilot.pause()
            cells = [str(c) for c in app.screen.query_one("#prim-table").get_row("p1")]  # type: ignore[attr-defined]
            assert any("ret " in c for c in cells), cells
        with Workspace.open(demo_ws_path) as ws:
            assert [e.source for e in list_episodes(ws)].count("eval") == PLAYBACK  # every one can be watched
    with Workspace.open(demo_ws_path) as ws:
        from core.learn.evaluation import latest_evaluation

        kept = latest_evaluation(ws, "p1")
        assert kept is not None and kept.episodes == 20


async def test_labels_made_elsewhere_show_without_moving(make_app: MakeApp, ws_path: Path) -> None:
    from core.store.labels import set_labels

    app = make_app(screen="label", goal="stable", episode=1)
    async with app.run_test(size=(80, 24)) as pilot:
        screen = app.screen
        assert isinstance(screen, LabelScreen)
        await pilot.pause()
        with Workspace.open(ws_path) as ws:  # another process's labels, as `primer label-auto`
            set_labels(ws, "stable", 1, [0, 1, 2], True)
        deadline = time.monotonic() + 10
        while screen.labels != {0: True, 1: True, 2: True}:
            assert time.monotonic() < deadline, screen.labels
            await pilot.pause(0.2)
        assert screen.step == 0


async def test_suggestions_on_too_few_labels_say_they_are_random(make_app: MakeApp) -> None:
    """`s` on a goal with no labels yet: the frames are spread at random, and the screen says so
    (it read as the frames that would teach most), as `primer suggest` does."""
    app = make_app(screen="label", goal="stable", episode=1)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("s")
        await settle(pilot)
        said = "frames spread at random: 'stable' has too few labels"
        assert await until(pilot, lambda: any(said in str(n.message) for n in app._notifications))
