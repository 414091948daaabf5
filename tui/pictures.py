"""Sizes and pace of the pictures every screen shows, in one place."""

from typing import Any

import numpy as np
from PIL import Image

from tui.images import HalfcellImage

MAIN_SIZE = (480, 320)
"""A frame looked at on its own (the label and episode screens' main view), in pixels."""
THUMB_SIZE = (120, 80)
"""A frame of a filmstrip."""

PREVIEW_FPS = 12.5
"""Frames a second of preview clips (demonstration menus, judged pairs)."""
HOLD_TICKS = 6
"""The last frame of a preview stays this many ticks before it loops."""


def thumb_width(image_cls: type[Any]) -> int:
    """Half-block cells show a picture at a few dozen pixels; real image protocols get more."""
    return 120 if image_cls is HalfcellImage else 240


class Clip:
    """A preview's frames as pictures, each made when first shown: making all of them when the
    previews arrive held the interpreter for 3-9 ms of every decision (measured), and a clip is
    watched a frame at a time."""

    def __init__(self, frames: np.ndarray) -> None:
        self.frames = frames
        self._made: dict[int, Image.Image] = {}

    def __len__(self) -> int:
        return len(self.frames)

    def __getitem__(self, i: int) -> Image.Image:
        i = range(len(self.frames))[i]  # negative from the end; outside: IndexError
        if i not in self._made:
            self._made[i] = Image.fromarray(self.frames[i])
        return self._made[i]
