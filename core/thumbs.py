"""Small pictures of an env's state, for previews that animate many frames at once.

A demonstration decision shows 4 previews of 20 steps: 80 frames. LunarLander's
own `render()` costs about 4 ms a frame here, over half of it copying the
600x400 surface, and its render mode also slows stepping 3x (flame particles).
`LunarThumbnailer` draws the same scene from the env's Box2D bodies at
thumbnail size with PIL (the terrain once per episode), and the engines that
fire from the action taken, in well under a millisecond. Other envs fall back
to their own `render()`, scaled down.
"""

import math
from typing import Any, Protocol

import numpy as np
from PIL import Image, ImageDraw

from core.lunar import is_lunar_lander

THUMB_WIDTH = 240
"""Width of preview pictures (LunarLander's are 240x160, 2/5 of its own frames)."""

_SCALE = 30.0  # LunarLander's world-to-pixel scale
_VIEW_W, _VIEW_H = 600, 400
_LANDER = (128, 102, 230)
_FLAG = (204, 204, 0)
_FLAME = (255, 140, 40)


class Thumbnailer(Protocol):
    """Draws the current state of an env (after `action`, or at a reset when None)."""

    needs_render_mode: bool

    def draw(self, env: Any, action: Any) -> np.ndarray: ...


class LunarThumbnailer:
    """LunarLander drawn from its bodies; the engine flames come from the action."""

    needs_render_mode = False

    def __init__(self, width: int = THUMB_WIDTH) -> None:
        self.k = width / _VIEW_W
        self.size = (width, round(_VIEW_H * self.k))
        self._background: tuple[Any, Image.Image] | None = None

    def _px(self, x: float, y: float) -> tuple[float, float]:
        return x * _SCALE * self.k, self.size[1] - y * _SCALE * self.k

    def background(self, base: Any) -> Image.Image:
        """Sky, ground and flags: fixed for an episode, so drawn once per terrain."""
        if self._background is not None and self._background[0] is base.moon:
            return self._background[1]
        img = Image.new("RGB", self.size, (255, 255, 255))
        d = ImageDraw.Draw(img)
        for poly in base.sky_polys:
            d.polygon([self._px(x, y) for x, y in poly], fill=(0, 0, 0))
        for x in (base.helipad_x1, base.helipad_x2):
            x0, y0 = self._px(x, base.helipad_y)
            pole = 50 * self.k
            d.line([(x0, y0), (x0, y0 - pole)], fill=(255, 255, 255))
            d.polygon(
                [(x0, y0 - pole), (x0, y0 - pole + 10 * self.k), (x0 + 25 * self.k, y0 - pole + 5 * self.k)],
                fill=_FLAG,
            )
        self._background = (base.moon, img)
        return img

    def draw(self, env: Any, action: Any) -> np.ndarray:
        base = env.unwrapped
        img = self.background(base).copy()
        d = ImageDraw.Draw(img)
        for body in [base.lander, *base.legs]:
            for f in body.fixtures:
                pts = [self._px(*(body.transform * v)) for v in f.shape.vertices]
                d.polygon(pts, fill=_LANDER, outline=(77, 77, 128))
        if action is not None:
            self._flames(d, base.lander, int(action))
        return np.asarray(img)

    def _flames(self, d: ImageDraw.ImageDraw, lander: Any, action: int) -> None:
        a = lander.angle
        up = (-math.sin(a), math.cos(a))
        side = (math.cos(a), math.sin(a))
        cx, cy = lander.position
        s = 1 / _SCALE
        if action == 2:  # main engine: a flame below the body
            base_pt = (cx - up[0] * 10 * s, cy - up[1] * 10 * s)
            tip = (base_pt[0] - up[0] * 14 * s, base_pt[1] - up[1] * 14 * s)
            w = 6 * s
            self._triangle(d, base_pt, tip, side, w)
        elif action in (1, 3):  # a side engine pushes the other way
            sign = -1 if action == 1 else 1
            root = (
                cx + sign * side[0] * 17 * s + up[0] * 4 * s,
                cy + sign * side[1] * 17 * s + up[1] * 4 * s,
            )
            tip = (root[0] + sign * side[0] * 9 * s, root[1] + sign * side[1] * 9 * s)
            self._triangle(d, root, tip, up, 3 * s)

    def _triangle(
        self,
        d: ImageDraw.ImageDraw,
        root: tuple[float, float],
        tip: tuple[float, float],
        across: tuple[float, float],
        half: float,
    ) -> None:
        a = (root[0] + across[0] * half, root[1] + across[1] * half)
        b = (root[0] - across[0] * half, root[1] - across[1] * half)
        d.polygon([self._px(*a), self._px(*b), self._px(*tip)], fill=_FLAME)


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
    return LunarThumbnailer(width) if is_lunar_lander(env_id) else RenderThumbnailer(width)
