"""LunarLander's kit: landing success, thumbnails drawn from its bodies, the engines' names,
Gymnasium's heuristic controller, and where the lander is in a frame.

`LunarThumbnailer`: a demonstration decision shows 4 previews of 20 steps, 80 frames.
LunarLander's own `render()` costs about 4 ms a frame here, over half of it copying the
600x400 surface, and its render mode also slows stepping 3x (flame particles). The
thumbnailer draws the same scene from the env's Box2D bodies at thumbnail size with PIL
(the terrain once per episode), and the engines that fire from the action taken, in well
under a millisecond.
"""

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from PIL import Image, ImageDraw

from .base import Controller, GenericKit

if TYPE_CHECKING:
    from core.envs.kits.study import Study

PAD_HALF_WIDTH = 0.2
ACTION_NAMES = ("noop", "left", "main", "right")
"""The discrete actions: do nothing, fire the left engine, the main engine, the right engine."""

# The env's own geometry (gymnasium's lunar_lander): its frame is 600x400 pixels at 30 per unit.
_SCALE, _VIEW_W, _VIEW_H, _LEG_DOWN = 30.0, 600, 400, 18
_LANDER = (128, 102, 230)
_FLAG = (204, 204, 0)
_FLAME = (255, 140, 40)


def landed(env: Any, terminated: bool, obs: Any) -> bool:
    """Landing success: terminated at rest, not crashed, between the flags (|x| <= 0.2)."""
    base = env.unwrapped
    if not terminated or not hasattr(base, "lander"):
        return False
    return bool(not base.lander.awake and not base.game_over and abs(float(obs[0])) <= PAD_HALF_WIDTH)


def lander_pixel(obs: Any) -> tuple[float, float]:
    """Where the lander is in the env's rendered frame (x from the left, y from the top), from
    the observation's normalised position."""
    half_w, half_h = _VIEW_W / _SCALE / 2, _VIEW_H / _SCALE / 2
    x = float(obs[0]) * half_w + half_w
    y = float(obs[1]) * half_h + _VIEW_H / _SCALE / 4 + _LEG_DOWN / _SCALE
    return x * _SCALE, _VIEW_H - y * _SCALE


def heuristic(env: Any, obs: np.ndarray) -> Any:
    """Gymnasium's own controller (about 0.8 landing success), for discrete or continuous."""
    from gymnasium.envs.box2d.lunar_lander import heuristic as gym_heuristic

    a = gym_heuristic(env.unwrapped, obs)  # type: ignore[no-untyped-call]
    return np.asarray(a, dtype=np.float32) if getattr(env.unwrapped, "continuous", False) else int(a)


def engines(action: Any) -> int:
    """The discrete action that fires the same engines as `action` (a continuous one fires the
    main engine above 0 and a side engine beyond 0.5 either way)."""
    a = np.asarray(action)
    if a.ndim == 0:
        return int(a)
    main, side = float(a[0]), float(a[1]) if len(a) > 1 else 0.0
    if main > 0:
        return 2
    return 1 if side < -0.5 else 3 if side > 0.5 else 0


class LunarThumbnailer:
    """LunarLander drawn from its bodies; the engine flames come from the action."""

    needs_render_mode = False

    def __init__(self, width: int) -> None:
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
            self._flames(d, base.lander, engines(action))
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


class LunarLanderKit(GenericKit):
    name = "lunarlander"
    success_name = "landing"
    success_past = "landed"
    task_name = "land"
    prefixes = ("LunarLander",)

    def success(
        self, env: Any, obs: Any, reward: float, terminated: bool, info: dict[str, Any]
    ) -> bool | None:
        return landed(env, terminated, obs)

    def thumbnailer(self, width: int) -> LunarThumbnailer:
        return LunarThumbnailer(width)

    def focus(self, obs: Any) -> tuple[float, float] | None:
        return lander_pixel(obs)

    def in_view(self, obs: Any) -> bool:
        x, y = lander_pixel(obs)
        return 0 <= x <= _VIEW_W and 0 <= y <= _VIEW_H

    def action_name(self, action: int) -> str | None:
        return ACTION_NAMES[action] if 0 <= action < len(ACTION_NAMES) else None

    def controllers(self) -> dict[str, Controller]:
        return {"lunarlander-heuristic": heuristic}

    def case_study(self) -> "Study":
        """The paper's: `stable` and `off` labelled on random episodes, `stabilize` and `drop`
        trained on them; `left` and `right` labelled on episodes of `stabilize`; eight scripted
        demonstrations with the four; `land` from them. Each goal's settings come from its
        preset: what its discriminator ignores ("fly left" and "level, slow, in the air" are the
        same at any x and height: docs/primitives.md L6, S2, D1) and the absorbing end of the
        sideways goals, whose episodes end by flying off the side."""
        from core.envs.kits.study import Stage, Study

        return Study(
            name="lunarlander",
            env_id="LunarLander-v3",
            presets="lunarlander",
            stages=(Stage(("stable", "off")), Stage(("left", "right"), on="stabilize")),
            primitives={"stabilize": "stable", "left": "left", "right": "right", "drop": "off"},
            plan="lunarlander:land",
            task="land",
            about="the paper's case study: stabilize, fly left, fly right, drop, then land",
            # Random episodes are `stable` only at the spawn point, and only suggestions find the
            # close calls that teach its discriminator "slow" rather than "high up" (the kept
            # stabilize held 0.899 and 0.930 on two label draws, against 0.742 and 0.629 with
            # random frames: docs/primitives.md S6).
            settings={"suggested": ("stable",)},
        )

    def skip_render(self, env: Any) -> None:
        """The flame particles age only inside `render()`; a replay that renders just its
        last step would otherwise draw every particle of the flight at full brightness."""
        base = env.unwrapped
        particles = getattr(base, "particles", None)
        if particles is None or not hasattr(base, "_clean_particles"):
            return
        for p in particles:
            p.ttl -= 0.15
        base._clean_particles(False)


KIT = LunarLanderKit
