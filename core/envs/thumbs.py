"""Small pictures of an env's state, for previews that animate many frames at once.

A demonstration decision shows 4 previews of 20 steps: 80 frames. An env's kit may
draw them fast from the env's state (`EnvKit.thumbnailer`); every other env falls
back to its own `render()`, scaled down.
"""

from typing import Any

import numpy as np
from PIL import Image

from core.envs.kits import kit_for
from core.envs.kits.base import Thumbnailer

THUMB_WIDTH = 240
"""Width of preview pictures (2/5 of a 600-pixel-wide frame)."""


class RenderThumbnailer:
    """Any env: its own `render()` (needs a render mode), scaled to thumbnail width."""

    needs_render_mode = True

    def __init__(self, width: int = THUMB_WIDTH) -> None:
        self.width = width

    def draw(self, env: Any, action: Any) -> np.ndarray:
        frame = Image.fromarray(np.asarray(env.render()))
        h = max(1, round(frame.height * self.width / frame.width))
        return np.asarray(frame.resize((self.width, h), Image.Resampling.BOX))


def thumbnailer_for(env_id: str, width: int = THUMB_WIDTH) -> Thumbnailer:
    """The env kit's own thumbnailer, else the env's renderer scaled."""
    return kit_for(env_id).thumbnailer(width) or RenderThumbnailer(width)
