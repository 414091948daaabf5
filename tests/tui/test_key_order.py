"""Keys that arrive in one read act one at a time, in order, whatever widget each lands on: a key
behind a Tab off a checkbox, behind a key that opens a dialog, or behind a toggle."""

from collections.abc import Callable
from pathlib import Path
from typing import Any

from textual import events
from textual.pilot import Pilot
from textual.widgets import Input, SelectionList

from core.store.goals import get_goal
from core.store.workspace import Workspace
from tests.tui.conftest import until
from tests.tui.test_label_screen import saved
from tui.app import PrimerApp
from tui.screens.demo_setup import DemoSetup
from tui.screens.goal_settings import GoalSettingsModal
from tui.screens.label import LabelScreen

MakeApp = Callable[..., PrimerApp]


def burst(app: PrimerApp, *keys: str) -> None:
    """Keys posted before any is handled, as a terminal delivers keys that came in one read."""
    for key in keys:
        app.post_message(events.Key(key, key if len(key) == 1 else " " if key == "space" else None))


async def test_a_key_that_opens_a_dialog_and_the_keys_behind_it(make_app: MakeApp, ws_path: Path) -> None:
    """`g Down Enter p` in one read: the picker opens, ↓ moves it, ⏎ picks `off`, and `p` labels
    the frame for it (the keys behind `g` went to the screen beneath the picker, and were lost)."""
    app = make_app(screen="label", goal="stable", episode=1)
    async with app.run_test(size=(80, 24)) as pilot:
        assert await until(pilot, lambda: isinstance(app.screen, LabelScreen))
        await pilot.pause(0.3)
        burst(app, "g", "down", "enter", "p")
        assert await until(pilot, lambda: saved(ws_path, "off") == [(1, 0, True)], 10), saved(ws_path, "off")
        assert app.screen.goal_name == "off"  # type: ignore[attr-defined]
    assert saved(ws_path, "stable") == []


async def settings_on_its_checkbox(
    app: PrimerApp, pilot: Pilot[None], box: str = "#goal-absorbing"
) -> list[Any]:
    """Goal `stable`'s settings dialog open with checkbox `box` focused; the list its answer goes to."""
    await pilot.pause()
    answers: list[Any] = []
    modal = GoalSettingsModal(app.ws, "stable")
    app.push_screen(modal, answers.append)
    await pilot.pause()
    modal.query_one(box).focus()
    await pilot.pause()
    return answers


async def test_keys_behind_a_tab_off_a_checkbox_reach_the_field_it_moved_to(
    make_app: MakeApp, ws_path: Path
) -> None:
    """`space Tab C-u 0 . 9 Enter` from the goal settings' support checkbox: the box toggled,
    the field beneath it (the discount) cleared and typed, and Enter saves what was typed (it
    saved with the first key dropped)."""
    app = make_app(screen="goals")
    async with app.run_test(size=(80, 24)) as pilot:
        answers = await settings_on_its_checkbox(app, pilot, "#goal-support")
        burst(app, "space", "tab", "ctrl+u", "0", ".", "9", "enter")
        assert await until(pilot, lambda: bool(answers), 10)
    with Workspace.open(ws_path) as ws:
        goal = get_goal(ws, "stable")
    assert goal.support_of == "positives" and goal.gamma == 0.9, goal


async def test_enter_on_a_checkbox_answers_its_dialog(make_app: MakeApp, ws_path: Path) -> None:
    """Every dialog says "enter: save" (or start): on a checkbox Enter toggled it instead."""
    app = make_app(screen="goals")
    async with app.run_test(size=(80, 24)) as pilot:
        answers = await settings_on_its_checkbox(app, pilot)
        await pilot.press("space", "enter")
        assert await until(pilot, lambda: bool(answers), 10)
        assert answers[0] is not None and answers[0].absorbing is True


async def test_toggles_in_one_burst_each_toggle_the_item_highlighted(make_app: MakeApp) -> None:
    """`Down space Down space` in the demonstration setup: two items off (both toggled nothing),
    and an item not chosen shows no X."""
    app = make_app(screen="goals")
    async with app.run_test(size=(80, 24)) as pilot:
        answers: list[Any] = []
        setup = DemoSetup(["a", "b", "c"], segment=20)
        app.push_screen(setup, answers.append)
        await pilot.pause()
        burst(app, "down", "space", "down", "space", "tab", "ctrl+u", "7", "enter")
        assert await until(pilot, lambda: bool(answers), 10)
        assert answers == [(["a"], 7)]
        menu = DemoSetup(["a", "b"], segment=20)
        app.push_screen(menu)
        await pilot.pause()
        burst(app, "down", "space")
        lists = menu.query_one(SelectionList)
        assert await until(pilot, lambda: list(lists.selected) == ["a"], 10)
        await pilot.pause()
        rows = [lists.render_line(y).text for y in range(2)]
        assert "X" in rows[0] and "X" not in rows[1], rows
        assert menu.query_one(Input).value == "20"
