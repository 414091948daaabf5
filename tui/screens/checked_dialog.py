"""A dialog that closes only on an answer it has checked: what is wrong stays on screen in
its `#train-error` line, with everything typed kept, and escape closes it with None."""

from typing import TypeVar

from textual.binding import Binding
from textual.widgets import Static

from core.common.errors import PrimerError
from tui.markup import lit
from tui.screens.dialog import Dialog

T = TypeVar("T")


class CheckedDialog(Dialog[T | None]):
    # Enter on a field submits it (each dialog's `Input.Submitted`); on a checkbox it comes here.
    BINDINGS = [Binding("escape", "cancel", "cancel"), Binding("enter", "finish", show=False)]

    def action_finish(self) -> None:
        self.finish()

    def answer(self) -> T:
        """What was typed, checked (and, for a dialog that saves, saved); PrimerError says what
        is wrong and keeps the dialog open."""
        raise NotImplementedError

    def finish(self) -> None:
        try:
            answer = self.answer()
        except PrimerError as exc:
            self.query_one("#train-error", Static).update(f"[red]{lit(exc)}[/red]")
            return
        self.dismiss(answer)

    def action_cancel(self) -> None:
        self.dismiss(None)
