"""Terminal pictures: textual-image widgets, chosen before the app starts.

textual-image detects the terminal's graphics protocol when first imported, and
that query is impossible once Textual owns the terminal, so `image_class` must run
before `App.run()`. Under tmux and over SSH detection usually falls back to
half-block cells. For those, `HalfcellImage` draws through Textual's line API
with runs of equal cells merged (the lunar sky and ground are large flat
areas) and never asks for a layout pass when the picture changes: stock
half-cell rendering of a 100x33 frame took 30 ms here, this takes under 3 ms.
"""

import logging
import os
import threading
from collections import OrderedDict
from typing import Any

import numpy as np
from PIL import Image as PILImage
from rich.color import Color
from rich.segment import Segment
from rich.style import Style
from textual.strip import Strip
from textual.widget import Widget

PROTOCOLS = ("auto", "kitty", "sixel", "halfcell", "unicode")

_LINES: OrderedDict[tuple[int, int, int], tuple[PILImage.Image, list[list[Segment]]]] = OrderedDict()
_LINES_LOCK = threading.Lock()


def halfcell_lines(image: PILImage.Image, width: int, height: int) -> list[list[Segment]]:
    """Rows of run-merged half-block segments, cached per (image, size); thread-safe.

    Frame workers call this ahead of the cursor so that a key press finds the
    rows ready; run boundaries are found with numpy, so only runs cost Python time.
    """
    if width <= 0 or height <= 0:
        return []
    key = (id(image), width, height)
    with _LINES_LOCK:
        hit = _LINES.get(key)
        if hit is not None and hit[0] is image:
            _LINES.move_to_end(key)
            return hit[1]
    small = np.asarray(image.resize((width, height * 2), PILImage.Resampling.BOX), dtype=np.uint32)
    packed = (small[..., 0] << 16) | (small[..., 1] << 8) | small[..., 2]
    top, bottom = packed[0::2], packed[1::2]
    change = np.ones((height, width), dtype=bool)
    change[:, 1:] = (top[:, 1:] != top[:, :-1]) | (bottom[:, 1:] != bottom[:, :-1])
    lines: list[list[Segment]] = []
    for y in range(height):
        starts = np.flatnonzero(change[y]).tolist()
        ends = [*starts[1:], width]
        t, b = top[y].tolist(), bottom[y].tolist()
        lines.append(
            [Segment("▀" * (e - s0), _style(t[s0], b[s0])) for s0, e in zip(starts, ends, strict=True)]
        )
    with _LINES_LOCK:
        _LINES[key] = (image, lines)
        while len(_LINES) > 1024:
            _LINES.popitem(last=False)
    return lines


_STYLES: dict[tuple[int, int], Style] = {}


def _style(top: int, bottom: int) -> Style:
    style = _STYLES.get((top, bottom))
    if style is None:
        style = Style(
            color=Color.from_rgb(top >> 16, (top >> 8) & 255, top & 255),
            bgcolor=Color.from_rgb(bottom >> 16, (bottom >> 8) & 255, bottom & 255),
        )
        if len(_STYLES) < 65536:
            _STYLES[(top, bottom)] = style
    return style


class HalfcellImage(Widget):
    """A half-block picture drawn through the line API, centred and fitted to its size.

    Changing `image` repaints without a layout pass (the widget's size does not
    depend on the picture), which is what keeps stepping through frames fast.
    """

    FILLS_BOX = True
    DEFAULT_CSS = "HalfcellImage { width: 100%; height: 100%; }"

    def __init__(self, image: PILImage.Image | None = None, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self._image = image
        self._strips: tuple[int, int, int, list[Strip]] | None = None

    @property
    def image(self) -> PILImage.Image | None:
        return self._image

    @image.setter
    def image(self, value: PILImage.Image | None) -> None:
        if value is not None and value.mode != "RGB":
            value = value.convert("RGB")
        self._image = value
        self._strips = None
        self.refresh()

    def fitted(self, width: int, height: int) -> tuple[int, int]:
        """Cells (w, h) that fit the picture inside (width, height) at its aspect."""
        if self._image is None or width <= 0 or height <= 0:
            return 0, 0
        ratio = self._image.width / self._image.height
        w, h = round(2 * height * ratio), height
        if w > width:
            w, h = width, max(1, round(width / (2 * ratio)))
        return max(1, w), max(1, h)

    def _lines(self) -> list[Strip]:
        width, height = self.size
        key = (id(self._image), width, height)
        if self._strips is not None and self._strips[:3] == key:
            return self._strips[3]
        blank = Strip.blank(width, self.rich_style)
        strips = [blank] * height
        if self._image is not None:
            w, h = self.fitted(width, height)
            left, top = (width - w) // 2, (height - h) // 2
            pad_l = Segment(" " * left, self.rich_style)
            pad_r = Segment(" " * (width - w - left), self.rich_style)
            for y, line in enumerate(halfcell_lines(self._image, w, h)):
                strips[top + y] = Strip([pad_l, *line, pad_r], width)
        self._strips = (*key, strips)
        return strips

    def render_line(self, y: int) -> Strip:
        lines = self._lines()
        return lines[y] if 0 <= y < len(lines) else Strip.blank(self.size.width, self.rich_style)


def _detect_cell_size() -> None:
    """Run textual-image's cell size detection, which divides by the terminal's rows and
    columns: a terminal that reports 0x0 (a serial console, some SSH clients until the first
    resize) would end the app with ZeroDivisionError. Then the detection's own answer for an
    unknown terminal (VT340 cells) goes into its cache."""
    from textual_image import _terminal

    # It logs a warning with a traceback when the terminal does not answer its query for the cell
    # size (most do not under tmux or over SSH); with no handler, Python would print it on the
    # terminal the app is about to draw on.
    logging.getLogger("textual_image").addHandler(logging.NullHandler())
    try:
        _terminal.get_cell_size()
    except ZeroDivisionError:
        _terminal.get_cell_size._result = _terminal.CellSize(10, 20)  # type: ignore[attr-defined]


def multiplexed(env: dict[str, str] | None = None) -> bool:
    """Inside tmux or GNU screen, here or on the far side of an SSH session (their TERM
    travels with it). Neither passes the kitty graphics protocol on, and both take the
    string of its detection query (an APC sequence) as the pane's title: detection there
    only wrote `Gi=…;AAAA` over the title of the person's pane."""
    env = dict(os.environ) if env is None else env
    return bool(env.get("TMUX")) or env.get("TERM", "").startswith(("screen", "tmux"))


def image_class(protocol: str = "auto", env: dict[str, str] | None = None) -> type[Any]:
    """The textual-image widget class for `protocol`; call before `App.run()`. Under a
    multiplexer `auto` is half-block cells, chosen without asking the terminal anything."""
    if protocol not in PROTOCOLS:
        raise ValueError(f"image protocol must be one of {', '.join(PROTOCOLS)}")
    if protocol == "halfcell" or (protocol == "auto" and multiplexed(env)):
        return HalfcellImage
    _detect_cell_size()
    from textual_image import widget as tiw  # importing runs the terminal detection
    from textual_image.renderable import HalfcellImage as DetectedHalfcell
    from textual_image.renderable import Image as Detected

    if protocol == "auto":
        return HalfcellImage if Detected is DetectedHalfcell else tiw.Image
    chosen: type[Any] = {
        "kitty": tiw.TGPImage,
        "sixel": tiw.SixelImage,
        "unicode": tiw.UnicodeImage,
    }[protocol]
    return chosen
