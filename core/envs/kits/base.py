"""The kit protocol: everything Primer may know about one env, each part optional.

Generic code asks an env's kit instead of testing env ids, so supporting a new
env is writing a kit, never editing core. `GenericKit` is what an env without
a kit of its own gets, and the base a kit overrides parts of.
"""

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

if TYPE_CHECKING:
    from core.envs.kits.study import Study


class Thumbnailer(Protocol):
    """Draws the current state of an env (after `action`, or at a reset when None)."""

    needs_render_mode: bool

    def draw(self, env: Any, action: Any) -> np.ndarray: ...


Controller = Callable[[Any, np.ndarray], Any]
"""A scripted controller: (env, observation) -> the action it takes."""

Measure = Callable[[np.ndarray], np.ndarray]
"""A quantity of observations: rows of observations -> one number a row."""


class EnvKit(Protocol):
    """What Primer knows about the envs whose ids a kit `handles`."""

    name: str
    """Short name (`lunarlander`); also the default preset file and case study."""
    success_name: str
    """What a success is called in reports ("landing"); "success" when nothing better."""
    success_past: str
    """An episode that succeeded "landed"; "succeeded" when nothing better."""
    task_name: str
    """The default name of the reward model and the primitive trained on it ("land")."""

    def handles(self, env_id: str) -> bool: ...

    def prepare(self) -> None:
        """Make the kit's env ids known to Gymnasium (import the package that registers them);
        a clear `PrimerError` when that package is missing."""
        ...

    def wrap(self, env: Any) -> Any:
        """The env as Primer uses it: observations made a flat vector where they are not."""
        ...

    def success(
        self, env: Any, obs: Any, reward: float, terminated: bool, info: dict[str, Any]
    ) -> bool | None:
        """Whether an episode that just ended (this was its last step) succeeded; None when
        the kit cannot tell (then reports have no success rate)."""
        ...

    def thumbnailer(self, width: int) -> Thumbnailer | None:
        """A fast drawer of small pictures, or None for the env's own renderer, scaled."""
        ...

    def focus(self, obs: Any) -> tuple[float, float] | None:
        """Where in the env's full frame the interesting part is (pixels from the top left),
        so thumbnails can zoom in; None shows the whole frame."""
        ...

    def in_view(self, obs: Any) -> bool:
        """Whether the env's frame shows what a person judges (a lander above the sky does not):
        clips that never show it are not offered to a person to judge."""
        ...

    def action_name(self, action: int) -> str | None:
        """A discrete action's name for people ("main"), or None."""
        ...

    def controllers(self) -> dict[str, Controller]:
        """Scripted controllers by name, for the scripted demonstrator's look-ahead."""
        ...

    def task_ppo(self) -> dict[str, Any]:
        """PPO settings of a primitive trained on a learned reward (changes to `PPOConfig`)."""
        ...

    def discriminator_fit(self) -> dict[str, Any]:
        """Settings of a goal discriminator's fit for this env (changes to
        `DiscriminatorConfig`: `patience`, `max_epochs`, ...). Optional: a kit without it takes
        the method's own."""
        ...

    def measures(self) -> dict[str, Measure]:
        """Named quantities of observations a preset's clause may test (`{"measure": NAME,
        "le": 1}`): for goals a person sees at a glance but no one component says, such as
        "next to the key" on a grid. Optional: a kit without it gives none."""
        ...

    def case_study(self) -> "Study | None":
        """The kit's case study (`primer casestudy NAME`), or None. A kit with several also
        gives `case_studies()`, a tuple of them (MiniGrid's: DoorKey on two grids)."""
        ...

    def skip_render(self, env: Any) -> None:
        """Do what a render would do to the env's state without drawing (a replay that draws
        only its last frame then looks exactly like playback)."""
        ...


class GenericKit:
    """Any env: success from Gymnasium's `info["is_success"]` where the env sets it, its own
    renderer for pictures, no controllers, the method's own PPO settings."""

    name = "generic"
    success_name = "success"

    def check_settings(self, settings: dict[str, Any]) -> None:
        """Refuse, before the env is made, settings that would make it too large to make (a
        `PrimerError` saying why); any other settings are the env's own to judge."""
        return None

    success_past = "succeeded"
    task_name = "task"
    prefixes: tuple[str, ...] = ()
    """The env ids a kit handles, by how they start; none: every env (the generic kit's)."""

    def handles(self, env_id: str) -> bool:
        return not self.prefixes or env_id.startswith(self.prefixes)

    def prepare(self) -> None:
        return None

    def wrap(self, env: Any) -> Any:
        return env

    def success(
        self, env: Any, obs: Any, reward: float, terminated: bool, info: dict[str, Any]
    ) -> bool | None:
        if "is_success" in info:
            return bool(info["is_success"])
        return None

    def thumbnailer(self, width: int) -> Thumbnailer | None:
        return None

    def focus(self, obs: Any) -> tuple[float, float] | None:
        return None

    def in_view(self, obs: Any) -> bool:
        return True

    def action_name(self, action: int) -> str | None:
        return None

    def controllers(self) -> dict[str, Controller]:
        return {}

    def measures(self) -> dict[str, Measure]:
        return {}

    def discriminator_fit(self) -> dict[str, Any]:
        return {}

    def task_ppo(self) -> dict[str, Any]:
        # A whole task wants longer rollouts than a goal primitive (rl-zoo's 1024), and an
        # episode's end valued as its last state held (so living longer is not paid for).
        return {"n_steps": 1024, "absorbing": True, "demo_starts": 0.5}

    def case_study(self) -> "Study | None":
        return None

    def skip_render(self, env: Any) -> None:
        return None
