"""A bracketed paste is one bounded `Paste` event whatever it holds, however it is read."""

import time
from collections.abc import Callable
from pathlib import Path

import pytest
from textual import constants, events
from textual.drivers import linux_driver

from tests.tui.conftest import until
from tui.app import PrimerApp
from tui.driver import HangupSafeDriver
from tui.paste import (
    END,
    KEYS_BURST,
    KEYS_RATE,
    MAX_PASTE,
    START,
    InputDropped,
    PasteFilter,
    PasteSafeParser,
)


def _events(data: str, chunk: int, then: str = "") -> list[object]:
    """`data` read in chunks of `chunk` at once, then `then` typed a second later."""
    now = [0.0]
    parser = PasteSafeParser(clock=lambda: now[0])
    out: list[object] = []
    for i in range(0, len(data), chunk):
        out += list(parser.feed(data[i : i + chunk]))
    now[0] += 1.0
    return out + (list(parser.feed(then)) if then else [])


@pytest.mark.parametrize("chunk", [1, 2, 5, 6, 7, 4096])
def test_escape_bytes_in_a_paste_give_no_key_events(chunk: int) -> None:
    data = "a" + START + "x\x1b[31my\x1b\x07z\nw" + END
    got = _events(data, chunk, then="b")
    assert [type(e) for e in got] == [events.Key, events.Paste, events.Key]
    assert got[1].text == "x[31myz\nw"  # type: ignore[attr-defined]
    assert [got[0].character, got[2].character] == ["a", "b"]  # type: ignore[attr-defined]


def test_a_huge_paste_is_one_event_of_bounded_size() -> None:
    """Textual's own parser makes about 300,000 key events of it; here it is one `Paste`."""
    body = ("abc\x1b[31mdef\x1bxyz" * 20_000)[:320_000]
    got = _events(START + body + END, 4096)
    (paste,) = got
    assert isinstance(paste, events.Paste) and len(paste.text) == MAX_PASTE


def test_a_flood_outside_a_paste_is_cut_to_a_rate_no_person_types() -> None:
    """A flood of typing (a paste the terminal did not mark as one): a burst is let through,
    then input at `KEYS_RATE`; typing at a person's pace all of it."""
    now = [0.0]
    flt = PasteFilter(clock=lambda: now[0])
    sent = flt.feed("a" * 100_000)
    assert sent == "a" * KEYS_BURST and flt.dropped == 100_000 - KEYS_BURST
    now[0] += 0.5
    assert flt.feed("b" * 5000) == "b" * int(KEYS_RATE * 0.5)
    for _ in range(1000):  # 20 keys a second for 50 s
        now[0] += 0.05
        assert flt.feed("k") == "k"
    assert flt.feed("c" + START) == "c" + START  # a paste's marker passes even in a flood
    now[0] += 1000
    assert flt.feed(END) == END
    now[0] += 1
    mouse = "\x1b[<35;10;5M" * 2000  # a mouse moved for a long while: every report kept
    assert flt.feed("x" * 10_000 + mouse) == "x" * KEYS_BURST + mouse
    now[0] += 1000
    assert flt.feed("\x1b[A" * 300) == "\x1b[A" * KEYS_BURST  # an arrow is one key, not three
    now[0] += 1000
    assert flt.feed(START) == START
    now[0] += 1000
    assert flt.feed(END) == END
    now[0] += 1
    assert flt.feed("d") == "d"


def test_the_rest_of_a_paste_that_ended_early_is_not_typing() -> None:
    """`note ESC[201~ nnnnn` pasted in tmux: the n's must not label frames negative."""
    now = [0.0]
    flt = PasteFilter(clock=lambda: now[0])
    assert flt.feed(START + "note" + END + "nnnnn") == START + "note" + END
    now[0] += 0.02
    assert flt.feed("nnnn") == ""  # still coming at once: still the paste's
    now[0] += 0.2
    assert flt.feed("n") == "n"  # a person's key, after a pause


def test_dropped_input_is_said_once_in_a_while() -> None:
    now = [0.0]
    parser = PasteSafeParser(clock=lambda: now[0])
    got = list(parser.feed("a" * (KEYS_BURST + 100)))
    notes = [e for e in got if isinstance(e, InputDropped)]
    assert [n.characters for n in notes] == [100]
    now[0] += 1.0
    parser.feed("b" * (KEYS_BURST + 100))
    assert not [e for e in parser.feed("c" * 10_000) if isinstance(e, InputDropped)]  # not again yet
    now[0] += 10.0
    again = [e for e in parser.feed("d" * (2 * KEYS_BURST)) if isinstance(e, InputDropped)]
    assert len(again) == 1 and again[0].characters > 0


async def test_the_app_says_input_was_dropped(make_app: Callable[..., PrimerApp]) -> None:
    app = make_app()
    async with app.run_test(size=(100, 30)) as pilot:
        await pilot.pause()
        app.post_message(InputDropped(12_345))
        said = "12,345 characters of input were ignored"
        assert await until(pilot, lambda: any(said in str(n.message) for n in app._notifications))


def test_an_escape_key_outside_a_paste_is_not_held_back() -> None:
    parser = PasteSafeParser()
    assert list(parser.feed("\x1b")) == []  # Textual waits for what may follow, as ever
    time.sleep(constants.ESCAPE_DELAY + 0.05)
    assert [e.key for e in parser.tick()] == ["escape"]  # type: ignore[attr-defined]


def test_the_driver_parses_its_input_this_way(monkeypatch: pytest.MonkeyPatch) -> None:
    seen = []
    monkeypatch.setattr(linux_driver, "XTermParser", getattr(linux_driver, "XTermParser"))  # noqa: B009
    monkeypatch.setattr(
        linux_driver.LinuxDriver,
        "run_input_thread",
        lambda self: seen.append(getattr(linux_driver, "XTermParser")),  # noqa: B009
    )
    HangupSafeDriver.run_input_thread(object.__new__(HangupSafeDriver))
    assert seen == [PasteSafeParser]


def test_escape_and_a_key_in_one_read_are_both_keys() -> None:
    """ESC then N in one read is how a terminal sends Alt+N; nothing in the app is bound to an
    Alt key, so it is Escape, then N (a range cancelled, then a frame labelled)."""
    import time

    from tui.paste import PasteSafeParser

    parser = PasteSafeParser()
    got = [*parser.feed("p\x1bn")]
    time.sleep(0.15)  # the parser holds a lone escape a moment for what may follow it
    got += [*parser.tick(), *parser.feed("")]
    assert [(m.key, m.character) for m in got if hasattr(m, "key")] == [
        ("p", "p"),
        ("escape", "\x1b"),
        ("n", "n"),
    ]


def test_escape_a_key_and_an_arrow_in_one_read_are_the_three_keys() -> None:
    """`Escape p Right` sent together: Textual read ESC p before another ESC as `^` and `p`, and
    ESC ? as `?` alone, so the Escape was lost (a range not cancelled: it was labelled; a dialog
    left open, and the keys after it typed into it)."""
    import time

    from tui.paste import PasteSafeParser

    for data, keys in (
        ("\x1bp\x1b[C", ["escape", "p", "right"]),
        ("?\x1bp\x1b[C", ["question_mark", "escape", "p", "right"]),
        ("\x1b?p", ["escape", "question_mark", "p"]),
        ("\x1bJ", ["escape", "J"]),  # as J typed alone, which is what the app binds
        ("\x1b[C\x1bOP\x1b", ["right", "f1", "escape"]),  # sequences stay whole
    ):
        parser = PasteSafeParser()
        got = [*parser.feed(data)]
        time.sleep(0.15)
        got += [*parser.tick(), *parser.feed("")]
        assert [m.key for m in got if hasattr(m, "key")] == keys, data
        assert all(m.character == "\x1b" for m in got if getattr(m, "key", "") == "escape")


async def test_a_paste_on_a_screen_without_a_field_is_said_and_labels_nothing(
    make_app: Callable[..., PrimerApp], ws_path: Path
) -> None:
    from core.store.labels import list_labels
    from core.store.workspace import Workspace

    app = make_app(screen="label", goal="stable", episode=2)
    async with app.run_test(size=(120, 40)) as pilot:
        await pilot.pause(0.5)
        app.post_message(events.Paste("ppp"))
        said = "a paste does nothing here"
        assert await until(pilot, lambda: any(said in str(n.message) for n in app._notifications))
    with Workspace.open(ws_path) as ws:
        assert list_labels(ws, "stable") == []
