"""Dialog fields: keys that come together act in order; a paste too long is cut and said."""

from typing import Any

import pytest
from textual import events
from textual.app import App, ComposeResult

from core.common.errors import PrimerError
from tui.paste import MAX_PASTE
from tui.widgets.fields import MAX_FIELD, Field, field, whole_number


class OneField(App[None]):
    def compose(self) -> ComposeResult:
        yield field("stable")


async def typed_together(keys: list[tuple[str, str | None]], start: str = "stable") -> str:
    """The field's value after `keys` arrive in one read (posted before any is handled)."""
    app = OneField()
    async with app.run_test() as pilot:
        box = app.query_one(Field)
        box.focus()
        await pilot.pause()
        if start != "stable":
            box.value = start
            box.cursor_position = len(start)
            await pilot.pause()
        for key, char in keys:
            app.post_message(events.Key(key, char))
        await pilot.pause(0.2)
        return box.value


async def test_an_editing_key_acts_before_the_keys_after_it() -> None:
    assert await typed_together([("backspace", "\x7f"), ("C", "C")]) == "C"
    assert await typed_together([("backspace", "\x7f"), ("y", "y"), ("z", "z")], start="x") == "yz"
    assert await typed_together([("a", "a"), ("ctrl+u", "\x15"), ("c", "c"), ("d", "d")], start="b") == "cd"
    assert await typed_together([("left", None), ("left", None), ("X", "X")], start="abc") == "aXbc"


async def test_a_paste_too_long_is_cut_to_fit_and_said() -> None:
    app = OneField()
    async with app.run_test() as pilot:
        box = app.query_one(Field)
        box.focus()
        await pilot.pause()
        box.value = "ab"
        box.cursor_position = 2
        app.post_message(events.Paste("x" * 20_000))
        await pilot.pause(0.2)
        assert box.value == "ab" + "x" * (MAX_FIELD - 2)
        notes = [str(n.message) for n in app._notifications]
        assert any(f"cut to {MAX_FIELD - 2:,} of its 20,000 characters" in n for n in notes), notes
        box.value = ""  # as long as the terminal's reader lets a paste be: it may have been longer
        app.post_message(events.Paste("y" * MAX_PASTE))
        await pilot.pause(0.2)
        notes = [str(n.message) for n in app._notifications]
        assert any(f"of its {MAX_PASTE:,} or more characters" in n for n in notes), notes
        box.value = ""
        app.post_message(events.Paste("short one"))
        await pilot.pause(0.2)
        assert box.value == "short one"


async def test_ctrl_c_says_how_to_quit_in_plain_words(make_app: Any) -> None:
    app = make_app()
    async with app.run_test(size=(120, 40)) as pilot:
        await pilot.press("ctrl+c")
        await pilot.pause()
        notes = [str(n.message) for n in app._notifications]
        assert any("does not quit: press" in n and "[b]" not in n for n in notes), notes


class TwoFields(App[None]):
    def compose(self) -> ComposeResult:
        from textual.widgets import Checkbox

        yield field("stable", id="name")
        yield field("300000", id="steps")
        yield Checkbox("absorbing", id="box")


async def test_keys_after_a_tab_in_the_same_read_go_to_the_next_field() -> None:
    from textual.widgets import Checkbox

    app = TwoFields()
    async with app.run_test() as pilot:
        app.query_one("#name", Field).focus()
        await pilot.pause()
        burst = [("ctrl+u", "\x15"), ("a", "a"), ("tab", "\t"), ("ctrl+u", "\x15"), ("5", "5")]
        burst += [("tab", "\t"), ("space", " ")]
        for key, char in burst:
            app.post_message(events.Key(key, char))
        await pilot.pause(0.3)
        assert app.query_one("#name", Field).value == "a"
        assert app.query_one("#steps", Field).value == "5"
        assert app.query_one("#box", Checkbox).value is True
        assert app.focused is app.query_one("#box", Checkbox)


class NumberField(App[None]):
    def compose(self) -> ComposeResult:
        yield field("", type="integer")


async def test_a_whole_numbers_field_keeps_what_was_typed_and_the_lines_past_a_pastes_first_are_said() -> (
    None
):
    """`2048.0` into a whole number's field is kept as typed (a field that dropped the keys it
    does not take read 20480) and shown invalid, and refused by what reads it, quoted; a paste
    of several lines keeps the first, and says so."""
    app = NumberField()
    async with app.run_test() as pilot:
        box = app.query_one(Field)
        box.focus()
        await pilot.pause()
        for ch in "2048.0":
            app.post_message(events.Key(ch, ch))
        await pilot.pause(0.2)
        assert box.value == "2048.0" and box.has_class("-invalid")
        with pytest.raises(PrimerError, match=r"PPO steps must be a whole number, not '2048.0'"):
            whole_number(box.value, "PPO steps")
        box.value = "2048"
        await pilot.pause()
        assert not box.has_class("-invalid") and whole_number(box.value, "PPO steps") == 2048
    app2 = OneField()
    async with app2.run_test() as pilot:
        box = app2.query_one(Field)
        box.focus()
        await pilot.pause()
        box.value = ""
        app2.post_message(events.Paste("p3\nrm -rf x\n"))
        await pilot.pause(0.2)
        assert box.value == "p3"
        notes = [str(n.message) for n in app2._notifications]
        assert any("only the first line of the paste was kept" in n for n in notes), notes
        app2.post_message(events.Paste("one\n"))  # one line and its newline: nothing to say
        await pilot.pause(0.2)
        assert sum("first line" in str(n.message) for n in app2._notifications) == 1


async def _burst(app: App[Any], keys: tuple[str, ...]) -> None:
    """Keys that arrive in one read, as a fast typist's or a pasted line's do."""
    for key in keys:
        char = key if len(key) == 1 else None
        app.post_message(events.Key(key, char))


async def test_a_dialogs_enter_acts_on_the_keys_typed_before_it_in_one_read(make_app: Any) -> None:
    """Enter starts these dialogs from any of their widgets (a priority binding), and ran as it
    arrived: `Tab C-u 7 Enter` in one read started with the defaults, not N 7, and the reward
    dialog started a 3-million-step job where its rounds were refused when typed slowly."""
    from textual.widgets import Static

    from tui.screens.demo_setup import DemoSetup
    from tui.screens.reward_setup import RewardPrimitiveModal

    app = make_app(screen="goals")
    async with app.run_test(size=(120, 40)) as pilot:
        answers: list[Any] = []
        app.push_screen(DemoSetup(["a", "b"], segment=20), answers.append)
        await pilot.pause()
        await _burst(app, ("tab", "ctrl+u", "7", "enter"))
        for _ in range(100):
            if answers:
                break
            await pilot.pause(0.02)
        assert answers == [(["a", "b"], 7)]
        dialog = RewardPrimitiveModal(app.ws, "land", 0.9)
        app.push_screen(dialog, answers.append)
        await pilot.pause()
        await _burst(app, ("tab", "ctrl+u", "3", "enter"))  # 3 steps for its 5 rounds
        error = dialog.query_one("#train-error", Static)
        for _ in range(100):
            if "rounds need at least" in str(error.render()):
                break
            await pilot.pause(0.02)
        assert "5 rounds need at least 5 steps" in str(error.render()) and app.screen is dialog
        assert len(answers) == 1
