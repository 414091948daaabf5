"""Terminal pictures: textual-image widgets, chosen before the app starts.

textual-image detects the terminal's graphics protocol when first imported, and
that query is impossible once Textual owns the terminal, so `image_class` must run
before `App.run()`. Under tmux and over SSH detection usually falls back to
half-block cells; our own half-block renderer merges runs of equal cells (the
lunar sky and ground are large flat areas), which draws a frame several times
faster than one styled segment per cell and keeps key-to-frame latency low.
"""

from collections import OrderedDict
from typing import IO, Any

from PIL import Image as PILImage
from rich.color import Color
from rich.console import Console, ConsoleOptions, RenderResult
from rich.measure import Measurement
from rich.segment import Segment
from rich.style import Style

PROTOCOLS = ("auto", "kitty", "sixel", "halfcell", "unicode")

_LINES: OrderedDict[tuple[int, int, int], tuple[PILImage.Image, list[list[Segment]]]] = OrderedDict()


def _cell_size() -> Any:
    from textual_image._terminal import get_cell_size

    return get_cell_size()


class FastHalfcell:
    """A rich renderable drawing an image with '▀' cells: top pixel fg, bottom pixel bg."""

    def __init__(
        self,
        image: PILImage.Image | str | IO[bytes],
        width: int | str | None = None,
        height: int | str | None = None,
    ) -> None:
        from textual_image._geometry import ImageSize

        img = image if isinstance(image, PILImage.Image) else PILImage.open(image)
        self._image = img if img.mode == "RGB" else img.convert("RGB")
        self._size = ImageSize(self._image.width, self._image.height, width, height)

    def cleanup(self) -> None:
        pass

    def __rich_measure__(self, console: Console, options: ConsoleOptions) -> Measurement:
        width, _ = self._size.get_cell_size(options.max_width, options.max_height, _cell_size())
        return Measurement(width, width)

    def __rich_console__(self, console: Console, options: ConsoleOptions) -> RenderResult:
        width, height = self._size.get_cell_size(options.max_width, options.max_height, _cell_size())
        for line in halfcell_lines(self._image, width, height):
            yield from line
            yield Segment.line()


def halfcell_lines(image: PILImage.Image, width: int, height: int) -> list[list[Segment]]:
    """Rows of run-merged half-block segments, cached per (image, size)."""
    if width <= 0 or height <= 0:
        return []
    key = (id(image), width, height)
    hit = _LINES.get(key)
    if hit is not None and hit[0] is image:
        _LINES.move_to_end(key)
        return hit[1]
    small = image.resize((width, height * 2), PILImage.Resampling.BOX)
    px = small.tobytes()
    row_bytes = width * 3
    lines: list[list[Segment]] = []
    for y in range(height):
        top = px[2 * y * row_bytes : (2 * y + 1) * row_bytes]
        bottom = px[(2 * y + 1) * row_bytes : (2 * y + 2) * row_bytes]
        line: list[Segment] = []
        run_start = 0
        for x in range(1, width + 1):
            if x < width and top[3 * x : 3 * x + 3] == top[3 * run_start : 3 * run_start + 3] and (
                bottom[3 * x : 3 * x + 3] == bottom[3 * run_start : 3 * run_start + 3]
            ):
                continue
            i = 3 * run_start
            line.append(Segment("▀" * (x - run_start), _style(top[i : i + 3], bottom[i : i + 3])))
            run_start = x
        lines.append(line)
    _LINES[key] = (image, lines)
    while len(_LINES) > 512:
        _LINES.popitem(last=False)
    return lines


_STYLES: dict[bytes, Style] = {}


def _style(top: bytes, bottom: bytes) -> Style:
    key = top + bottom
    style = _STYLES.get(key)
    if style is None:
        style = Style(color=Color.from_rgb(*top), bgcolor=Color.from_rgb(*bottom))
        if len(_STYLES) < 65536:
            _STYLES[key] = style
    return style


def image_class(protocol: str = "auto") -> type[Any]:
    """The textual-image widget class for `protocol`; call before `App.run()`."""
    if protocol not in PROTOCOLS:
        raise ValueError(f"image protocol must be one of {', '.join(PROTOCOLS)}")
    from textual_image import widget as tiw  # importing runs the terminal detection
    from textual_image.renderable import HalfcellImage
    from textual_image.renderable import Image as Detected
    from textual_image.widget._base import Image as BaseImage

    class HalfcellFrame(BaseImage, Renderable=FastHalfcell):  # type: ignore[misc]
        """Half-block cells, run-merged."""

    if protocol == "auto":
        return HalfcellFrame if Detected is HalfcellImage else tiw.Image
    chosen: type[Any] = {
        "kitty": tiw.TGPImage,
        "sixel": tiw.SixelImage,
        "halfcell": HalfcellFrame,
        "unicode": tiw.UnicodeImage,
    }[protocol]
    return chosen
