"""Pick a demonstration's menu of primitives and the env's own actions, and its segment length N."""

from rich.segment import Segment
from textual import events
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.strip import Strip
from textual.widgets import Input, Label, SelectionList
from textual.widgets._toggle_button import ToggleButton

from core.common.errors import PrimerError
from core.store.demonstrations import MAX_MENU, SEGMENT_STEPS
from tui.screens.dialog import Dialog
from tui.widgets.fields import field, keys_in_order, whole_number


class MenuList(SelectionList[str]):
    """The menu's list, taking keys in order as the dialog's fields do (`keys_in_order`), and
    marking a chosen item by its X alone: Textual's list draws an X on every item and tells them
    apart by colour, which a 256-colour terminal (tmux, many SSH sessions) renders alike (as
    `Check` does for a checkbox)."""

    async def _on_key(self, event: events.Key) -> None:
        keys_in_order(self, event)

    def render_line(self, y: int) -> Strip:
        strip = super().render_line(y)
        index = self.scroll_offset.y + y
        if index >= self.option_count or self.get_option_at_index(index).value in self._selected:
            return strip
        segments = list(strip)
        if len(segments) > 1 and segments[1].text == ToggleButton.BUTTON_INNER:
            segments[1] = Segment(" " * len(ToggleButton.BUTTON_INNER), segments[1].style)
        return Strip(segments, strip.cell_length)


class DemoSetup(Dialog[tuple[list[str], int] | None]):
    """Dismisses with (menu, N), or None. Space toggles an item, enter starts. The primitives
    are chosen to start with; the env's own actions (`repeat:A`) too while there are fewer than
    two primitives, as a menu of one item makes no comparisons."""

    BINDINGS = [Binding("escape", "cancel", "cancel"), Binding("enter", "start", "start", priority=True)]

    def __init__(
        self, primitives: list[str], segment: int = 20, repeats: list[tuple[str, str]] | None = None
    ) -> None:
        super().__init__()
        self.primitives = primitives
        self.repeats = repeats or []
        self.segment = segment

    def compose(self) -> ComposeResult:
        few = len(self.primitives) < 2
        items = [(p, p, i < MAX_MENU) for i, p in enumerate(self.primitives)]
        chosen = sum(selected for _, _, selected in items)
        for value, title in self.repeats:
            items.append((title, value, few and chosen < MAX_MENU))
            chosen += few
        with Vertical(id="demo-setup"):
            yield Label("Demonstrate with  (space: toggle · enter: start · esc: cancel)")
            yield MenuList(*items, id="demo-menu")
            yield Label("steps per choice (N)")
            yield field(str(self.segment), id="demo-segment", type="integer")

    def on_mount(self) -> None:
        self.query_one(SelectionList).focus()

    def action_start(self) -> None:
        self.in_order(self._start)

    def _start(self) -> None:
        menu = list(self.query_one(SelectionList).selected)
        try:
            n = SEGMENT_STEPS.check("N", whole_number(self.query_one(Input).value, "N"))
        except PrimerError as exc:
            self.notify(str(exc), severity="error", markup=False)
            return
        if not menu:
            self.notify("pick at least one item", severity="error")
        elif len(menu) > MAX_MENU:
            self.notify(f"at most {MAX_MENU} items (keys 1-{MAX_MENU})", severity="error")
        else:
            self.dismiss((menu, n))

    def action_cancel(self) -> None:
        self.dismiss(None)
