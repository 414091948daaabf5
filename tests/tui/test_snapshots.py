"""Snapshot tests of the screens, images drawn as half-block cells.

Update after an intended change with `pytest tests/tui/test_snapshots.py --snapshot-update`
and look at the report before committing.
"""

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from textual.pilot import Pilot
from textual.widgets import Input

from tests.tui.conftest import settle
from tui.app import PrimerApp

MakeApp = Callable[..., PrimerApp]


def test_episodes_screen(make_app: MakeApp, snap_compare: Any) -> None:
    assert snap_compare(make_app(), terminal_size=(120, 40), run_before=settle)


def test_label_screen(make_app: MakeApp, snap_compare: Any) -> None:
    async def labelled(pilot: Pilot[Any]) -> None:
        await pilot.press("]", "p", "right", "space", "right", "right", "n", "right", "right")
        await settle(pilot)

    app = make_app(screen="label", goal="stable", episode=3)
    assert snap_compare(app, terminal_size=(120, 40), run_before=labelled)


def test_label_screen_small_terminal(make_app: MakeApp, snap_compare: Any) -> None:
    app = make_app(screen="label", goal="off", episode=2, step=5)
    assert snap_compare(app, terminal_size=(80, 24), run_before=settle)


def test_goal_picker(make_app: MakeApp, snap_compare: Any) -> None:
    async def picker(pilot: Pilot[Any]) -> None:
        await settle(pilot)
        await pilot.press("g")
        await pilot.pause()
        pilot.app.screen.query_one(Input).cursor_blink = False  # the name has the focus; no blink
        await pilot.pause()

    assert snap_compare(make_app(), terminal_size=(80, 24), run_before=picker)


def test_episodes_screen_small_terminal(make_app: MakeApp, snap_compare: Any) -> None:
    assert snap_compare(make_app(), terminal_size=(80, 24), run_before=settle)


def test_goals_screen(make_app: MakeApp, snap_compare: Any) -> None:
    assert snap_compare(make_app(screen="goals"), terminal_size=(120, 40), run_before=settle)


def test_goals_screen_small_terminal(make_app: MakeApp, snap_compare: Any) -> None:
    assert snap_compare(make_app(screen="goals"), terminal_size=(80, 24), run_before=settle)


def test_jobs_screen(make_app: MakeApp, snap_compare: Any) -> None:
    assert snap_compare(make_app(screen="jobs"), terminal_size=(120, 40), run_before=settle)


def test_jobs_screen_small_terminal(make_app: MakeApp, snap_compare: Any) -> None:
    assert snap_compare(make_app(screen="jobs"), terminal_size=(80, 24), run_before=settle)


def test_keys_help(make_app: MakeApp, snap_compare: Any) -> None:
    async def helped(pilot: Pilot[Any]) -> None:
        await settle(pilot)
        await pilot.press("question_mark")
        await settle(pilot)

    assert snap_compare(make_app(screen="goals"), terminal_size=(120, 40), run_before=helped)


def _compare_app(make_app: MakeApp, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> PrimerApp:
    from tests.tui.test_compare_screen import results

    results(tmp_path / "cmp")
    monkeypatch.chdir(tmp_path)  # the title names the folder: the same one in every run
    return make_app(screen="compare", compare=Path("cmp"))


def test_compare_screen(
    make_app: MakeApp, snap_compare: Any, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    app = _compare_app(make_app, tmp_path, monkeypatch)
    assert snap_compare(app, terminal_size=(120, 40), run_before=settle)


def test_compare_screen_small_terminal(
    make_app: MakeApp, snap_compare: Any, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    app = _compare_app(make_app, tmp_path, monkeypatch)
    assert snap_compare(app, terminal_size=(80, 24), run_before=settle)


# -- the animated screens, held still on one frame ---------------------------------------
# Their clips play on timers and their titles count seconds; a snapshot stops the screen's
# timers once everything is loaded and draws the first frames, with the clock at zero.


def _still(screen: Any) -> None:
    for timer in list(screen._timers):  # Textual keeps a screen's timers here
        timer.pause()


def _demo_app(demo_ws_path: Path, halfcell: type[Any]) -> PrimerApp:
    return PrimerApp(
        demo_ws_path, halfcell, screen="demo", primitives=["p1", "p2", "repeat:0"], segment=10, seed=40
    )


async def _demo_still(pilot: Pilot[Any]) -> None:
    from tests.tui.test_demo_screen import wait_previews

    screen = pilot.app.screen
    await wait_previews(pilot, screen)  # type: ignore[arg-type]
    _still(screen)
    screen.ended = screen.started  # type: ignore[attr-defined]
    screen.tick = 0  # type: ignore[attr-defined]
    screen.play_previews()  # type: ignore[attr-defined]
    screen.show_title()  # type: ignore[attr-defined]
    screen.show_status()  # type: ignore[attr-defined]
    await pilot.pause()


def test_demo_screen(demo_ws_path: Path, halfcell: type[Any], snap_compare: Any) -> None:
    assert snap_compare(_demo_app(demo_ws_path, halfcell), terminal_size=(120, 40), run_before=_demo_still)


def test_demo_screen_small_terminal(demo_ws_path: Path, halfcell: type[Any], snap_compare: Any) -> None:
    assert snap_compare(_demo_app(demo_ws_path, halfcell), terminal_size=(80, 24), run_before=_demo_still)


async def _judge_still(pilot: Pilot[Any]) -> None:
    from tests.tui.conftest import until

    screen: Any = pilot.app.screen
    assert await until(pilot, lambda: not screen.busy and all(v.image is not None for v in screen.views))
    _still(screen)
    screen.tick = 0
    screen.play()
    await pilot.pause()


def test_judge_screen(demo_ws_path: Path, halfcell: type[Any], snap_compare: Any) -> None:
    app = PrimerApp(demo_ws_path, halfcell, screen="judge", primitives=["p1"])
    assert snap_compare(app, terminal_size=(120, 40), run_before=_judge_still)


def test_judge_screen_small_terminal(demo_ws_path: Path, halfcell: type[Any], snap_compare: Any) -> None:
    app = PrimerApp(demo_ws_path, halfcell, screen="judge", primitives=["p1"])
    assert snap_compare(app, terminal_size=(80, 24), run_before=_judge_still)


async def _evaluation_still(pilot: Pilot[Any]) -> None:
    from tests.tui.conftest import until
    from tui.screens.evaluation import SIZE, EvaluationScreen

    await pilot.press("tab", "v")  # the goals screen's evaluation of its first primitive
    screen = pilot.app.screen
    assert isinstance(screen, EvaluationScreen)
    frames = pilot.app.frames  # type: ignore[attr-defined]

    def first_frame() -> bool:
        return screen.current is not None and frames.cached(screen.current.id, 0, SIZE) is not None

    assert await until(pilot, first_frame, timeout=90)
    _still(screen)
    screen.step = 0
    screen.tick()
    await pilot.pause()


def test_evaluation_screen(demo_ws_path: Path, halfcell: type[Any], snap_compare: Any) -> None:
    app = PrimerApp(demo_ws_path, halfcell, screen="goals")
    assert snap_compare(app, terminal_size=(120, 40), run_before=_evaluation_still)


def test_evaluation_screen_small_terminal(demo_ws_path: Path, halfcell: type[Any], snap_compare: Any) -> None:
    app = PrimerApp(demo_ws_path, halfcell, screen="goals")
    assert snap_compare(app, terminal_size=(80, 24), run_before=_evaluation_still)
