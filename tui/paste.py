"""A terminal parser that keeps a bracketed paste one bounded event.

Textual's parser turns every escape byte inside a bracketed paste into key events, one per
character after it: a 320 KB paste holding escape bytes became about 300,000 key events and
kept the app at full CPU for over a minute, growing past a gigabyte, before any field's
length bound could apply. Here the paste's body is cut to `MAX_PASTE` characters and its
control characters dropped before the parser sees it, so a paste is one `Paste` event whatever
it holds. Input outside a paste is passed on at once, untouched (an Escape key press must not
wait for more input), up to a rate of keys no person reaches: a terminal without bracketed
paste sends pasted text as typing, and a flood of label keys (13 ms each on the label screen)
would keep the app busy, with `q` waiting behind them, for minutes. What comes within 50 ms of
a paste's end is dropped: a terminal that leaves an end marker inside pasted text (tmux does)
sends the rest of the text as typing.
"""

import re
import time
from collections.abc import Callable, Iterable, Iterator

from textual import events
from textual._xterm_parser import XTermParser
from textual.message import Message

START, END = "\x1b[200~", "\x1b[201~"
MAX_PASTE = 10_000
"""Characters of one paste kept: far more than any field of the app holds."""
_KEPT = {"\t", "\n", "\r"}
KEYS_BURST = 256
"""Keys let through at once outside a paste (what a person typed while the app was busy)."""
KEYS_RATE = 64.0
"""Keys a second the allowance refills at: above key repeat (30-50 a second), far below what a
flood sends; beyond it, keys outside a paste are dropped. Mouse reports are not counted."""
AFTER_PASTE = 0.05
"""Seconds after a paste's end in which input is dropped: a terminal that leaves an end marker
inside pasted text (tmux does) sends the rest of the text at once, and it must not act as keys
(`n` labels a frame); no person types within 50 ms of a paste."""
TELL_EVERY = 5.0
"""Seconds between two notes that input was dropped."""


def _clean(text: str) -> str:
    return "".join(c for c in text if c.isprintable() or c in _KEPT)


def _partial(text: str, marker: str) -> int:
    """How many characters at the end of `text` could begin `marker`."""
    for n in range(min(len(marker) - 1, len(text)), 0, -1):
        if marker.startswith(text[-n:]):
            return n
    return 0


class PasteFilter:
    """Stateful: feed it the terminal's input in chunks as they are read."""

    def __init__(self, clock: Callable[[], float] = time.monotonic) -> None:
        self.in_paste = False
        self.dropped = 0
        """Characters of a flood dropped so far."""
        self._clock = clock
        self._allowance, self._at = float(KEYS_BURST), clock()
        self._quiet_until = -1.0
        self._seen = ""  # the last characters passed on outside a paste (a start split across reads)
        self._held = ""  # inside a paste: the end of a chunk that may begin the end marker
        self._kept = 0

    def feed(self, data: str) -> str:
        out: list[str] = []
        while data:
            if not self.in_paste:
                at = (self._seen + data).find(START)
                if at < 0:
                    out.append(self._allowed(data))
                    self._seen = (self._seen + data)[-(len(START) - 1) :]
                    return "".join(out)
                cut = at + len(START) - len(self._seen)  # where the start ends, in `data`
                begins = max(0, cut - len(START))  # the marker itself always passes
                out.append(self._allowed(data[:begins]) + data[begins:cut])
                data, self._seen, self.in_paste, self._kept = data[cut:], "", True, 0
            else:
                text, self._held = self._held + data, ""
                at = text.find(END)
                body, data = (text, "") if at < 0 else (text[:at], text[at + len(END) :])
                if at < 0:
                    keep = _partial(body, END)
                    body, self._held = body[: len(body) - keep], body[len(body) - keep :]
                body = _clean(body)[: MAX_PASTE - self._kept]
                self._kept += len(body)
                out.append(body)
                if at >= 0:
                    out.append(END)
                    self.in_paste = False
                    self._quiet_until = self._clock() + AFTER_PASTE
        return "".join(out)

    def _allowed(self, text: str) -> str:
        """`text`, or as many of its keys as the flood allowance lets through now (its mouse
        reports all: moving a mouse sends many, and each costs the app little)."""
        now = self._clock()
        if text and now < self._quiet_until:  # the rest of a paste that ended early: dropped
            self._quiet_until = now + AFTER_PASTE
            self.dropped += len(text)
            return ""
        self._allowance = min(float(KEYS_BURST), self._allowance + (now - self._at) * KEYS_RATE)
        self._at = now
        kept: list[str] = []
        for token in _tokens(text):
            if _MOUSE.match(token):
                kept.append(token)
            elif self._allowance >= 1.0:
                self._allowance -= 1.0
                kept.append(token)
            else:
                self.dropped += len(token)
        return "".join(kept)


_TOKEN = re.compile(
    r"\x1b\[<[\d;]*[Mm]"  # an SGR mouse report
    r"|\x1b\[M[\s\S]{0,3}"  # an X10 mouse report
    r"|\x1b\[[\x30-\x3f]*[\x20-\x2f]*[\x40-\x7e]?"  # a CSI sequence: one key (an arrow, F5)
    r"|\x1bO.?"  # SS3: one key
    r"|\x1b.?"  # alt and a key, or escape itself
    r"|[\s\S]"  # one character: one key
)
_MOUSE = re.compile(r"\x1b\[(<|M)")


def _tokens(text: str) -> list[str]:
    """`text` cut into what the parser makes one event each of (near enough to count keys)."""
    return _TOKEN.findall(text)


class InputDropped(Message):
    """Input was dropped as a flood or as the rest of a paste (see `PasteFilter`): the app says so."""

    def __init__(self, characters: int) -> None:
        super().__init__()
        self.characters = characters


def split_alt(messages: Iterable[Message]) -> Iterator[Message]:
    """Each Alt+key as Escape, then the key. A terminal sends Alt+N as ESC N, and so reaches
    Escape typed just before N when both come in one read (over SSH, under load, a fast
    typist): Textual reads them as Alt+N, which nothing in the app is bound to, and both keys
    were lost (a range not cancelled, a frame not labelled)."""
    for message in messages:
        if isinstance(message, events.Key) and message.key.startswith("alt+") and len(message.key) > 4:
            yield events.Key("escape", "\x1b")
            yield events.Key(message.key.removeprefix("alt+"), message.character)
        elif isinstance(message, events.Key) and message.key == "escape" and message.character is None:
            yield events.Key("escape", "\x1b")  # `ESCAPE_KEY`, as a lone ESC reads
        else:
            yield message


INTRODUCERS = frozenset("[O]P_\\^X\x1b")
"""What follows ESC in an escape sequence a terminal sends (CSI, SS3, OSC, DCS, APC, ST, PM, SOS),
or a second ESC."""
ESCAPE_KEY = "\x1b[27u"
"""The Escape key written so that no character after it can join it (the kitty keyboard
protocol's form, which Textual's parser reads as Escape)."""


def escapes_apart(data: str) -> str:
    """Every ESC in `data` followed by a character that starts no escape sequence (Escape typed
    just before a key, in one read) written as the Escape key alone. Textual reads ESC p as
    Alt+p (`split_alt` parts those), but ESC p followed by another ESC (an arrow key: `Escape p
    Right` sent together) as the keys `^` and `p`, and ESC ? as `?` alone: the Escape was lost,
    a range not cancelled and a dialog left open, with the keys after it typed into the dialog."""
    if "\x1b" not in data:
        return data
    out = []
    for i, ch in enumerate(data):
        if ch == "\x1b" and i + 1 < len(data) and data[i + 1] not in INTRODUCERS:
            out.append(ESCAPE_KEY)
        else:
            out.append(ch)
    return "".join(out)


class PasteSafeParser(XTermParser):
    """Textual's parser, fed through a `PasteFilter` and `escapes_apart`; says when input was
    dropped."""

    def __init__(self, debug: bool = False, clock: Callable[[], float] = time.monotonic) -> None:
        super().__init__(debug)
        self._paste_filter = PasteFilter(clock)
        self._clock = clock
        self._told, self._told_at = 0, -TELL_EVERY

    def tick(self) -> Iterable[Message]:
        return list(split_alt(super().tick()))  # an escape held for more input comes out here

    def feed(self, data: str) -> Iterable[Message]:
        if not data:  # end of input
            return list(split_alt(super().feed(data)))
        filtered = escapes_apart(self._paste_filter.feed(data))
        out: list[Message] = [*split_alt(super().feed(filtered))] if filtered else []
        dropped = self._paste_filter.dropped - self._told
        if dropped and self._clock() - self._told_at >= TELL_EVERY:
            self._told, self._told_at = self._paste_filter.dropped, self._clock()
            out.append(InputDropped(dropped))
        return out
