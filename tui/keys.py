"""Keys act one at a time, in the order they came.

A terminal delivers keys typed fast, or sent by tmux in one call, in one read, and Textual hands
each to the widget focused when the app takes it from its queue, while the key before it may
still be on its way: Tab, `g` or a checkbox's space are bindings that run only once their key
has bubbled back up to the app, so the keys behind them went to the widget focused before the
Tab moved on, or to the screen beneath the dialog `g` opens, and were lost (`Tab C-u 7` after a
checkbox left the field as it was, `g Down Enter p` on the label screen labelled nothing).

Here the app takes the next key only once the last one has been handled: a marker posted
behind the key, to the widget it was sent to, and behind what the key made that widget post to
itself, bubbles up to the app after them (each widget's queue keeps its order, and they bubble
first). The next key goes at once if the key left
the same screen on top, else after the screen's next refresh, by when a screen the key opened
is mounted and has its focus; while a dialog that answered is still closing, the key waits for
the screen beneath. A marker lost with a widget the key closed is waited for at most `KEY_WAIT`.
"""

from collections import deque
from functools import partial
from typing import Generic, TypeVar

from textual import events
from textual.app import App
from textual.message import Message
from textual.message_pump import MessagePump
from textual.timer import Timer

from tui.screens.dialog import Dialog

ReturnT = TypeVar("ReturnT")

KEY_WAIT = 0.5
"""Seconds the next key waits at most for the last one's marker."""
CLOSING_WAITS = 50
"""Checks, 20 ms apart, that a key waits for a closing dialog to be gone or the screen on top
to be mounted (then it goes anyway)."""


class KeyHandled(Message):
    """Behind a key, in the queue of the widget it was sent to; it reaches the app after the key."""

    def __init__(self, token: int) -> None:
        super().__init__()
        self.token = token


class OrderedKeysApp(App[ReturnT], Generic[ReturnT]):
    """An app that hands its widgets one key at a time (see the module's note)."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]
        self._keys: deque[events.Key] = deque()
        self._key_serial = 0
        self._key_in_flight = 0
        """The number of the key being handled; 0 while none is."""
        self._key_timer: Timer | None = None
        self._closing_waits = 0
        self._key_retry: Timer | None = None
        self._key_screen: object = None
        """The screen on top when the key in flight was sent."""

    async def on_event(self, event: events.Event) -> None:
        if isinstance(event, events.Key) and not event.is_forwarded:
            self._keys.append(event)
            await self._next_key()
            return
        await super().on_event(event)

    def key_first(self, event: events.Key) -> None:
        """Hand `event` (a key taken back from a widget that was closing) on before the keys that
        came after it."""
        self._keys.appendleft(events.Key(event.key, event.character))
        self.call_next(self._next_key)

    async def _next_key(self) -> None:
        if self._key_in_flight or not self._keys:
            return
        screen = self.screen
        # A dialog that answered is closing (its keys are for the screen beneath); a screen not
        # yet mounted has no widgets to take a key.
        waiting = (isinstance(screen, Dialog) and screen.answered) or not screen.is_mounted
        if waiting and self._closing_waits < CLOSING_WAITS:
            if self._key_retry is None:  # one wait at a time, whatever keys come meanwhile
                self._closing_waits += 1
                self._key_retry = self.set_timer(0.02, self._retry_key)
            return
        if self._closing_waits and not waiting:  # the dialog is gone: once its screen beneath
            self._closing_waits = 0  # has refreshed, its focus is back where the key goes
            self.call_after_refresh(self._retry_key)
            return
        self._closing_waits = 0
        event = self._keys.popleft()
        self._key_serial += 1
        token = self._key_in_flight = self._key_serial
        target = self.focused or self.screen
        self._key_screen = self.screen
        self._key_timer = self.set_timer(KEY_WAIT, partial(self._key_done, token))
        await super().on_event(event)  # a priority binding runs here; else the key is forwarded
        # The marker is posted from the widget's own queue once the key is handled there, so it
        # goes behind what the key made the widget post to itself (a table's RowSelected, a
        # field's Submitted), which the screen acts on.
        if not target.call_later(self._mark, target, token):  # the widget is closing
            self.call_after_refresh(self._key_done, token)

    def _mark(self, target: MessagePump, token: int) -> None:
        if not target.post_message(KeyHandled(token)):
            self.call_after_refresh(self._key_done, token)

    def dialog_answered(self, dialog: "Dialog[object]") -> None:
        """`dialog` dismissed itself on the key in flight: its widgets go with it, and the
        marker behind the key with them, so the key is done (the next waits for it to close)."""
        if self._key_in_flight and self._key_screen is dialog:
            self.call_after_refresh(self._key_done, self._key_in_flight)

    def _retry_key(self) -> None:
        self._key_retry = None
        self.call_next(self._next_key)

    def on_key_handled(self, message: KeyHandled) -> None:
        message.stop()
        if self.screen is self._key_screen:  # held keys (an arrow) go on without a refresh each
            self._key_done(message.token)
        else:
            self.call_after_refresh(self._key_done, message.token)

    def _key_done(self, token: int) -> None:
        if token != self._key_in_flight:  # a late marker, or the timer of a key already done
            return
        self._key_in_flight = 0
        if self._key_timer is not None:
            self._key_timer.stop()
            self._key_timer = None
        self.call_next(self._next_key)
