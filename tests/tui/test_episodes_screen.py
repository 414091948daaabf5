from collections.abc import Callable

from core.store.episodes import record
from core.store.labels import list_labels
from core.store.workspace import Workspace
from tests.tui.conftest import settle, until
from tui.app import PrimerApp
from tui.pictures import MAIN_SIZE
from tui.screens.episodes import PLAY_AHEAD, EpisodesScreen
from tui.screens.label import LabelScreen
from tui.widgets.frame_view import FrameView


async def test_browse_play_and_open_label(make_app: Callable[..., PrimerApp], ws_path: object) -> None:
    app = make_app()
    async with app.run_test(size=(120, 40)) as pilot:
        await settle(pilot)
        screen = app.screen
        assert isinstance(screen, EpisodesScreen)
        assert screen.current is not None and screen.current.id == 1
        assert all(v.image is not None for v in screen.query(".thumb").results(FrameView))
        await pilot.press("down")
        assert screen.current.id == 2
        await pilot.press("space")
        assert await until(pilot, lambda: screen.play_step > 0)
        await pilot.press("space", "plus", "plus")
        assert not screen.playing
        step = screen.play_step
        await pilot.press("enter")
        await pilot.pause()
        # No goal chosen yet: the picker asks; enter takes the first goal.
        await pilot.press("enter")
        await pilot.pause()
        label = app.screen
        assert isinstance(label, LabelScreen)
        assert (label.episode_id, label.step, label.goal_name) == (2, step, "stable")
        await pilot.press("n", "q")
        assert app.screen is screen
    with Workspace.open(ws_path) as ws:  # type: ignore[arg-type]
        assert [(lab.episode, lab.step, lab.positive) for lab in list_labels(ws, "stable")] == [
            (2, step, False)
        ]


async def test_the_player_renders_ahead_of_its_step_not_the_whole_episode(
    make_app: Callable[..., PrimerApp],
) -> None:
    app = make_app()
    async with app.run_test(size=(120, 40)) as pilot:
        await settle(pilot)
        screen = app.screen
        assert isinstance(screen, EpisodesScreen) and screen.current is not None
        ep = screen.current
        assert ep.length > 2 * PLAY_AHEAD, ep.length  # the template's random episodes are long enough

        def rendered() -> list[int]:
            return [s for s in range(ep.length + 1) if screen.frames.cached(ep.id, s, MAIN_SIZE) is not None]

        assert rendered() == list(range(PLAY_AHEAD + 1))  # browsing renders what is looked at
        await pilot.press("plus", "plus", "plus", "space")  # 8x: the renderer keeps ahead as it plays
        assert await until(pilot, lambda: not screen.playing, 30)
        assert screen.play_step == ep.length and rendered() == list(range(ep.length + 1))


async def test_episodes_recorded_elsewhere_appear(
    make_app: Callable[..., PrimerApp], ws_path: object
) -> None:
    """`primer record` in another terminal while the app is open: the table follows it."""
    app = make_app()
    async with app.run_test(size=(120, 40)) as pilot:
        await settle(pilot)
        screen = app.screen
        assert isinstance(screen, EpisodesScreen)
        before = len(screen.episodes)
        with Workspace.open(ws_path) as ws:  # type: ignore[arg-type]
            record(ws, 1, seed=900)
        assert await until(pilot, lambda: len(screen.episodes) == before + 1)
        assert screen.current is not None and screen.current.id == 1  # the cursor stays where it was


async def test_an_episode_whose_file_is_gone_is_said_once_and_not_played(
    make_app: Callable[..., PrimerApp], ws_path: object
) -> None:
    with Workspace.open(ws_path) as ws:  # type: ignore[arg-type]
        path = ws.path(ws.query("SELECT path FROM episodes WHERE id = 2")[0]["path"])
    path.unlink()
    app = make_app()
    async with app.run_test(size=(120, 40)) as pilot:
        await settle(pilot)
        screen = app.screen
        assert isinstance(screen, EpisodesScreen)
        await pilot.press("down")
        assert screen.current is not None and screen.current.id == 2
        await pilot.press("space")
        assert await until(pilot, lambda: not screen.playing)
        await pilot.pause(1.0)
        said = [n for n in app._notifications if "No such file" in n.message or "cannot read" in n.message]
        assert len(said) == 1 and app.is_running, [n.message for n in app._notifications]


async def test_down_and_l_in_one_burst_open_the_episode_the_cursor_is_on(
    make_app: Callable[..., PrimerApp],
) -> None:
    """Keys that arrive together (typed ahead, a paste, a slow link) are handled before the
    table's highlight message: `l` still opens the episode the cursor moved to."""
    from textual import events

    app = make_app(goal="stable")
    async with app.run_test(size=(120, 40)) as pilot:
        await settle(pilot)
        screen = app.screen
        assert isinstance(screen, EpisodesScreen) and screen.current is not None
        assert screen.current.id == 1
        for key, char in (("down", None), ("down", None), ("l", "l")):
            app.post_message(events.Key(key, char))
        assert await until(pilot, lambda: isinstance(app.screen, LabelScreen))
        label = app.screen
        assert isinstance(label, LabelScreen) and label.episode_id == 3


async def test_keys_typed_while_the_label_screen_opens_reach_it(
    make_app: Callable[..., PrimerApp], ws_path: object
) -> None:
    """`l` then `p` and `right` `n` at once, before the label screen has painted: each is
    handled there, in order, none dropped."""
    from textual import events

    app = make_app(goal="stable")
    async with app.run_test(size=(120, 40)) as pilot:
        await settle(pilot)
        for key, char in (("l", "l"), ("p", "p"), ("right", None), ("n", "n")):
            app.post_message(events.Key(key, char))
        assert await until(pilot, lambda: isinstance(app.screen, LabelScreen))
        await settle(pilot)
    with Workspace.open(ws_path) as ws:  # type: ignore[arg-type]
        labels = [(lab.episode, lab.step, lab.positive) for lab in list_labels(ws, "stable")]
    assert labels == [(1, 0, True), (1, 1, False)]


async def test_a_goal_removed_by_another_program_leaves_the_title(
    make_app: Callable[..., PrimerApp], ws_path: object
) -> None:
    import sqlite3

    from core.store.workspace import DB_NAME
    from tests.tui.conftest import until

    app = make_app(goal="off")
    async with app.run_test(size=(120, 40)) as pilot:
        await settle(pilot)
        screen = app.screen
        assert isinstance(screen, EpisodesScreen)
        conn = sqlite3.connect(ws_path / DB_NAME)  # type: ignore[operator]
        with conn:
            conn.execute("UPDATE goals SET name = 'renamed' WHERE name = 'off'")
        conn.close()
        assert await until(pilot, lambda: app.goal is None, timeout=10)
        title = str(screen.query_one("#episodes-title").render())
        assert "goal: none" in title and "off" not in title.split("goal:")[1]
        said = [str(n.message) for n in app._notifications]
        assert sum("'off' is no longer there" in m for m in said) == 1, said
