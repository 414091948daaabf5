"""Neighbouring frames around the cursor, each with its step and label mark."""

from typing import Any

from textual.app import ComposeResult
from textual.containers import Horizontal

from tui.widgets.frame_view import FrameView


class Filmstrip(Horizontal):
    """`count` thumbnails centred on the cursor; the centre one is highlighted."""

    # The current frame is marked by its caption's colour, not a border: a border takes two of a
    # small terminal's few rows, and left the current picture a single row at 80x24.
    DEFAULT_CSS = """
    Filmstrip { height: 8; width: 100%; }
    Filmstrip > FrameView { width: 1fr; height: 100%; border: none; }
    Filmstrip > FrameView.current > .frame-caption { background: $accent; color: $text; text-style: bold; }
    """

    def __init__(self, image_cls: type[Any], count: int = 7, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.count = count
        self._image_cls = image_cls

    def compose(self) -> ComposeResult:
        for i in range(self.count):
            view = FrameView(self._image_cls, classes="thumb", id=f"thumb-{i}")
            if i == self.count // 2:
                view.add_class("current")
            yield view

    def views(self) -> list[FrameView]:
        return list(self.query(FrameView))

    def offsets(self) -> range:
        half = self.count // 2
        return range(-half, self.count - half)
