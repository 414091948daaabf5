"""Pilot tests of the labelling flow, asserting on what was saved."""

from collections.abc import Callable
from pathlib import Path

from textual.pilot import Pilot

from core.store.effort import effort_summary
from core.store.labels import list_labels
from core.store.workspace import Workspace
from tests.tui.conftest import settle, until
from tui.app import PrimerApp
from tui.screens.label import LabelScreen
from tui.widgets.frame_view import FrameView

MakeApp = Callable[..., PrimerApp]


def saved(ws_path: Path, goal: str) -> list[tuple[int, int, bool]]:
    with Workspace.open(ws_path) as ws:
        return [(lab.episode, lab.step, lab.positive) for lab in list_labels(ws, goal)]


async def test_p_right_p_right_n(make_app: MakeApp, ws_path: Path) -> None:
    app = make_app(screen="label", goal="stable", episode=2)
    async with app.run_test(size=(120, 40)) as pilot:
        await settle(pilot)
        assert app.screen.query_one("#main-frame", FrameView).image is not None
        await pilot.press("p", "right", "p", "right", "n")
        # Saved the moment the key was pressed, before the app closes.
        assert saved(ws_path, "stable") == [(2, 0, True), (2, 1, True), (2, 2, False)]
    with Workspace.open(ws_path) as ws:
        effort = effort_summary(ws)
    assert effort["human_labels"] == 3
    assert effort["keystrokes"]["label"] >= 5


async def test_range_relabel_undo(make_app: MakeApp, ws_path: Path) -> None:
    app = make_app(screen="label", goal="stable", episode=1)
    async with app.run_test(size=(120, 40)) as pilot:
        await pilot.press("right", "space", "right", "right", "right", "p")
        assert saved(ws_path, "stable") == [(1, s, True) for s in (1, 2, 3, 4)]
        await pilot.press("left", "n")
        assert (1, 3, False) in saved(ws_path, "stable")
        await pilot.press("u")
        assert saved(ws_path, "stable") == [(1, s, True) for s in (1, 2, 3, 4)]
        await pilot.press("u")
        assert saved(ws_path, "stable") == []
        await pilot.press("x")  # clearing an unlabelled frame is harmless
        # Undo moved the cursor back to the first restored frame.
        screen = app.screen
        assert isinstance(screen, LabelScreen) and screen.step == 1
        await pilot.press("space", "escape", "p")
        assert saved(ws_path, "stable") == [(1, 1, True)]


async def test_navigation_keys(make_app: MakeApp) -> None:
    app = make_app(screen="label", goal="stable", episode=1)
    async with app.run_test(size=(120, 40)) as pilot:
        screen = app.screen
        assert isinstance(screen, LabelScreen) and screen.info is not None
        await pilot.press("shift+right")
        assert screen.step == 10
        await pilot.press("]", "]")
        assert screen.step == 30
        await pilot.press("[", "shift+left", "left")
        assert screen.step == 9
        await pilot.press("end")
        assert screen.step == screen.info.length
        await pilot.press("right")
        assert screen.step == screen.info.length
        await pilot.press("home", "left")
        assert screen.step == 0
        await pilot.press("pagedown")
        assert screen.episode_id == 2 and screen.step == 0
        await pilot.press("pageup", "pageup")
        assert screen.episode_id == 1


async def test_action_goal_cannot_label_last_frame(make_app: MakeApp, ws_path: Path) -> None:
    app = make_app(screen="label", goal="off", episode=1)
    async with app.run_test(size=(120, 40)) as pilot:
        await pilot.press("end", "p", "left", "n")
        screen = app.screen
        assert isinstance(screen, LabelScreen) and screen.info is not None
        assert saved(ws_path, "off") == [(1, screen.info.length - 1, False)]


async def test_goal_picker_creates_and_switches(make_app: MakeApp, ws_path: Path) -> None:
    app = make_app(screen="label", goal="stable", episode=1)
    async with app.run_test(size=(120, 40)) as pilot:
        await pilot.press("g")
        await pilot.pause()
        await pilot.click("#goal-name")
        await pilot.press(*"hover", "enter")
        await pilot.pause()
        screen = app.screen
        assert isinstance(screen, LabelScreen) and screen.goal_name == "hover"
        await pilot.press("p")
    assert saved(ws_path, "hover") == [(1, 0, True)]
    assert saved(ws_path, "stable") == []


async def test_down_enter_and_a_label_in_one_read_label_for_the_goal_below(
    make_app: MakeApp, ws_path: Path
) -> None:
    """Keys that arrive together act in order: ↓ moves the picker's list before ⏎ picks, and
    the label key after them reaches the label screen once the picker has closed."""
    from textual import events

    from tui.screens.goal_picker import GoalPicker

    app = make_app(screen="label", goal="stable", episode=1)
    async with app.run_test(size=(120, 40)) as pilot:
        await pilot.press("g")
        assert await until(pilot, lambda: isinstance(app.screen, GoalPicker))
        for key in ("down", "enter", "p"):  # one burst, as a terminal delivers them
            app.post_message(events.Key(key, "p" if key == "p" else None))
        assert await until(pilot, lambda: isinstance(app.screen, LabelScreen))
        assert app.screen.goal_name == "off", app.screen.goal_name  # type: ignore[attr-defined]
        # The `p` sent to the picker's field before it closed labels the frame, for the new goal.
        assert await until(pilot, lambda: saved(ws_path, "off") == [(1, 0, True)], 10), saved(ws_path, "off")
    assert saved(ws_path, "stable") == []


async def test_quit_from_label_returns_to_episodes(make_app: MakeApp) -> None:
    app = make_app(screen="label", goal="stable", episode=1)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("q")
        assert type(app.screen).__name__ == "EpisodesScreen"
        await pilot.press("q")
    assert app.return_code == 0


async def opened_from_the_episodes(pilot: Pilot[None]) -> LabelScreen:
    """The label screen, opened with `l` from the episodes screen the app starts on."""
    await settle(pilot)
    await pilot.press("l")
    await settle(pilot)
    screen = pilot.app.screen
    assert isinstance(screen, LabelScreen)
    return screen


async def test_the_label_screen_is_kept_and_shows_each_new_place(make_app: MakeApp, ws_path: Path) -> None:
    """Made once (it opens in a third of the time), yet every `l` shows the episode asked for,
    with no range left open; its effort is logged on leaving; its undo outlives leaving."""
    app = make_app(goal="stable")
    async with app.run_test(size=(120, 40)) as pilot:
        kept = await opened_from_the_episodes(pilot)
        first = kept.episode_id
        await pilot.press("space", "right", "p", "right", "space")  # two labelled, a range left open
        assert saved(ws_path, "stable") == [(first, 0, True), (first, 1, True)]
        await pilot.press("q")
        assert type(app.screen).__name__ == "EpisodesScreen"
        with Workspace.open(ws_path) as ws:
            assert effort_summary(ws)["keystrokes"]["label"] >= 5  # logged before the app ends
        await pilot.press("down", "l")
        await settle(pilot)
        assert app.screen is kept and kept.episode_id != first and kept.range_start is None
        assert f"episode {kept.episode_id}," in str(kept.query_one("#label-title").render())
        assert kept.query_one("#main-frame", FrameView).image is not None
        await pilot.press("u")
        assert saved(ws_path, "stable") == [] and kept.episode_id == first


async def test_keys_typed_right_after_reopening_act_on_the_new_place(
    make_app: MakeApp, ws_path: Path
) -> None:
    """`q`, then `Down l p` in one burst: the `p` reaches the kept screen before its resume does,
    and labels the new episode's first frame, never the frame it showed before."""
    app = make_app(goal="stable")
    async with app.run_test(size=(120, 40)) as pilot:
        kept = await opened_from_the_episodes(pilot)
        first = kept.episode_id
        await pilot.press("right", "right", "q", "down")
        app.screen.action_label()  # `l`, and the keys after it before the screen's resume is handled
        kept.action_label(True)
        kept.action_move(1)
        kept.action_label(False)
        await settle(pilot)
        assert app.screen is kept and kept.episode_id != first
        assert saved(ws_path, "stable") == [(kept.episode_id, 0, True), (kept.episode_id, 1, False)]
        assert kept.step == 1  # the keys typed ahead moved it, and its resume left it there


async def test_frames_arriving_while_the_screen_is_taken_down_are_dropped(make_app: MakeApp) -> None:
    """A worker's frames can land after a quick `q` has begun to take the views apart."""
    app = make_app(screen="label", goal="stable", episode=1)
    async with app.run_test(size=(80, 24)) as pilot:
        screen = app.screen
        assert isinstance(screen, LabelScreen)
        await screen.query_one("#main-frame", FrameView).query_one(".frame-image").remove()
        screen._frames_ready(screen.episode_id)  # must neither raise nor crash the app
        await pilot.press("q")
        assert type(app.screen).__name__ == "EpisodesScreen"
        await pilot.press("q")
    assert app.return_code == 0


async def test_the_probability_line_says_why_it_is_empty(make_app: MakeApp) -> None:
    """No discriminator: said so once the worker looked, not while it is still looking."""
    from tui.widgets.timeline import COMPUTING, NO_DISCRIMINATOR, Timeline

    app = make_app(screen="label", goal="stable", episode=2)
    async with app.run_test(size=(120, 40)) as pilot:
        await settle(pilot)
        timeline = app.screen.query_one(Timeline)
        assert timeline.probs is None and timeline.note == NO_DISCRIMINATOR
        screen = app.screen
        assert isinstance(screen, LabelScreen)
        screen._show_probs(None, None)
        screen.load_probs()  # another episode: looked up afresh, and said so meanwhile
        assert timeline.note == COMPUTING  # the worker answers on this thread, after the next await
        await settle(pilot)
        assert timeline.note == NO_DISCRIMINATOR


async def test_undo_leaves_a_label_another_program_wrote_since(make_app: MakeApp, ws_path: Path) -> None:
    from core.store.labels import set_labels

    app = make_app(screen="label", goal="stable", episode=1)
    async with app.run_test(size=(120, 40)) as pilot:
        await settle(pilot)
        await pilot.press("space", "right", "right", "p")
        with Workspace.open(ws_path) as ws:
            set_labels(ws, "stable", 1, [1], False)  # `primer label` in another shell
        await pilot.press("u")
        assert saved(ws_path, "stable") == [(1, 1, False)]
        said = [str(n.message) for n in app._notifications]
        assert any("undone: 2 frames back to unlabelled" in m and "1 frame labelled since" in m for m in said)
        screen = app.screen
        assert isinstance(screen, LabelScreen) and screen.labels == {1: False}


async def test_a_key_on_an_episode_another_program_replaced_labels_nothing(
    make_app: MakeApp, ws_path: Path
) -> None:
    """Another program removes the episode shown and records another under its id: the screen's
    label (and undo) would land on frames nobody saw, so it is refused."""
    app = make_app(screen="label", goal="stable", episode=1)
    async with app.run_test(size=(120, 40)) as pilot:
        await settle(pilot)
        await pilot.press("p")
        with Workspace.open(ws_path) as ws, ws.transaction() as db:
            db.execute("UPDATE episodes SET uid = 'f' || uid WHERE id = 1")
        await pilot.press("right", "p", "u")
        assert saved(ws_path, "stable") == [(1, 0, True)]
        said = [str(n.message) for n in app._notifications]
        assert any("episode 1 is no longer the episode shown" in m for m in said)
        assert any("episode 1 is no longer the episode labelled" in m for m in said)


async def test_labels_another_app_writes_in_other_episodes_change_the_goal_counts(
    make_app: MakeApp, ws_path: Path
) -> None:
    """Two apps (or `primer label-auto`) on one workspace: the goal's counts on the status line
    follow labels written elsewhere in any episode, not only in the one shown."""
    from core.store.labels import set_labels
    from tests.tui.conftest import until

    app = make_app(screen="label", goal="stable", episode=1)
    async with app.run_test(size=(120, 40)) as pilot:
        await settle(pilot)
        screen = app.screen
        assert isinstance(screen, LabelScreen)
        await pilot.press("p")
        assert "goal +1 −0" in screen._status()
        with Workspace.open(ws_path) as ws:
            set_labels(ws, "stable", 3, [0, 1, 2], False)
        assert await until(pilot, lambda: "goal +1 −3" in screen._status(), timeout=10)
        assert "this episode +1 −0" in screen._status()
