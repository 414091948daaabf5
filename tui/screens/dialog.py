"""The base of every dialog: it closes once.

Keys queued before a dialog closed still reach it (Enter pressed three times fast), and each
`dismiss` pops whatever screen is on top: the second closed the screen beneath the dialog,
the third the one beneath that, leaving a blank app or a traceback, and ran the dialog's
answer again. A dialog here answers and closes once; later calls do nothing.
"""

from typing import TypeVar

from textual.await_complete import AwaitComplete
from textual.screen import ModalScreen

ResultT = TypeVar("ResultT")


class Dialog(ModalScreen[ResultT]):
    """A modal dialog whose `dismiss` acts once, and only while it is the screen on top."""

    _answered = False

    def dismiss(self, result: ResultT | None = None) -> AwaitComplete:
        if self._answered or not self.is_current:
            done: AwaitComplete = AwaitComplete.nothing()  # type: ignore[no-untyped-call]
            return done
        self._answered = True
        return super().dismiss(result)
