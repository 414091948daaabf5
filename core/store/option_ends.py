"""Goal primitives as options that end when their goal is reached.

A primitive runs for a fixed number of steps by default (a demonstration's segment). A goal
primitive may instead end when its goal's discriminator holds: its probability is at least
`prob` at `hold` steps in a row, or after `max_steps` when it does not (or when the episode
ends). This is the options framework's termination, with the learned discriminator as the
termination condition. The rule is stored with the primitive and applies wherever it runs as
an option, in its training too (`core.learn.option_training`).

The probability at step t is the discriminator's of what step t led to: the observation after
it for an `obs` goal, the observation and the action taken at it for an `obs+action` goal.
"""

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from core.common.errors import Bound, PrimerError
from core.common.typed_json import dump, load

OPTION_STEPS = Bound(1, 10_000, "an option's preview is watched; 10,000 steps are minutes of it")
"""The longest an option may run before it ends without its goal."""
HOLD_STEPS = Bound(1, 1_000, "held that long, a goal is reached; more is a fixed length in all but name")

DEFAULT_PROB = 0.9
DEFAULT_HOLD = 3
"""Three steps in a row: one confident step can be the discriminator's noise at the goal's edge."""
DEFAULT_MAX_STEPS = 200
"""The hold rate's window ends at step 200 (docs/method.md): a goal not reached by then is not
reached the way the primitive was judged."""


@dataclass(frozen=True)
class GoalEnd:
    """When a goal primitive run as an option ends: its goal holds (probability at least `prob`
    at `hold` steps in a row), or `max_steps` have run."""

    prob: float = DEFAULT_PROB
    hold: int = DEFAULT_HOLD
    max_steps: int = DEFAULT_MAX_STEPS

    def __post_init__(self) -> None:
        if isinstance(self.prob, bool) or not isinstance(self.prob, int | float) or not 0.5 <= self.prob < 1:
            raise PrimerError(
                f"an option's end probability must be from 0.5 (the goal more likely than not) to"
                f" below 1 (a calibrated discriminator is never certain), not {self.prob!r}"
            )
        HOLD_STEPS.check("the steps a goal must hold to end an option", self.hold)
        OPTION_STEPS.check("an option's longest run", self.max_steps)
        if self.hold > self.max_steps:
            raise PrimerError(
                f"an option that must hold its goal {self.hold} steps cannot end at it within"
                f" {self.max_steps} steps"
            )

    def text(self) -> str:
        """`at goal (P ≥ 0.9 × 3) ≤ 200`: the rule in a table's few words."""
        return f"at goal (P ≥ {self.prob:g} × {self.hold}) ≤ {self.max_steps}"

    def to_json(self) -> dict[str, Any]:
        return {"prob": dump(self.prob), "hold": self.hold, "max_steps": self.max_steps}

    @classmethod
    def from_json(cls, raw: Any) -> "GoalEnd":
        """A stored rule gives all of it: one with a field left out was not written by Primer,
        and a default filled in would change when the option ends, unsaid."""
        if isinstance(raw, dict) and (missing := sorted({"prob", "hold", "max_steps"} - set(raw))):
            raise PrimerError(f"an option's end lacks {', '.join(missing)}")
        return load(cls, raw, "an option's end")


def option_end(end: GoalEnd, probs: np.ndarray) -> tuple[int, bool]:
    """(steps the option runs, whether it ended at its goal) given the probability after each
    step it could take (`probs[t - 1]` after step t; fewer than `end.max_steps` when the
    episode ends first): `EndWatch` over them, so an evaluation ends a run as a preview does."""
    watch = EndWatch(end)
    for p in np.asarray(probs, dtype=np.float64):
        if watch.step(float(p)):
            break
    return watch.steps, watch.at_goal


class EndWatch:
    """`option_end` one step at a time, for an option that is running: `step(p)` after each
    step, True once the option ends (at its goal or at its cap)."""

    def __init__(self, end: GoalEnd) -> None:
        self.end = end
        self.steps = 0
        self.run = 0
        self.at_goal = False

    def step(self, prob: float) -> bool:
        self.steps += 1
        self.run = self.run + 1 if prob >= self.end.prob else 0
        self.at_goal = self.run >= self.end.hold
        return self.at_goal or self.steps >= self.end.max_steps


class EndsAtGoal(Protocol):
    """A menu item that ends at its goal (`core.learn.goal_options.Option`): its rule, and its
    goal's probability at what a step led to."""

    end: GoalEnd

    def prob(self, before: np.ndarray, action: Any, after: np.ndarray) -> float: ...


class RunEnd:
    """When one run of a menu item ends: an option when its goal holds or at its cap, any other
    item after `length` steps (the episode's own end is the caller's). One rule for the previews,
    the env of a policy over primitives and that policy acting, so the three end a run alike."""

    def __init__(self, option: EndsAtGoal | None, length: int) -> None:
        self.option = option
        self.watch = EndWatch(option.end) if option else None
        self.cap = option.end.max_steps if option else length
        self.steps = 0

    @property
    def at_goal(self) -> bool | None:
        """Whether the run ended at its goal so far (None: an item of fixed length)."""
        return self.watch.at_goal if self.watch else None

    def step(self, before: np.ndarray, action: Any, after: np.ndarray) -> bool:
        """After a step of the run: True once the run is over."""
        self.steps += 1
        if self.option is None or self.watch is None:
            return self.steps >= self.cap
        return self.watch.step(self.option.prob(before, action, after))


def run_seed(seed: int, decision: int) -> int:
    """The sampling seed of a run: of the episode's reset seed and the run's place in it."""
    return int(np.random.SeedSequence([seed, decision]).generate_state(1)[0])
