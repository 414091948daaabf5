"""LunarLander-specific facts used by every report (DESIGN.md's definitions)."""

from typing import Any

PAD_HALF_WIDTH = 0.2


def is_lunar_lander(env_id: str) -> bool:
    return env_id.startswith("LunarLander")


def landed(env: Any, terminated: bool, obs: Any) -> bool:
    """Landing success: terminated at rest, not crashed, between the flags (|x| <= 0.2)."""
    base = env.unwrapped
    if not terminated or not hasattr(base, "lander"):
        return False
    return bool(not base.lander.awake and not base.game_over and abs(float(obs[0])) <= PAD_HALF_WIDTH)
