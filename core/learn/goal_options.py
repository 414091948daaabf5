"""A goal primitive as an option: its end rule with the discriminator version it was trained
on, which says when a run of it has reached its goal (`core.learn.options`)."""

from typing import Any

import numpy as np

from core.learn.discriminator import Discriminator, load_discriminator
from core.learn.options import GoalEnd
from core.learn.primitive_config import GoalConfig
from core.learn.primitives import get_primitive
from core.store.goals import get_goal
from core.store.workspace import Workspace


class Option:
    """A menu item that ends at its goal: its rule and the discriminator it was trained on."""

    def __init__(self, end: GoalEnd, disc: Discriminator, with_action: bool) -> None:
        self.end, self.disc, self.with_action = end, disc, with_action

    def prob(self, before: np.ndarray, action: Any, after: np.ndarray) -> float:
        """The goal's probability at what a step led to (`core.learn.options`)."""
        if self.with_action:
            return float(self.disc.prob(np.asarray(before)[None], np.asarray(action)[None])[0])
        return float(self.disc.prob(np.asarray(after)[None])[0])


def option_of(ws: Workspace, name: str) -> Option | None:
    """Primitive `name` as an option that ends at its goal, or None (it runs a fixed segment)."""
    config = get_primitive(ws, name).config
    if not isinstance(config, GoalConfig) or config.ends is None:
        return None
    disc = load_discriminator(ws, config.goal, config.discriminator_version)
    return Option(config.ends, disc, get_goal(ws, config.goal).features == "obs+action")
