"""LunarLander-specific facts used by every report (the definitions of docs/method.md)."""

from typing import Any

PAD_HALF_WIDTH = 0.2
ACTION_NAMES = ("noop", "left", "main", "right")
"""The discrete actions: do nothing, fire the left engine, the main engine, the right engine."""


def action_name(env_id: str, action: int) -> str | None:
    """A discrete action's name where the env's kit knows it (LunarLander's four), else None."""
    if is_lunar_lander(env_id) and 0 <= action < len(ACTION_NAMES):
        return ACTION_NAMES[action]
    return None


def is_lunar_lander(env_id: str) -> bool:
    return env_id.startswith("LunarLander")


def landed(env: Any, terminated: bool, obs: Any) -> bool:
    """Landing success: terminated at rest, not crashed, between the flags (|x| <= 0.2)."""
    base = env.unwrapped
    if not terminated or not hasattr(base, "lander"):
        return False
    return bool(not base.lander.awake and not base.game_over and abs(float(obs[0])) <= PAD_HALF_WIDTH)


# The env's own geometry (gymnasium's lunar_lander): its frame is 600x400 pixels at 30 per unit.
_SCALE, _VIEW_W, _VIEW_H, _LEG_DOWN = 30.0, 600, 400, 18


def lander_pixel(obs: Any) -> tuple[float, float]:
    """Where the lander is in the env's rendered frame (x from the left, y from the top), from
    the observation's normalised position."""
    half_w, half_h = _VIEW_W / _SCALE / 2, _VIEW_H / _SCALE / 2
    x = float(obs[0]) * half_w + half_w
    y = float(obs[1]) * half_h + _VIEW_H / _SCALE / 4 + _LEG_DOWN / _SCALE
    return x * _SCALE, _VIEW_H - y * _SCALE
