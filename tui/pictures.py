"""Sizes and pace of the pictures every screen shows, in one place."""

from typing import Any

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
