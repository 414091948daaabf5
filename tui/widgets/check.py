"""A checkbox that shows its state by its mark, not by colour alone, and toggles by space only.

Textual's checkbox draws an X in both states and tells them apart by colour, which a
256-colour terminal (tmux, many SSH sessions) can render alike. This one draws the X only
when checked. Textual's toggles by Enter too, where every dialog here says "enter: start" (or
save): Enter on it unticked a box and left the dialog open; here Enter goes on to the dialog.
"""

from typing import ClassVar

from textual.binding import Binding, BindingType
from textual.widgets import Checkbox


class Check(Checkbox, inherit_bindings=False):
    BINDINGS: ClassVar[list[BindingType]] = [Binding("space", "toggle_button", "Toggle", show=False)]

    def on_mount(self) -> None:
        self._mark()

    def watch_value(self) -> None:
        self._mark()
        super().watch_value()

    def _mark(self) -> None:
        self.BUTTON_INNER = "X" if self.value else " "
        self.refresh()
