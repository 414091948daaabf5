"""A checkbox that shows its state by its mark, not by colour alone.

Textual's checkbox draws an X in both states and tells them apart by colour, which a
256-colour terminal (tmux, many SSH sessions) can render alike. This one draws the X only
when checked.
"""

from textual.widgets import Checkbox


class Check(Checkbox):
    def on_mount(self) -> None:
        self._mark()

    def watch_value(self) -> None:
        self._mark()
        super().watch_value()

    def _mark(self) -> None:
        self.BUTTON_INNER = "X" if self.value else " "
        self.refresh()
