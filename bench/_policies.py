"""Scripted controllers for benchmarks that need long LunarLander episodes."""

from typing import Any

import numpy as np


class HoverPolicy:
    """Holds the lander level at mid height, so episodes run to the 1000-step limit.

    A proportional controller in the style of Gymnasium's `heuristic`, with the
    hover target fixed instead of descending to the pad.
    """

    name = "hover"

    def __init__(self, altitude: float = 0.8) -> None:
        self.altitude = altitude

    def reset(self, seed: int) -> None:
        pass

    def act(self, s: np.ndarray) -> Any:
        angle_targ = float(np.clip(s[0] * 0.5 + s[2] * 1.0, -0.4, 0.4))
        angle_todo = (angle_targ - s[4]) * 0.5 - s[5] * 1.0
        hover_todo = (self.altitude - s[1]) * 0.5 - s[3] * 0.5
        if hover_todo > abs(angle_todo) and hover_todo > 0.05:
            return 2
        if angle_todo < -0.05:
            return 3
        if angle_todo > 0.05:
            return 1
        return 0
