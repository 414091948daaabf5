"""A box that shows one picture, fitted to its size, with a caption under it.

The image widget class is chosen at start-up (see `tui.images`); this wrapper
keeps a placeholder visible while a frame is still being rendered.
"""

from contextlib import suppress
from typing import Any

from PIL import Image as PILImage
from textual.app import ComposeResult
from textual.containers import Container, Vertical
from textual.css.query import NoMatches
from textual.widgets import Static


class FrameView(Vertical):
    """Shows a PIL image (or a placeholder) and a one-line caption."""

    DEFAULT_CSS = """
    FrameView > .frame-box { width: 100%; height: 1fr; align: center middle; }
    FrameView .frame-image { width: auto; height: auto; }
    FrameView .frame-image.fills { width: 100%; height: 100%; }
    FrameView .frame-placeholder {
        width: 100%; height: 100%; content-align: center middle; color: $text-muted;
    }
    FrameView > .frame-caption { width: 100%; height: 1; content-align: center middle; }
    """

    def __init__(self, image_cls: type[Any], caption: str = "", **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self._image_cls = image_cls
        self._caption = caption
        self.image: PILImage.Image | None = None

    def compose(self) -> ComposeResult:
        with Container(classes="frame-box"):
            fills = getattr(self._image_cls, "FILLS_BOX", False)
            img = self._image_cls(classes="frame-image fills" if fills else "frame-image")
            img.display = False
            yield img
            yield Static("rendering…", classes="frame-placeholder")
        yield Static(self._caption, classes="frame-caption")

    def show(self, image: PILImage.Image | None, caption: str | None = None) -> None:
        try:
            self._show(image, caption)
        except NoMatches:
            # A frame rendered in a worker can arrive while the view is being taken down (its
            # screen closed); there is nothing left to show it in.
            self._caption = caption if caption is not None else self._caption

    def _show(self, image: PILImage.Image | None, caption: str | None) -> None:
        widget = self.query_one(".frame-image")
        placeholder = self.query_one(".frame-placeholder", Static)
        if image is not self.image:
            self.image = image
            widget.image = image  # type: ignore[attr-defined]
        # Toggling display costs a layout pass, so only do it on a change.
        if widget.display != (image is not None):
            widget.display = image is not None
            placeholder.display = image is None
        if caption is not None:
            self.caption = caption

    @property
    def caption(self) -> str:
        return self._caption

    @caption.setter
    def caption(self, text: str) -> None:
        self._caption = text
        with suppress(NoMatches):  # not composed yet, or being taken down: compose uses _caption
            self.query_one(".frame-caption", Static).update(text, layout=False)
