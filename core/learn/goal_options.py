"""A goal primitive as an option: its end rule with the discriminator version it was trained
on, which says when a run of it has reached its goal (`core.store.option_ends`)."""

from typing import Any

import numpy as np

from core.common.errors import PrimerError
from core.learn.discriminator import Discriminator, load_discriminator
from core.learn.primitive_config import GoalConfig
from core.learn.primitives import get_primitive
from core.store.goals import get_goal
from core.store.option_ends import GoalEnd
from core.store.workspace import Workspace


class Option:
    """A menu item that ends at its goal: its rule and the discriminator it was trained on."""

    def __init__(self, end: GoalEnd, disc: Discriminator, with_action: bool) -> None:
        self.end, self.disc, self.with_action = end, disc, with_action

    def prob(self, before: np.ndarray, action: Any, after: np.ndarray) -> float:
        """The goal's probability at what a step led to (`core.store.option_ends`)."""
        if self.with_action:
            return float(self.disc.prob(np.asarray(before)[None], np.asarray(action)[None])[0])
        return float(self.disc.prob(np.asarray(after)[None])[0])


def option_of(ws: Workspace, name: str) -> Option | None:
    """Primitive `name` as an option that ends at its goal, or None (it runs a fixed segment)."""
    config = get_primitive(ws, name).config
    if not isinstance(config, GoalConfig) or config.ends is None:
        return None
    return option_for(ws, name, config.ends)


def stored_end(ws: Workspace, name: str) -> GoalEnd | None:
    """The rule primitive `name` ends by as an option, as it was trained (None: fixed)."""
    config = get_primitive(ws, name).config
    return config.ends if isinstance(config, GoalConfig) else None


def option_for(ws: Workspace, name: str, end: GoalEnd) -> Option:
    """Goal primitive `name` run as an option by `end`, with the discriminator it was trained on."""
    config = get_primitive(ws, name).config
    if not isinstance(config, GoalConfig):
        raise PrimerError(f"{name!r} is not a goal's primitive: only a goal's primitive ends at its goal")
    disc = load_discriminator(ws, config.goal, config.discriminator_version)
    return Option(end, disc, get_goal(ws, config.goal).features == "obs+action")
