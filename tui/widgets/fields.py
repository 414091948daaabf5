"""Text fields of the app's dialogs, bounded, and editing in the order keys come.

A field takes at most `MAX_FIELD` characters: every value typed into one (a name, a count, a
list of components) is far shorter, and Textual re-measures a field on every key, so a paste
of a hundred thousand characters into an unbounded one would take minutes of CPU. A longer
paste is cut to what fits, and said.

Textual runs a field's editing keys (backspace, ctrl+u, the arrows) as bindings, found once the
key has bubbled up to the app, while the next key, if it came in the same read, goes straight
to the field: `backspace C` typed together gave an empty field, `x backspace y z` gave `yx`.
A `Field` runs its own bindings when the key reaches it, so every key acts in its turn. Tab
moves the focus when it reaches the field too, and keys that were sent to the field before it
moved (`C-u a Tab 5` in one read put `a5` in the name and left the steps as they were) go on to
the widget that has the focus now.
"""

import time
from collections.abc import Callable
from typing import Any

from textual import events
from textual.validation import Integer
from textual.widget import Widget
from textual.widgets import Input

from core.common.errors import PrimerError
from core.common.numbers import whole_number as parse_whole
from core.common.text import shown
from tui.keys import OrderedKeysApp
from tui.paste import MAX_PASTE
from tui.screens.dialog import Dialog

MAX_FIELD = 200
REFUSED_AGAIN_S = 2.0
"""A refused character is said at most once in this many seconds (a held key would flood)."""


def redeliver(widget: Widget, event: events.Key, then: Callable[[], None] | None = None) -> None:
    """Take `event` from `widget` and hand it to the app again after the next refresh, as if it
    arrived then (`then` first): by then a dialog that was answering has closed, and the key
    goes to whatever has the focus."""
    event.stop()
    event.prevent_default()
    again = events.Key(event.key, event.character)

    def deliver() -> None:
        if then is not None:
            then()
        app = widget.app
        if isinstance(app, OrderedKeysApp):  # before the keys that came after it
            app.key_first(again)
        else:
            app.post_message(again)

    widget.app.call_after_refresh(deliver)


def keys_in_order(widget: Widget, event: events.Key) -> bool:
    """Whether `event` was handled here the way keys typed together need: one sent to `widget`
    before its dialog closed goes to the screen beneath, one sent before a Tab moved the focus
    goes on to the widget that has it now, and Tab moves the focus at once (as a binding it
    would run after the keys behind it had gone to the old widget)."""
    screen = widget.screen
    if screen is not widget.app.screen or (isinstance(screen, Dialog) and screen.answered):
        redeliver(widget, event)  # `g Down Enter p` on the label screen: the `p`
        return True
    focused = screen.focused
    if focused is not None and focused is not widget:  # sent here before a Tab moved the focus
        event.stop()
        event.prevent_default()
        focused.post_message(events.Key(event.key, event.character))
        return True
    if event.key in ("tab", "shift+tab"):
        event.stop()
        event.prevent_default()
        if event.key == "tab":
            screen.focus_next()
        else:
            screen.focus_previous()
        return True
    return False


class Field(Input):
    """An `Input` whose own editing keys act in order, and whose pastes are cut to fit. (Textual
    calls each class's handler in turn, this one first, unless one prevents the default.)"""

    _submitted = False
    """Enter was just run here: its dialog may close on it, and keys behind it wait until then."""

    async def _on_key(self, event: events.Key) -> None:
        if self._submitted:
            # Keys sent with the Enter (`g Down Enter p`): delivered again once the dialog has
            # answered, to the screen beneath if it closed, or here if it stayed open.
            redeliver(self, event, then=self._typed_on)
            return
        if keys_in_order(self, event):
            return
        for binding in self._bindings.key_to_bindings.get(event.key, ()):
            if not binding.priority and await self.app.run_action(binding.action, self):
                event.stop()
                event.prevent_default()
                self._submitted = binding.action == "submit"
                return
        if event.is_printable:
            return  # typed into the field
        # A key the field does not take (↓ in the goal picker moves its list) is its dialog's
        # or screen's binding: run it now too, or `Down Enter` in one read submits before the
        # list has moved, and picks what was highlighted before.
        for node in self.ancestors:
            for binding in node._bindings.key_to_bindings.get(event.key, ()):
                if not binding.priority and await self.app.run_action(binding.action, node):
                    event.stop()
                    event.prevent_default()
                    return

    def _typed_on(self) -> None:
        self._submitted = False

    _refused_at = -1e9

    def restricted(self) -> None:
        """A character the field does not take (a letter in a number's): said, not only rung, as
        `2e3x` typed would otherwise read 23 and be taken for what was typed. Once in a while,
        not for every key of a burst."""
        self.app.bell()
        now = time.monotonic()
        if now - self._refused_at > REFUSED_AGAIN_S:
            takes = {"integer": "a whole number (digits only)", "number": "a number"}.get(self.type)
            self.notify(
                f"this field takes {takes or 'other characters'}: that key was not typed", severity="warning"
            )
        self._refused_at = now

    def _on_paste(self, event: events.Paste) -> None:
        lines = event.text.splitlines() if event.text else []
        line = lines[0] if lines else ""
        if any(rest.strip() for rest in lines[1:]):  # a field is one line: the rest is not typed
            self.notify(
                f"only the first line of the paste was kept ({len(lines):,} lines): a field is one line",
                severity="warning",
            )
        room = self.max_length - (len(self.value) - len(self.selected_text)) if self.max_length else None
        if room is not None and len(line) > room:
            event.stop()
            event.prevent_default()
            kept = line[: max(room, 0)]
            if kept:
                start, end = sorted(self.selection)
                self.replace(kept, start, end)
            # The terminal's reader cuts a paste at MAX_PASTE: one that long may have been longer.
            total = f"{MAX_PASTE:,} or more" if len(line) == MAX_PASTE else f"{len(line):,}"
            self.notify(
                f"the paste was cut to {len(kept):,} of its {total} characters: a field takes at"
                f" most {self.max_length:,}",
                severity="warning",
            )


def field(*args: Any, **kwargs: Any) -> Field:
    """A `Field` of at most `MAX_FIELD` characters (unless told otherwise). A whole number's
    field (`type="integer"`) keeps every key typed, shown invalid until it is one, and its
    dialog refuses it by `whole_number`: Textual's own integer field drops the keys it does not
    take, so `2048.0` typed read 20480 and `1e3` read 13, and were taken for what was typed."""
    kwargs.setdefault("max_length", MAX_FIELD)
    if kwargs.get("type") == "integer":
        kwargs["type"] = "text"
        kwargs.setdefault("validators", [Integer()])
    return Field(*args, **kwargs)


def whole_number(text: str, name: str) -> int:
    """The whole number typed in field `name`, or a PrimerError that quotes what was typed."""
    try:
        return parse_whole(text)  # ASCII digits, as on the command line: not "١" or "1_0"
    except ValueError:
        raise PrimerError(f"{name} must be a whole number, not {shown(text, 40)!r}") from None
