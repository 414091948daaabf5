"""A curriculum's chain of options: each primitive run from where the one before it ended.

A goal primitive trained `after` another (`core.learn.option_starts`) starts where that one ends
at its goal, and that one may itself have been trained after a third: "reach the goal square"
after "open the door" after "fetch the key". Its chain is that sequence, first to last. Run in
order, each option until it ends at its goal, a chain reaches the states the last one was
trained from; the last one then runs to the episode's end, which is what a stage of the
curriculum labels its next goal on (`ChainPolicy`).
"""

from typing import Any

import numpy as np

from core.common.errors import PrimerError
from core.common.text import quoted
from core.learn.options_env import MenuRun, menu_runs
from core.learn.primitive_config import GoalConfig
from core.learn.primitives import get_primitive
from core.store.option_ends import RunEnd, run_seed
from core.store.workspace import Workspace

MAX_CHAIN = 8
"""Primitives in one chain: a curriculum of more goals than this is not one a person labels."""


def chain_of(ws: Workspace, name: str) -> list[str]:
    """The primitives `name` was trained after, first to last, ending with `name` itself."""
    chain = [name]
    while True:
        try:
            config = get_primitive(ws, chain[0]).config
        except PrimerError as exc:
            if len(chain) == 1:
                raise
            # The name came from the row of the primitive after it, not from the person.
            said = str(exc)
            outside = "" if "doctor" in said else " (changed outside Primer)"
            raise PrimerError(
                f"{chain[1]!r} is stored as trained after {quoted(chain[0], 80)}, and {said}{outside}"
            ) from None
        after = config.after if isinstance(config, GoalConfig) else None
        if after is None:
            return chain
        if after in chain or len(chain) >= MAX_CHAIN:
            raise PrimerError(
                f"{name!r} is trained after a chain of more than {MAX_CHAIN} primitives, or one that"
                f" comes back to itself ({' after '.join([*reversed(chain), after])}): changed outside Primer"
            )
        chain.insert(0, after)


def not_an_option(name: str) -> PrimerError:
    """The refusal of a primitive that runs a fixed N where one must end at its goal."""
    return PrimerError(
        f"{name!r} runs a fixed number of steps: to start where it ends at its goal it must end"
        " there (train it with `--ends-at-goal`)"
    )


def chain_runs(ws: Workspace, names: list[str], last_too: bool = False) -> list[MenuRun]:
    """The primitives of a chain to run, sampling their actions: each before the last one (and
    with `last_too` the last as well) an option that ends at its goal."""
    runs = menu_runs(ws, names)
    for run in runs if last_too else runs[:-1]:
        if run.option is None:
            raise not_an_option(run.name)
    return runs


def chain_name(names: list[str]) -> str:
    """What the episodes a chain records are called: the primitives in order, `a+b`."""
    return "+".join(names)


class ChainPolicy:
    """The primitives of a chain one after another, each until it ends at its goal, the last to
    the episode's end (a `core.store.episodes.Policy`: its episodes are recorded and replayed).
    Each primitive samples with its own generator, seeded from the episode's seed and its place
    in the chain, as a policy over primitives runs its choices."""

    def __init__(self, runs: list[MenuRun]) -> None:
        if not runs:
            raise PrimerError("a chain holds at least one primitive")
        self.runs = runs
        self.name = chain_name([r.name for r in runs])
        self._seed = 0
        self._k = 0
        self._end: RunEnd | None = None
        self._last: tuple[np.ndarray, Any] | None = None

    def reset(self, seed: int) -> None:
        self._seed, self._last = int(seed), None
        self._begin(0)

    def _begin(self, k: int) -> None:
        self._k = k
        run = self.runs[k]
        run.policy.reset(run_seed(self._seed, k))
        last = k == len(self.runs) - 1
        self._end = None if last else RunEnd(run.option, 1)

    def act(self, obs: np.ndarray) -> Any:
        obs = np.asarray(obs)
        if self._last is not None and self._end is not None:
            before, action = self._last
            if self._end.step(before, action, obs):  # the step just taken ended this option
                self._begin(self._k + 1)  # at its goal or at its cap: the next one goes on
        a = self.runs[self._k].policy.act_batch(obs[None])[0]
        self._last = (obs, a)
        return int(a) if np.ndim(a) == 0 else a

    @property
    def stage(self) -> int:
        """Which primitive of the chain is running (0 first)."""
        return self._k
