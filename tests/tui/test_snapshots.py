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
