"""The flags that make goal primitives end at their goal (`core.store.option_ends`): set when a
primitive is trained (its own rule), or for every goal primitive of a demonstration's menu."""

import argparse

from core.cli.output import bounded, decimal, integer
from core.common.errors import PrimerError
from core.store.option_ends import (
    DEFAULT_HOLD,
    DEFAULT_MAX_STEPS,
    DEFAULT_PROB,
    HOLD_STEPS,
    OPTION_STEPS,
    GoalEnd,
)

END_FLAGS = ("ends_at_goal", "end_prob", "end_hold", "end_max")


def add_end_flags(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument(
        "--ends-at-goal",
        action="store_true",
        help=f"{what} ends when its goal's discriminator holds (--end-prob, --end-hold) or after"
        " --end-max steps, not after a fixed number",
    )
    p.add_argument(
        "--end-prob",
        type=decimal,
        metavar="P",
        help=f"probability the goal holds at (default {DEFAULT_PROB})",
    )
    bounded(
        p.add_argument(
            "--end-hold",
            type=integer,
            metavar="K",
            help=f"steps in a row it must hold (default {DEFAULT_HOLD})",
        ),
        HOLD_STEPS,
    )
    bounded(
        p.add_argument(
            "--end-max",
            type=integer,
            metavar="N",
            help=f"steps after which it ends without its goal (default {DEFAULT_MAX_STEPS})",
        ),
        OPTION_STEPS,
    )


def given_end_flags(args: argparse.Namespace) -> list[str]:
    return [f"--{k.replace('_', '-')}" for k in END_FLAGS if getattr(args, k) not in (None, False)]


def goal_end(args: argparse.Namespace) -> GoalEnd | None:
    """The rule the flags give (None without --ends-at-goal; its settings alone are refused)."""
    if not args.ends_at_goal:
        ending = given_end_flags(args)
        if ending:
            verb = "sets" if len(ending) == 1 else "set"
            raise PrimerError(
                f"{', '.join(ending)} {verb} how a primitive ends at its goal: add --ends-at-goal"
            )
        return None
    given = {"prob": args.end_prob, "hold": args.end_hold, "max_steps": args.end_max}
    return GoalEnd(**{k: v for k, v in given.items() if v is not None})
