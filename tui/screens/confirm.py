"""A yes/no question before something that cannot be taken back (cancelling a running job)."""

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.widgets import Label

from tui.screens.dialog import Dialog


class Confirm(Dialog[bool]):
    """Dismisses with True on y, False on n or esc."""

    BINDINGS = [
        Binding("y", "answer(True)", "yes"),
        Binding("n,escape", "answer(False)", "no"),
    ]

    def __init__(self, question: str) -> None:
        super().__init__()
        self.question = question

    def compose(self) -> ComposeResult:
        with Vertical(id="confirm-box"):
            yield Label(self.question, id="confirm-question")
            yield Label("y: yes · n or esc: no")

    def action_answer(self, yes: bool) -> None:
        self.dismiss(yes)
