"""The base of every dialog: it closes once.

Keys queued before a dialog closed still reach it (Enter pressed three times fast), and each
`dismiss` pops whatever screen is on top: the second closed the screen beneath the dialog,
the third the one beneath that, leaving a blank app or a traceback, and ran the dialog's
answer again. A dialog here answers and closes once; later calls do nothing.

A dialog whose Enter starts it from any of its widgets binds Enter with priority, and a
priority binding runs as the key arrives, before the keys typed ahead of it (`Tab C-u 3 Enter`
in one read) have reached the field they were sent to: the dialog answered with its defaults.
`in_order` runs its answer behind those keys instead.
"""

from collections.abc import Callable
from typing import TypeVar

from textual.await_complete import AwaitComplete
from textual.message import Message
from textual.screen import ModalScreen
from textual.widget import Widget

ResultT = TypeVar("ResultT")
HOPS = 8
"""Focus moves a burst of keys can make before the answer runs anyway."""


class InOrder(Message):
    """Run `then` once the widget it was posted to has handled the keys queued before it."""

    def __init__(self, then: Callable[[], None], via: Widget | None, hops: int = 0) -> None:
        super().__init__()
        self.then, self.via, self.hops = then, via, hops


class Dialog(ModalScreen[ResultT]):
    """A modal dialog whose `dismiss` acts once, and only while it is the screen on top."""

    _answered = False

    @property
    def answered(self) -> bool:
        """It has dismissed itself (and is closing, or gone): keys that reach it now are meant
        for the screen beneath."""
        return self._answered

    def dismiss(self, result: ResultT | None = None) -> AwaitComplete:
        if self._answered or not self.is_current:
            done: AwaitComplete = AwaitComplete.nothing()  # type: ignore[no-untyped-call]
            return done
        self._answered = True
        answered = getattr(self.app, "dialog_answered", None)  # `OrderedKeysApp`: the key is done
        if answered is not None:
            answered(self)
        return super().dismiss(result)

    def in_order(self, then: Callable[[], None]) -> None:
        """Run `then` after the keys already sent to the focused widget: posted to its queue,
        behind them, then bubbling up here."""
        target = self.focused
        if target is None:
            then()
            return
        target.post_message(InOrder(then, target))

    def on_in_order(self, message: InOrder) -> None:
        message.stop()
        now = self.focused
        if now is not None and now is not message.via and message.hops < HOPS:
            # A Tab among the keys moved the focus: the keys after it went on to this widget.
            now.post_message(InOrder(message.then, now, message.hops + 1))
            return
        message.then()
