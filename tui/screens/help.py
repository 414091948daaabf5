"""The `?` overlay: every key of the screen below it, the ones the footer has no room for too.

The footer shows what fits in 80 columns; this lists all of a screen's bindings,
read from the screen itself, so the list cannot drift from what the keys do.
"""

from typing import Any

from rich.markup import escape
from rich.text import Text
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import VerticalScroll
from textual.screen import Screen
from textual.widgets import Static

from tui.screens.dialog import Dialog


def screen_keys(screen: Screen[Any]) -> list[tuple[str, str]]:
    """(keys, what they do) for every binding of `screen`, keys that do the same joined.

    A binding's tooltip, where it has one, is the longer explanation of its footer word.
    Textual's own screen keys (focus, copy) are left out.
    """
    rows: dict[str, list[str]] = {}
    for bindings in screen._bindings.key_to_bindings.values():
        for b in bindings:
            if b.action == "help" or b.action.startswith(("app.", "screen.")):
                continue
            keys = rows.setdefault(b.tooltip or b.description or b.action, [])
            key = screen.app.get_key_display(b)
            if key not in keys:
                keys.append(key)
    return [(" / ".join(keys), what) for what, keys in rows.items()]


class KeysHelp(Dialog[None]):
    """Lists `keys` under `title`, with `notes` (what the screen's words mean) below them."""

    BINDINGS = [Binding("escape,question_mark,q", "close", "close")]

    def __init__(self, title: str, keys: list[tuple[str, str]], notes: str = "") -> None:
        super().__init__()
        self.title_text = title
        self.keys = keys
        self.notes = notes

    def compose(self) -> ComposeResult:
        width = max((len(k) for k, _ in self.keys), default=4)
        lines = Text()
        for k, what in self.keys:
            lines.append(f"{k:>{width}}", style="bold")
            lines.append(f"  {what}\n")
        lines.rstrip()
        with VerticalScroll(id="help-box"):
            yield Static(f"[b]{escape(self.title_text)}[/b]: keys  (esc or ? closes)", id="help-title")
            yield Static(lines, id="help-keys")
            if self.notes:
                yield Static(self.notes, id="help-notes")

    def action_close(self) -> None:
        self.dismiss(None)
