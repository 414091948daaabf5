"""Ask for a new goal primitive's name, PPO steps, candidates, seed, how episode ends are valued,
and whether it ends at its goal when it runs as an option.

The dialog checks what it was given before it closes (a name in use, steps below 1)
and stays open with the error, so nothing typed is lost and no job fails later. Its defaults
are the job's own (`goal_primitive_spec`) with the env's case study's primitive budget and a
seed no primitive of the goal used; it answers with the job's spec, those fields changed by name.
"""

from dataclasses import replace

from textual import on
from textual.app import ComposeResult
from textual.containers import Vertical
from textual.widgets import Checkbox, Input, Label, Static

from core.common.errors import PrimerError
from core.common.numbers import decimal_number
from core.common.numbers import whole_number as core_whole_number
from core.common.text import quoted
from core.jobs.kinds.goal_primitive import GoalPrimitiveSpec, goal_primitive_spec
from core.jobs.registry import check_free_name, free_name
from core.learn.ppo import CANDIDATES, PPO_STEPS
from core.learn.primitives import next_ppo_seed
from core.store.goal_settings import parse_gamma
from core.store.goals import get_goal
from core.store.option_ends import DEFAULT_HOLD, DEFAULT_MAX_STEPS, DEFAULT_PROB, GoalEnd
from core.store.workspace import Workspace
from core.study.casestudy import env_study_config
from tui.markup import lit
from tui.screens.checked_dialog import CheckedDialog
from tui.widgets.check import Check
from tui.widgets.fields import field, whole_number

RULE_TEXT = f"{DEFAULT_PROB:g}, {DEFAULT_HOLD}, {DEFAULT_MAX_STEPS}"


def parse_rule(text: str) -> GoalEnd:
    """`0.9, 3, 200` (probability, steps held, longest run) as an option's end."""
    parts = text.replace(",", " ").split()
    if len(parts) != 3:
        raise PrimerError(
            f"the option's end takes three numbers: a probability, steps in a row and a longest run,"
            f" e.g. {RULE_TEXT}; not {quoted(text, 40)}"
        )
    try:
        prob = decimal_number(parts[0])
    except ValueError:
        said = quoted(parts[0], 40)
        raise PrimerError(f"the option's end: its probability is a number, not {said}") from None
    counts = []
    for what, part in (("steps in a row", parts[1]), ("longest run", parts[2])):
        try:
            counts.append(core_whole_number(part))
        except ValueError:
            said = quoted(part, 40)
            raise PrimerError(f"the option's end: its {what} is a whole number, not {said}") from None
    return GoalEnd(prob, counts[0], counts[1])


class TrainPrimitiveModal(CheckedDialog[GoalPrimitiveSpec]):
    def __init__(self, ws: Workspace, goal: str) -> None:
        super().__init__()
        self.ws, self.goal = ws, goal
        spec = goal_primitive_spec(ws, free_name(ws, goal), goal, env_study_config(ws.env_id).primitive_steps)
        self.default = replace(spec, ppo=replace(spec.ppo, seed=next_ppo_seed(ws, goal)))

    def compose(self) -> ComposeResult:
        d = self.default
        with Vertical(id="train-modal"):
            yield Label(f"Train a primitive on goal [b]{lit(self.goal)}[/b]  (enter: start · esc: cancel)")
            yield Label("name")
            yield field(value=d.primitive, placeholder="primitive name", id="prim-name", compact=True)
            yield Label("PPO env steps (per candidate)")
            yield field(
                value=str(d.steps), placeholder="PPO env steps", id="prim-steps", type="integer", compact=True
            )
            yield Label("candidate seeds (K): the one its own discriminator scores best is kept")
            yield field(
                value=str(d.candidates),
                placeholder="candidates",
                id="prim-candidates",
                type="integer",
                compact=True,
            )
            yield Label("PPO seed of the first candidate (the rest take the next ones): a new one")
            yield field(
                value=str(d.ppo.seed), placeholder="seed", id="prim-seed", type="integer", compact=True
            )
            yield Label("how an episode's end is valued (from the goal's settings)")
            yield Check(
                "absorbing end: an ended episode stays in its last state",
                value=get_goal(self.ws, self.goal).absorbing_end,
                id="prim-absorbing",
            )
            yield Label("PPO discount gamma (from the goal's settings)")
            yield field(value=f"{d.ppo.gamma:g}", placeholder="0.999", id="prim-gamma", compact=True)
            yield Label("as an option: probability the goal holds at, steps in a row, longest run")
            yield Check("ends at its goal, not after a fixed segment", value=False, id="prim-ends")
            yield field(
                value=RULE_TEXT, placeholder="0.9, 3, 200", id="prim-end-rule", compact=True, disabled=True
            )
            yield Label("start where this option ends (a curriculum; empty: the env's start)")
            yield field(value="", placeholder="the env's start", id="prim-after", compact=True)
            yield Static(id="train-error")

    def answer(self) -> GoalPrimitiveSpec:
        """What was typed, checked; PrimerError says what is wrong."""
        name = self.query_one("#prim-name", Input).value.strip()
        steps = whole_number(self.query_one("#prim-steps", Input).value, "PPO steps")
        candidates = whole_number(self.query_one("#prim-candidates", Input).value, "candidates")
        seed = whole_number(self.query_one("#prim-seed", Input).value, "the seed")
        PPO_STEPS.check("PPO steps", steps)
        CANDIDATES.check("candidates", candidates)  # before the seed, whose range depends on them
        if not 0 <= seed <= 2**32 - candidates:
            raise PrimerError(f"the seed must be from 0 to {2**32 - candidates:,}")
        check_free_name(self.ws, name)
        absorbing = self.query_one("#prim-absorbing", Checkbox).value
        gamma = parse_gamma(self.query_one("#prim-gamma", Input).value, "PPO")
        ppo = replace(self.default.ppo, seed=seed, absorbing=absorbing, gamma=gamma)
        ends = None
        if self.query_one("#prim-ends", Checkbox).value:
            ends = parse_rule(self.query_one("#prim-end-rule", Input).value)
        after = self.query_one("#prim-after", Input).value.strip() or None
        spec = replace(
            self.default, primitive=name, steps=steps, candidates=candidates, ppo=ppo, ends=ends, after=after
        )
        spec.check_inputs(self.ws)  # the primitive it starts after ends at its goal: said here
        return spec

    def on_mount(self) -> None:
        # A watcher, not the Changed message: it runs as the box is ticked, so a Tab typed right
        # after the tick (in the same read) already finds the rule field enabled.
        self.watch(self.query_one("#prim-ends", Checkbox), "value", self._ends_ticked, init=False)
        # Taller than 24 rows, the dialog scrolls: it opens at its top, its title in view.
        self.call_after_refresh(self.query_one("#train-modal").scroll_home, animate=False)

    def _ends_ticked(self, ticked: bool) -> None:
        """The rule is typed only for a primitive that ends at its goal: unticked, it is not
        taken, so it cannot be edited either (an edit would be thrown away unsaid)."""
        self.query_one("#prim-end-rule", Input).disabled = not ticked

    @on(Input.Submitted)
    def submitted(self) -> None:
        self.finish()
