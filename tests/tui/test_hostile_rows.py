"""Rows holding markup and escape sequences: every screen shows them as text and goes on."""

import os
import sqlite3
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from textual import events
from textual.widgets import DataTable

from core.common.text import shown
from core.store.labels import list_labels
from core.store.workspace import DB_NAME, Workspace
from tests.tui.conftest import settle, until
from tui.app import PrimerApp
from tui.screens.episodes import EpisodesScreen
from tui.screens.goal_picker import GoalPicker
from tui.screens.goals import GoalsScreen
from tui.screens.jobs import JobsScreen
from tui.screens.label import LabelScreen

NASTY = "[/b][link=http://x]\x1b]0;owned\x07\x1b[2J[/i] x[/"  # an unclosed [/ too


def _craft(ws_path: Path) -> None:
    conn = sqlite3.connect(ws_path / DB_NAME)
    with conn:
        conn.execute("UPDATE episodes SET source = ?, policy = ? WHERE id = 1", (NASTY, NASTY))
        conn.execute("UPDATE goals SET description = ? WHERE name = 'stable'", (NASTY,))
        conn.execute(
            "INSERT INTO goals (name, features, description, created_at) VALUES (?, 'obs', ?, 0)",
            (NASTY, NASTY),
        )
        conn.execute(
            "INSERT INTO jobs (kind, name, state, config, error, created_at)"
            " VALUES (?, ?, 'failed', '{}', ?, ?)",
            (NASTY, NASTY, f"ValueError: {NASTY}", time.time()),
        )
        # A discriminator whose metrics lack what the goals table shows: a toast, not the end.
        conn.execute(
            "INSERT INTO discriminators (goal_id, version, path, config, metrics, created_at)"
            " SELECT id, 1, 'models/discriminators/stable/v1', '{}', '{\"accuracy\": 0.5}', 0"
            " FROM goals WHERE name = 'stable'"
        )
    conn.close()


async def test_screens_show_crafted_rows_as_text(make_app: Callable[..., PrimerApp], ws_path: Path) -> None:
    _craft(ws_path)
    app = make_app(goal="stable")
    async with app.run_test(size=(120, 40)) as pilot:
        await settle(pilot)
        assert isinstance(app.screen, EpisodesScreen)
        await pilot.press("enter")
        await settle(pilot)
        assert isinstance(app.screen, LabelScreen)
        await pilot.press("g")  # the goal picker lists the others, and says the crafted one
        await settle(pilot)
        assert isinstance(app.screen, GoalPicker)
        assert any("not one Primer gives a goal" in n.message for n in app._notifications)
        await pilot.press("escape")
        await pilot.press("q")
        await settle(pilot)
        assert isinstance(app.screen, EpisodesScreen)
        await pilot.press("G")
        await settle(pilot)
        assert isinstance(app.screen, GoalsScreen)
        goals = sqlite3.connect(ws_path / DB_NAME).execute("SELECT COUNT(*) FROM goals").fetchone()[0]
        # Every goal shown but the crafted one, whose name Primer would not give (it names folders).
        assert app.screen.query_one("#goal-table", DataTable).row_count == goals - 1
        assert any("discriminator" in n.message and "brier" in n.message for n in app._notifications)
        await pilot.press("J")
        await settle(pilot)
        assert isinstance(app.screen, JobsScreen)
        await pilot.pause(0.5)
        await pilot.press("q")
    assert app.return_code in (0, None)


async def test_a_read_only_workspace_is_browsed_and_refusals_are_toasts(
    make_app: Callable[..., PrimerApp], ws_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    real = os.access

    def access(path: object, mode: int, **kw: object) -> bool:
        return False if mode & os.W_OK and str(path).startswith(str(ws_path)) else real(path, mode, **kw)  # type: ignore[arg-type]

    monkeypatch.setattr(os, "access", access)
    app = make_app(goal="stable")
    async with app.run_test(size=(120, 40)) as pilot:
        await settle(pilot)
        await pilot.press("enter")
        await settle(pilot)
        assert isinstance(app.screen, LabelScreen)
        await pilot.press("p")
        await pilot.pause(0.2)
        assert any("read-only" in n.message for n in app._notifications)
        await pilot.press("right", "n")  # still answering keys
        await pilot.pause(0.2)
        assert isinstance(app.screen, LabelScreen)
        await pilot.press("q")
        await settle(pilot)
        await pilot.press("J")  # its poll starts no job on a workspace it cannot write
        await pilot.pause(1.2)
        assert isinstance(app.screen, JobsScreen)
        await pilot.press("q")
        await settle(pilot)
        await pilot.press("G")
        await pilot.pause(1.2)
        assert isinstance(app.screen, GoalsScreen)
        await pilot.press("q", "q")
    with Workspace.open(ws_path) as ws:
        assert list_labels(ws, "stable") == []


async def test_a_damaged_episode_file_on_the_label_screen_is_a_toast(
    make_app: Callable[..., PrimerApp], ws_path: Path
) -> None:
    """The episode's file swapped for one declaring a gigabyte of arrays: the discriminator's
    worker says so in a toast and the screen answers keys; the app does not end."""
    import zipfile

    import numpy as np

    from core.feedback.autolabel import label_auto
    from core.learn.discriminator import DiscriminatorConfig, train_discriminator

    with Workspace.open(ws_path) as ws:
        label_auto(ws, "stable", "lunarlander:stable", 40, seed=0)
        train_discriminator(ws, "stable", DiscriminatorConfig(max_epochs=5, patience=2))
    conn = sqlite3.connect(ws_path / DB_NAME)
    rel = conn.execute("SELECT path FROM episodes WHERE id = 1").fetchone()[0]
    conn.close()
    with (
        zipfile.ZipFile(ws_path / rel, "w", zipfile.ZIP_DEFLATED) as z,
        z.open("observations.npy", "w", force_zip64=True) as m,
    ):
        np.lib.format.write_array_header_1_0(m, {"descr": "<f4", "fortran_order": False, "shape": (2**28,)})
        m.write(bytes(2**16))
    app = make_app(goal="stable", screen="label", episode=1)
    async with app.run_test(size=(120, 40)) as pilot:
        await pilot.pause(3.0)
        assert any("256 MiB" in n.message for n in app._notifications)
        await pilot.press("q")
        await settle(pilot)
    assert app.return_code in (0, None)


def _remove_episode_file(ws_path: Path, episode: int) -> tuple[str, bytes]:
    """Remove the episode's file (as another program may); its stored path and bytes, to put back."""
    conn = sqlite3.connect(ws_path / DB_NAME)
    rel = conn.execute("SELECT path FROM episodes WHERE id = ?", (episode,)).fetchone()[0]
    conn.close()
    kept = (ws_path / rel).read_bytes()
    (ws_path / rel).unlink()
    return rel, kept


async def test_an_episode_whose_file_is_gone_is_said_once_and_labels_nothing(
    make_app: Callable[..., PrimerApp], ws_path: Path
) -> None:
    rel, kept = _remove_episode_file(ws_path, 1)
    app = make_app(goal="stable", screen="label", episode=1)
    async with app.run_test(size=(120, 40)) as pilot:
        assert await until(pilot, lambda: 1 in getattr(app.screen, "unreadable", {}))
        for key in ("right", "right", "p", "space", "right", "n", "pagedown"):
            await pilot.press(key)
            await settle(pilot)
        said = [n.message for n in app._notifications]
        assert sum(m.startswith("cannot read") for m in said) == 1, said  # the file's problem, once
        assert any("nothing there is labelled" in m for m in said), said
        screen = app.screen
        assert isinstance(screen, LabelScreen) and screen.episode_id == 2
        await pilot.press("p")  # the next episode reads, and labels
        await settle(pilot)
        (ws_path / rel).write_bytes(kept)  # the file back: the episode is read again on return
        await pilot.press("pageup")
        main = screen.query_one("#main-frame")
        assert await until(pilot, lambda: screen.episode_id == 1 and main.image is not None)
        await pilot.press("p")
        await settle(pilot)
    with Workspace.open(ws_path) as ws:
        assert sorted(lab.episode for lab in list_labels(ws, "stable")) == [1, 2]


async def test_an_episode_row_damaged_after_the_list_was_read(
    make_app: Callable[..., PrimerApp], ws_path: Path
) -> None:
    """`l` on an episode whose row another program changed meanwhile: said, and the episodes
    screen stays."""
    app = make_app()
    async with app.run_test(size=(120, 40)) as pilot:
        await settle(pilot)
        assert isinstance(app.screen, EpisodesScreen)
        current = app.screen.current
        assert current is not None
        conn = sqlite3.connect(ws_path / DB_NAME)
        with conn:
            conn.execute("UPDATE episodes SET return = 'abc' WHERE id = ?", (current.id,))
        conn.close()
        await pilot.press("l")
        await settle(pilot)
        assert app.is_running and isinstance(app.screen, EpisodesScreen)
        assert any(f"episode {current.id}" in str(n.message) for n in app._notifications)


@pytest.mark.parametrize("screen", ["jobs", "goals"])
async def test_a_damaged_job_row_is_a_toast_not_the_end(
    make_app: Callable[..., PrimerApp], ws_path: Path, screen: str
) -> None:
    """A job whose config holds an integer of 6,000 digits: the screen says so once, shows the
    other jobs, and the app goes on (the CLI lists the others and says it in one line)."""
    conn = sqlite3.connect(ws_path / DB_NAME)
    with conn:
        conn.execute(
            "INSERT INTO jobs (kind, name, state, config, created_at) VALUES ('ppo', 'x', 'done', ?, 0)",
            ('{"x": ' + "9" * 6000 + "}",),
        )
        conn.execute(
            "INSERT INTO jobs (kind, name, state, config, created_at)"
            " VALUES ('ppo', 'fine', 'failed', '{}', 0)"
        )
    conn.close()
    app = make_app(screen=screen)
    async with app.run_test(size=(120, 40)) as pilot:
        await settle(pilot)
        assert await until(pilot, lambda: any("job 1" in str(n.message) for n in app._notifications))
        await pilot.pause(1.2)  # polls more: said once all the same
        assert app.is_running and app.return_code is None
        told = [n for n in app._notifications if "job 1" in str(n.message)]
        assert len(told) == 1, list(app._notifications)
        if screen == "jobs":
            assert [str(k.value) for k in app.screen.query_one(DataTable).rows] == ["2"]
        await pilot.press("q")
        await settle(pilot)
        assert app.is_running  # back on the episodes screen


async def test_the_job_log_of_a_planted_or_overgrown_log_is_shown_not_the_end(
    make_app: Callable[..., PrimerApp], ws_path: Path
) -> None:
    """`L` on a job whose events file is a FIFO, and whose output is past what is read of a
    log: the log screen says the events cannot be read, shows the output's last lines, and the
    app goes on."""
    from core.jobs.record import create_job, job_dir
    from tui.screens.job_log import TAIL_BYTES, job_log_text

    with Workspace.open(ws_path) as ws:
        job = create_job(ws, "ppo", "x", {}, 1)
        folder = job_dir(ws, job.id)
        folder.mkdir(parents=True)
        os.mkfifo(folder / "events.jsonl")
        with open(folder / "stderr.log", "wb") as fh:
            fh.write(b"early line\n" + b"y" * (TAIL_BYTES + 10) + b"\nthe last line\n")
        from core.jobs.record import get_job

        text = job_log_text(ws, get_job(ws, job.id)).plain
    assert "not a regular file" in text and "the last line" in text and "early line" not in text
    app = make_app(screen="jobs")
    async with app.run_test(size=(120, 40)) as pilot:
        await settle(pilot)
        await pilot.press("L")
        await settle(pilot)
        assert app.is_running and app.return_code is None
        assert type(app.screen).__name__ == "JobLog"
        await pilot.press("escape")
        await settle(pilot)
        assert isinstance(app.screen, JobsScreen)


BACKSLASHED = "x\\[/b]y \\[b]B \\"  # a backslash of the text's own before a tag, and at its end


def test_literal_text_reads_the_same_in_both_markup_parsers() -> None:
    """Tables' cells are read by Rich's markup parser, other widgets by Textual's: `lit` text is
    itself in both, backslashes before brackets included, and never a tag."""
    from rich.text import Text
    from textual.content import Content

    from tui.markup import ZERO_WIDTH, lit

    for text in (BACKSLASHED, NASTY, "a\\\\[/i]", "[", "\\"):
        marked = f"[b]{lit(text)}[/b]"
        expected = shown(text, 200)
        assert Text.from_markup(marked).plain.replace(ZERO_WIDTH, "") == expected
        assert Content.from_markup(marked).plain.replace(ZERO_WIDTH, "") == expected


async def test_backslashed_rows_a_markup_folder_and_a_primitive_that_cannot_load(
    make_app: Callable[..., PrimerApp], demo_ws_path: Path, halfcell: type
) -> None:
    """Rows whose text escapes the escape, a comparison folder named like markup, and a demo of
    a primitive whose policy is gone: each shown as text or said in a toast, and the app goes on."""
    conn = sqlite3.connect(demo_ws_path / DB_NAME)
    with conn:
        conn.execute("UPDATE episodes SET source = ?, policy = ? WHERE id = 1", (BACKSLASHED, BACKSLASHED))
        conn.execute(
            "INSERT INTO jobs (kind, name, state, config, created_at) VALUES ('ppo', ?, 'done', '{}', 0)",
            (BACKSLASHED,),
        )
    conn.close()
    folder = demo_ws_path.parent / "c[/b] [reverse]R"
    folder.mkdir(parents=True)
    (demo_ws_path / "models" / "primitives" / "p2" / "policy.json").unlink()
    for kwargs in ({}, {"screen": "jobs"}, {"screen": "compare", "compare": folder}):
        app = PrimerApp(demo_ws_path, halfcell, **kwargs)  # type: ignore[arg-type]
        async with app.run_test(size=(120, 40)) as pilot:
            await settle(pilot)
            assert app.is_running and app.return_code is None, kwargs
    app = PrimerApp(demo_ws_path, halfcell, screen="demo", primitives=["p1", "p2"])
    async with app.run_test(size=(120, 40)) as pilot:
        await settle(pilot)
        await pilot.pause(1.0)
        await settle(pilot)
        assert app.is_running and app.return_code is None
        assert any("no stored policy" in str(n.message) for n in app._notifications), list(app._notifications)


async def test_dialogs_show_names_that_look_like_markup_as_text(make_app: Callable[..., PrimerApp]) -> None:
    """A reward model named like markup (its row and folder both crafted): its dialog opens."""
    from tui.screens.reward_setup import RewardPrimitiveModal

    app = make_app()
    async with app.run_test(size=(120, 40)) as pilot:
        await settle(pilot)
        app.push_screen(RewardPrimitiveModal(app.ws, "[reverse]r[link=mailto:x]L[/b]\\[/i]", 0.9))
        await settle(pilot)
        assert app.is_running and isinstance(app.screen, RewardPrimitiveModal)


async def test_every_dialog_field_is_bounded(make_app: Callable[..., PrimerApp]) -> None:
    """A paste of 100,000 characters into a field stops at its bound: a key re-measures a field."""
    from textual.widgets import Input

    from tui.screens.reward_setup import RewardPrimitiveModal
    from tui.widgets.fields import MAX_FIELD

    app = make_app()
    async with app.run_test(size=(120, 40)) as pilot:
        await settle(pilot)
        app.push_screen(RewardPrimitiveModal(app.ws, "r", 0.9))
        await settle(pilot)
        fields = list(app.screen.query(Input))
        assert fields and all(f.max_length == MAX_FIELD for f in fields)
        fields[0].value = ""
        fields[0].focus()
        await pilot.pause()
        fields[0].insert_text_at_cursor("x" * 100_000)
        assert len(fields[0].value) <= MAX_FIELD


def test_a_progress_bar_of_counts_out_of_range_stays_in_its_cells() -> None:
    from tui.screens.jobs import bar

    for step, total in ((2**63 - 1, -5), (-(10**12), 10), (5, 0), (3, 2)):
        drawn = bar(step, total, width=20)
        assert len(drawn) == len(bar(0, 1, width=20)), (step, total, drawn)


@pytest.mark.parametrize("screen", ["episodes", "goals"])
async def test_a_damaged_goal_or_episode_row_hides_no_other(
    make_app: Callable[..., PrimerApp], ws_path: Path, screen: str
) -> None:
    conn = sqlite3.connect(ws_path / DB_NAME)
    with conn:
        conn.execute(
            "INSERT INTO goals (name, features, description, created_at, ignored)"
            " VALUES ('badign', 'obs', '', 1.0, 'not json')"
        )
        conn.execute("UPDATE episodes SET length = 1000000000000000000 WHERE id = 2")
    conn.close()
    app = make_app(screen=screen)
    async with app.run_test(size=(120, 40)) as pilot:
        await settle(pilot)
        word = "badign" if screen == "goals" else "episode 2"
        assert await until(pilot, lambda: any(word in str(n.message) for n in app._notifications))
        await pilot.pause(1.2)  # polls more: said once all the same
        assert app.is_running and app.return_code is None
        if screen == "goals":
            names = [
                str(r[0])
                for r in (app.screen.query_one("#goal-table", DataTable).get_row_at(i) for i in range(2))
            ]
            assert names == ["stable", "off"]
            said = [n for n in app._notifications if "badign" in str(n.message)]
        else:
            ids = [str(k.value) for k in app.screen.query_one(DataTable).rows]
            assert "2" not in ids and "1" in ids
            said = [n for n in app._notifications if "episode 2" in str(n.message)]
        assert len(said) == 1, list(app._notifications)


async def test_rows_changed_while_the_label_screen_shows_them(
    make_app: Callable[..., PrimerApp], ws_path: Path
) -> None:
    """A label row of the wrong type, then its goal deleted, both written by another program
    while the screen is open: each said in a toast, the app goes on."""
    with Workspace.open(ws_path) as ws:
        from core.store.labels import set_labels

        set_labels(ws, "stable", 1, [0, 1], True)
    app = make_app(screen="label", goal="stable", episode=1)
    async with app.run_test(size=(120, 40)) as pilot:
        await settle(pilot)
        screen = app.screen
        assert isinstance(screen, LabelScreen) and screen.labels == {0: True, 1: True}
        conn = sqlite3.connect(ws_path / DB_NAME)
        with conn:
            conn.execute(
                "INSERT INTO labels SELECT id, 1, 'abc\x1b[31m', 1, 'x', 1.0 FROM goals WHERE name = 'stable'"
            )
        assert await until(pilot, lambda: any("step abc" in n.message for n in app._notifications))
        assert app.is_running and screen.labels == {0: True, 1: True}
        with conn:
            conn.execute("DELETE FROM labels")
            conn.execute("DELETE FROM goals WHERE name = 'stable'")
        conn.close()
        gone = "the goal 'stable' was removed by another program"
        assert await until(pilot, lambda: any(gone in n.message for n in app._notifications))
        assert app.is_running and screen.goal_name is None
        assert not any("\x1b" in n.message for n in app._notifications)


async def test_a_key_whose_write_waits_on_another_process_is_refused_in_seconds(
    make_app: Callable[..., PrimerApp], ws_path: Path
) -> None:
    """Another program holds the write lock: `p` waits `WRITE_WAIT`, not SQLite's 30 s, then
    says so; once the lock is let go the same key saves."""
    from tui.app import WRITE_WAIT

    app = make_app(screen="label", goal="stable", episode=1)
    async with app.run_test(size=(120, 40)) as pilot:
        await settle(pilot)
        holder = sqlite3.connect(ws_path / DB_NAME, isolation_level=None)
        holder.execute("BEGIN IMMEDIATE")
        t0 = time.monotonic()
        await pilot.press("p")
        waited = time.monotonic() - t0
        assert WRITE_WAIT - 0.5 < waited < 20, waited  # SQLite's own wait is 30 s
        assert any("busy" in n.message for n in app._notifications) and app.is_running
        t0 = time.monotonic()
        await pilot.press("p", "p", "p")  # refused at once now, not a wait each (9 s)
        assert time.monotonic() - t0 < 2 * WRITE_WAIT, time.monotonic() - t0
        holder.execute("ROLLBACK")
        holder.close()
        await pilot.press("p")  # nothing holds it now: the write goes through at once
        with Workspace.open(ws_path) as ws:
            assert [(lab.step, lab.positive) for lab in list_labels(ws, "stable", 1)] == [(0, True)]


async def test_keys_on_a_goals_screen_whose_goals_are_all_damaged_say_so(
    make_app: Callable[..., PrimerApp], ws_path: Path
) -> None:
    conn = sqlite3.connect(ws_path / DB_NAME)
    with conn:
        conn.execute("UPDATE goals SET ignored = '[oops'")
    conn.close()
    app = make_app(screen="goals")
    async with app.run_test(size=(120, 40)) as pilot:
        await settle(pilot)
        await pilot.press("d")
        await settle(pilot)
        said = [str(n.message) for n in app._notifications]
        assert any("no goal to act on here" in m and "damaged" in m for m in said), said
        assert not any("no goal yet" in m for m in said), said


async def test_goal_rows_changed_while_the_goals_screen_is_open_show_at_the_next_poll(
    make_app: Callable[..., PrimerApp], ws_path: Path
) -> None:
    """Changes that keep every count the screen showed: a goal renamed, then one damaged."""
    app = make_app(screen="goals")
    async with app.run_test(size=(120, 40)) as pilot:
        await settle(pilot)
        table = app.screen.query_one("#goal-table", DataTable)

        def names() -> list[str]:
            return [str(table.get_row_at(i)[0]) for i in range(table.row_count)]

        conn = sqlite3.connect(ws_path / DB_NAME)
        with conn:
            conn.execute("UPDATE goals SET name = 'renamed' WHERE name = 'off'")
        assert await until(pilot, lambda: names() == ["stable", "renamed"], 10), names()
        with conn:
            conn.execute("UPDATE goals SET created_at = 'soon' WHERE name = 'renamed'")
        conn.close()
        assert await until(pilot, lambda: names() == ["stable"], 10), names()
        # The toast is a message the app handles after the table is filled: waited for too.
        assert await until(pilot, lambda: any("renamed" in str(n.message) for n in app._notifications), 10), [
            str(n.message) for n in app._notifications
        ]


@pytest.mark.parametrize("keys", [("g", "down", "enter", "enter", "enter"), ("g", "enter", "enter")])
async def test_enter_pressed_again_as_a_dialog_closes_closes_nothing_else(
    make_app: Callable[..., PrimerApp], keys: tuple[str, ...]
) -> None:
    """Enter pressed again as the goal picker closes closes no screen beneath it (a second
    dismiss popped the episodes screen and left a blank app): the keys after the picking Enter
    act on the episodes screen, in order, as typed there (Enter opens the label screen)."""
    app = make_app(goal="stable")
    async with app.run_test(size=(120, 40)) as pilot:
        await settle(pilot)
        for key in keys:  # all queued at once, as a fast typist's or a flood's
            app.post_message(events.Key(key, None))
        await settle(pilot)

        def names() -> list[str]:
            return [type(s).__name__ for s in app.screen_stack]

        # The queued keys are handed on one at a time: on a busy machine the last is still
        # waiting when the workers are done, so wait for the stack, not a fixed pause.
        expected = ["Screen", "EpisodesScreen", "LabelScreen"]
        assert await until(pilot, lambda: names() == expected) and app.is_running, names()
        await pilot.press("q")
        assert type(app.screen).__name__ == "EpisodesScreen"
        await pilot.press("q")
    assert app.return_code == 0


async def test_an_episode_file_put_back_is_labelled_without_leaving_it(
    make_app: Callable[..., PrimerApp], ws_path: Path
) -> None:
    """The file of the episode shown removed, then put back while it is shown: the next label
    key reads it again and labels, instead of refusing until the person leaves and returns."""
    rel, kept = _remove_episode_file(ws_path, 1)
    app = make_app(goal="stable", screen="label", episode=1)
    async with app.run_test(size=(120, 40)) as pilot:
        assert await until(pilot, lambda: 1 in getattr(app.screen, "unreadable", {}))
        (ws_path / rel).write_bytes(kept)
        await pilot.press("p")
        await settle(pilot)
        screen = app.screen
        assert isinstance(screen, LabelScreen) and 1 not in screen.unreadable
        assert await until(pilot, lambda: screen.query_one("#main-frame").image is not None)
    with Workspace.open(ws_path) as ws:
        assert [(lab.episode, lab.step) for lab in list_labels(ws, "stable")] == [(1, 0)]


async def test_a_goal_removed_by_another_program_is_let_go_once(
    make_app: Callable[..., PrimerApp], ws_path: Path
) -> None:
    """The goal being labelled deleted from another shell: one note, the status line no longer
    counts its labels, and a label key asks for a goal instead of failing three times."""
    app = make_app(goal="stable", screen="label", episode=1)
    async with app.run_test(size=(120, 40)) as pilot:
        await settle(pilot)
        await pilot.press("p")
        screen = app.screen
        assert isinstance(screen, LabelScreen) and "goal +1" in screen._status()
        conn = sqlite3.connect(ws_path / DB_NAME)
        with conn:
            conn.execute("PRAGMA foreign_keys = ON")
            conn.execute("DELETE FROM goals WHERE name = 'stable'")
        conn.close()
        await pilot.press("right", "p")
        await settle(pilot)
        assert await until(pilot, lambda: screen.goal_name is None, timeout=10)
        await until(pilot, lambda: any("was removed" in str(n.message) for n in app._notifications), 10)
        await pilot.pause(0.2)  # a second toast, were there one, is handled by now
        said = [str(n.message) for n in app._notifications]
        assert sum("was removed by another program" in m for m in said) == 1, said
        assert not any(m.startswith("no goal") for m in said), said
        assert "goal +" not in screen._status() and "this frame: unlabelled" in screen._status()
        assert app.goal is None
