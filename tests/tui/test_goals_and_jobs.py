"""Goals & Primitives and Jobs screens: start jobs with a key and watch them finish."""

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from textual.widgets import DataTable

from core.feedback.autolabel import label_auto
from core.feedback.prob_worker import Probabilities
from core.jobs import list_jobs
from core.learn.discriminator import list_discriminators
from core.store.episodes import load_rollout
from core.store.goals import latest_discriminator
from core.store.labels import set_labels
from core.store.workspace import Workspace
from tests.tui.conftest import settle, until
from tui.app import PrimerApp
from tui.screens.goals import GoalsScreen
from tui.screens.jobs import JobsScreen
from tui.screens.label import LabelScreen
from tui.widgets.timeline import Timeline


def label_some(ws_path: Path) -> None:
    with Workspace.open(ws_path) as ws:
        label_auto(ws, "stable", "lunarlander:stable", 80, seed=0)


async def test_train_discriminator_with_a_key(make_app: Callable[..., PrimerApp], ws_path: Path) -> None:
    label_some(ws_path)
    app = make_app(screen="goals")
    async with app.run_test(size=(120, 40)) as pilot:
        assert isinstance(app.screen, GoalsScreen)
        await pilot.press("d", "d", "d")  # one discriminator, not three identical jobs

        def refused() -> int:
            return sum(
                "is already training the discriminator of 'stable'" in str(n.message)
                for n in app._notifications
            )

        assert await until(pilot, lambda: refused() >= 2, 10) and refused() == 2
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            await pilot.pause(0.3)
            with Workspace.open(ws_path) as ws:
                if list_discriminators(ws):
                    break
        table = app.screen.query_one("#goal-table")
        assert await until(pilot, lambda: "v1" in str(table.get_row("stable")))  # type: ignore[attr-defined]
        await pilot.press("J")
        assert isinstance(app.screen, JobsScreen)
        await pilot.press("q", "q")
    with Workspace.open(ws_path) as ws:
        assert [j.state for j in list_jobs(ws)] == ["done"]


async def test_label_screen_shows_probability_and_suggestions(
    make_app: Callable[..., PrimerApp], ws_path: Path
) -> None:
    label_some(ws_path)
    with Workspace.open(ws_path) as ws:
        from core.learn.discriminator import DiscriminatorConfig, train_discriminator

        train_discriminator(ws, "stable", DiscriminatorConfig(max_epochs=40, patience=10))
        set_labels(ws, "stable", 3, [0], True)
    app = make_app(screen="label", goal="stable", episode=3)
    async with app.run_test(size=(120, 40)) as pilot:
        screen = app.screen
        assert isinstance(screen, LabelScreen)
        deadline = time.monotonic() + 30  # the probabilities come from a worker thread
        while screen.query_one(Timeline).probs is None and time.monotonic() < deadline:
            await pilot.pause(0.1)
        probs = screen.query_one(Timeline).probs
        assert probs is not None and len(probs) == screen.info.length + 1  # type: ignore[union-attr]
        assert screen._probabilities.worker is not None  # computed out of the app's process, to the bit
        with Workspace.open(ws_path) as ws:
            ro, latest = load_rollout(ws, 3), latest_discriminator(ws, "stable")
            assert latest is not None
            here = Probabilities(ws).probs("stable", latest[1], ro.observations, ro.actions)
        assert probs == [float(v) for v in here]
        await pilot.press("s")
        deadline = time.monotonic() + 30
        while not screen.suggestions and time.monotonic() < deadline:
            await pilot.pause(0.2)
        await settle(pilot)
        assert (screen.episode_id, screen.step) != (3, 0)
        first, left = (screen.episode_id, screen.step), len(screen.suggestions)
        await pilot.press("p")  # labels the suggested frame and goes on to the next suggestion
        await settle(pilot)
        assert (screen.episode_id, screen.step) != first and len(screen.suggestions) == left - 1
        await pilot.press("left")  # off the suggestions: labelling stays put
        here = (screen.episode_id, screen.step)
        await pilot.press("n")
        await pilot.pause()
        assert (screen.episode_id, screen.step) == here and screen.labels[here[1]] is False
    with Workspace.open(ws_path) as ws:
        from core.store.labels import list_labels

        assert len(list_labels(ws, "stable")) == 83


async def test_train_a_primitive_from_the_dialog(make_app: Callable[..., PrimerApp], ws_path: Path) -> None:
    from core.jobs import wait_job
    from core.learn.discriminator import DiscriminatorConfig, train_discriminator
    from core.learn.primitives import list_primitives

    label_some(ws_path)
    with Workspace.open(ws_path) as ws:
        train_discriminator(ws, "stable", DiscriminatorConfig(max_epochs=30, patience=10))
    app = make_app(screen="goals")
    async with app.run_test(size=(120, 40)) as pilot:
        await pilot.press("t")
        await pilot.pause()
        await pilot.click("#prim-steps")
        await pilot.press("end", *["backspace"] * 6, *"2048", "enter")
        await pilot.pause()
        with Workspace.open(ws_path) as ws:
            [job] = list_jobs(ws)
            assert job.kind == "ppo" and job.name == "stable" and job.total == 3 * 2048  # 3 seeds by default
            assert job.config["ppo"]["absorbing"] is False  # the goal's setting, stated
            assert wait_job(ws, job.id).state == "done"
            assert [p.name for p in list_primitives(ws)] == ["stable"]
        await pilot.pause(0.6)
        await pilot.press("tab", "e")
        deadline = time.monotonic() + 60
        screen = app.screen
        assert isinstance(screen, GoalsScreen)
        while "stable" not in screen.evals and time.monotonic() < deadline:
            await pilot.pause(0.3)
        assert screen.evals["stable"].hold_rate is not None


async def test_too_few_comparisons_says_how_to_make_them_in_the_app(
    make_app: Callable[..., PrimerApp], ws_path: Path
) -> None:
    from textual.widgets import Static

    from tests.tui.conftest import until

    app = make_app(screen="goals")
    async with app.run_test(size=(120, 40)) as pilot:
        await pilot.pause()
        await pilot.press("W")
        line = app.screen.query_one("#eval-line", Static)
        assert await until(pilot, lambda: "at least 10" in str(line.render()))
        text = str(line.render())
        assert "demonstrate with D" in text and "primer demo" not in text


async def test_the_screens_polls_read_the_workspace_off_the_ui_thread(
    make_app: Callable[..., PrimerApp], ws_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Twice a second the goals and jobs screens (and every 1.5 s the label screen) look at
    the workspace; none of those reads may hold up the UI thread."""
    import threading

    label_some(ws_path)
    calls: list[bool] = []  # for each database access while watching: was it on the UI thread?
    watching = False
    query, transaction = Workspace.query, Workspace.transaction

    def on_ui() -> None:
        if watching:
            calls.append(threading.current_thread() is threading.main_thread())

    def counted_query(self: Workspace, *args: Any, **kwargs: Any) -> Any:
        on_ui()
        return query(self, *args, **kwargs)

    def counted_transaction(self: Workspace) -> Any:
        on_ui()
        return transaction(self)

    monkeypatch.setattr(Workspace, "query", counted_query)
    monkeypatch.setattr(Workspace, "transaction", counted_transaction)
    for screen, kind, wait in (
        ("goals", GoalsScreen, 1.6),
        ("jobs", JobsScreen, 1.6),
        ("label", LabelScreen, 3.4),
    ):
        app = make_app(screen=screen, goal="stable", episode=3)
        async with app.run_test(size=(120, 40)) as pilot:
            assert isinstance(app.screen, kind)
            await settle(pilot)
            calls.clear()
            watching = True
            await pilot.pause(wait)  # three polls or more, nothing else happening
            watching = False
        assert calls, f"the {screen} screen read nothing while it was watched: the check sees no polls"
        assert not any(calls), f"the {screen} screen read the workspace on the UI thread {sum(calls)} times"


async def test_the_goals_table_follows_labels_given_elsewhere(
    make_app: Callable[..., PrimerApp], ws_path: Path
) -> None:
    app = make_app(screen="goals")
    async with app.run_test(size=(120, 40)) as pilot:
        await settle(pilot)
        table = app.screen.query_one("#goal-table", DataTable)
        before = [str(c) for c in table.get_row_at(0)]
        with Workspace.open(ws_path) as ws:  # another shell: `primer label stable 2 30:60 --positive`
            set_labels(ws, "stable", 2, list(range(30, 61)), True)
        assert await until(pilot, lambda: str(table.get_row_at(0)[2]) == "31"), table.get_row_at(0)
        assert before[2] == "0"
        with Workspace.open(ws_path) as ws:  # `primer goal set stable --ignore 0,1`
            from core.store.goals import set_goal_settings

            set_goal_settings(ws, "stable", ignore=(0, 1))
        assert await until(pilot, lambda: "0,1" in " ".join(str(c) for c in table.get_row_at(0)))


async def test_a_watched_job_whose_row_is_removed_is_said_gone(
    make_app: Callable[..., PrimerApp], ws_path: Path
) -> None:
    import sqlite3

    from core.jobs import create_job

    with Workspace.open(ws_path) as ws:
        job = create_job(ws, "discriminator", "stable", {}, 1)
    with sqlite3.connect(ws_path / "primer.sqlite") as conn:
        conn.execute("UPDATE jobs SET state = 'failed' WHERE id = ?", (job.id,))
    app = make_app(screen="goals")
    async with app.run_test(size=(120, 40)) as pilot:
        await settle(pilot)
        screen = app.screen
        assert isinstance(screen, GoalsScreen)
        assert await until(pilot, lambda: screen.watched == job.id)
        conn = sqlite3.connect(ws_path / "primer.sqlite")
        with conn:
            conn.execute("DELETE FROM jobs WHERE id = ?", (job.id,))
        conn.close()
        assert await until(
            pilot, lambda: any("no longer in the workspace" in n.message for n in app._notifications)
        )
        assert screen.watched is None and app.is_running


async def test_resume_on_a_job_removed_since_the_table_was_drawn_is_said(
    make_app: Callable[..., PrimerApp], ws_path: Path
) -> None:
    """`r` on a job another program removed says so, and the table is drawn again (it did
    nothing, unsaid)."""
    import sqlite3

    from core.jobs import create_job

    with Workspace.open(ws_path) as ws:
        gone = create_job(ws, "discriminator", "stable", {}, 1)
    with sqlite3.connect(ws_path / "primer.sqlite") as conn:
        conn.execute("UPDATE jobs SET state = 'failed' WHERE id = ?", (gone.id,))
    app = make_app(screen="jobs")
    async with app.run_test(size=(120, 40)) as pilot:
        await settle(pilot)
        screen = app.screen
        assert isinstance(screen, JobsScreen)
        assert (job := screen.selected()) is not None and job.id == gone.id
        with sqlite3.connect(ws_path / "primer.sqlite") as conn:
            conn.execute("DELETE FROM jobs WHERE id = ?", (gone.id,))
        await pilot.press("r")
        said = f"job {gone.id} is no longer in the workspace"
        assert await until(pilot, lambda: any(said in n.message for n in app._notifications))
        assert await until(pilot, lambda: screen.query_one(DataTable).row_count == 0)


async def test_the_cursor_stays_on_its_job_when_another_process_adds_one(
    make_app: Callable[..., PrimerApp], ws_path: Path
) -> None:
    """A job queued elsewhere shifts the rows: the cursor follows the job it was on, so `r` acts
    on the job the person chose (it stayed at its row and resumed another)."""
    import sqlite3

    from core.jobs import create_job

    with Workspace.open(ws_path) as ws:
        older = create_job(ws, "discriminator", "stable", {}, 1)
        newer = create_job(ws, "discriminator", "stable", {}, 1)
    with sqlite3.connect(ws_path / "primer.sqlite") as conn:
        conn.execute("UPDATE jobs SET state = 'failed'")
    app = make_app(screen="jobs")
    async with app.run_test(size=(120, 40)) as pilot:
        await settle(pilot)
        screen = app.screen
        assert isinstance(screen, JobsScreen)
        await pilot.press("down")  # newest first: down is the older job
        assert (job := screen.selected()) is not None and job.id == older.id
        with Workspace.open(ws_path) as ws:
            added = create_job(ws, "discriminator", "stable", {}, 1)
        with sqlite3.connect(ws_path / "primer.sqlite") as conn:
            conn.execute("UPDATE jobs SET state = 'failed' WHERE id = ?", (added.id,))
        screen.refresh_jobs()
        await pilot.pause()
        assert screen.query_one(DataTable).row_count == 3
        assert (job := screen.selected()) is not None and job.id == older.id, newer.id


async def test_evaluating_a_primitive_whose_files_are_gone_is_said(demo_ws_path: Path, halfcell: Any) -> None:
    """`e` on a primitive whose folder another program removed: a toast, the app goes on."""
    import shutil

    from core.learn.primitives import list_primitives

    with Workspace.open(demo_ws_path) as ws:
        first = list_primitives(ws)[0]
        shutil.rmtree(ws.path(first.path))
    app = PrimerApp(demo_ws_path, halfcell, screen="goals")
    async with app.run_test(size=(120, 40)) as pilot:
        await settle(pilot)
        screen = app.screen
        assert isinstance(screen, GoalsScreen)
        screen.query_one("#prim-table", DataTable).focus()
        while screen.primitive() != first.name:
            await pilot.press("down")
        await pilot.press("e")
        assert await until(
            pilot, lambda: any(f"evaluating {first.name!r}" in n.message for n in app._notifications)
        )
        assert app.is_running


async def test_a_policy_over_primitives_from_its_dialog(
    make_app: Callable[..., PrimerApp], ws_path: Path
) -> None:
    from textual.widgets import Input, Static

    from core.jobs import wait_job
    from core.learn.discriminator import DiscriminatorConfig, train_discriminator
    from core.learn.primitive_config import OverConfig
    from core.learn.primitives import get_primitive
    from core.store.option_ends import GoalEnd
    from tests.core.test_options import _option_primitive
    from tui.screens.over_setup import OverPrimitiveModal

    label_some(ws_path)
    with Workspace.open(ws_path) as ws:
        train_discriminator(ws, "stable", DiscriminatorConfig(max_epochs=30, patience=10))
        _option_primitive(ws, "reach", GoalEnd(0.5, 2, 30), seed=1)
        _option_primitive(ws, "fixed", None, seed=2)
    app = make_app(screen="goals")
    async with app.run_test(size=(120, 40)) as pilot:
        await settle(pilot)
        await pilot.press("O")
        assert await until(pilot, lambda: isinstance(app.screen, OverPrimitiveModal))
        dialog = app.screen
        assert dialog.query_one("#over-menu", Input).value == "reach,fixed"  # every acting primitive
        assert dialog.query_one("#over-name", Input).value == "over"
        dialog.query_one("#over-steps", Input).value = "128"
        dialog.query_one("#over-segment", Input).value = "6"
        await pilot.press("enter")
        assert await until(pilot, lambda: not isinstance(app.screen, OverPrimitiveModal))
        with Workspace.open(ws_path) as ws:
            [job] = list_jobs(ws)
            assert job.kind == "over" and wait_job(ws, job.id).state == "done"
            config = get_primitive(ws, "over").config_as(OverConfig)
            assert (config.menu, config.segment, config.reward, config.reward_name) == (
                ("reach", "fixed"),
                6,
                "goal",
                "stable",
            )
        # A menu primitive that is not there is refused, and the dialog stays open.
        await pilot.press("O")
        assert await until(pilot, lambda: isinstance(app.screen, OverPrimitiveModal))
        dialog = app.screen
        dialog.query_one("#over-menu", Input).value = "reach,nope"
        await pilot.press("enter")
        error = dialog.query_one("#train-error", Static)
        assert await until(pilot, lambda: "no primitive 'nope'" in str(error.render()))
        assert app.screen is dialog
        # The policy just trained goes in the menu of the next level.
        dialog.query_one("#over-menu", Input).value = "over,fixed"
        dialog.query_one("#over-name", Input).value = "over-up"
        dialog.query_one("#over-steps", Input).value = "128"  # the dialog's default is a real run's
        await pilot.press("enter")
        assert await until(pilot, lambda: not isinstance(app.screen, OverPrimitiveModal))
        with Workspace.open(ws_path) as ws:
            job = list_jobs(ws)[-1]
            assert job.kind == "over" and wait_job(ws, job.id).state == "done"
            assert get_primitive(ws, "over-up").config_as(OverConfig).menu == ("over", "fixed")
        # On a goal with no discriminator the dialog says that is why nothing pays it.
        await pilot.press("down", "O")
        assert await until(pilot, lambda: isinstance(app.screen, OverPrimitiveModal))
        dialog = app.screen
        dialog.query_one("#over-name", Input).value = "over-2"
        await pilot.press("enter")
        error = dialog.query_one("#train-error", Static)
        said = "the goal 'off' has no discriminator yet: press d"
        assert await until(pilot, lambda: said in str(error.render())), str(error.render())
