"""A status line that wraps instead of cutting, and relays out only when its row count changes.

The label screen repaints its status on every key; laying the screen out again
each time would cost latency, so the widget sets its own height from the
wrapped text and asks for a layout only when that height changes.
"""

from rich.text import Text
from textual.widgets import Static


class StatusLine(Static):
    def show(self, markup: str) -> None:
        width = max(1, self.size.width or self.screen.size.width or 80)
        rows = max(1, len(Text.from_markup(markup).wrap(self.app.console, width)))
        height = self.styles.height
        relayout = height is None or rows != height.value
        if relayout:
            self.styles.height = rows
        self.update(markup, layout=relayout)
