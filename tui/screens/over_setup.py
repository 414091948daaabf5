"""Ask for a policy over primitives: its name, its menu, what pays it (the goal under the cursor's
discriminator, or the latest reward model), PPO decisions and the segment a primitive that does
not end at its goal runs for.

As the other training dialogs, it checks what it was given before it closes (a name in use, a
menu primitive that is not there or a policy over primitives nested too deep, numbers out of range)
and stays open with the error; it answers with the job's spec (`over_primitive_spec`), the
fields typed here changed by name.
"""

from dataclasses import replace

from textual import on
from textual.app import ComposeResult
from textual.containers import Vertical
from textual.widgets import Checkbox, Input, Label, Static

from core.common.errors import PrimerError
from core.common.lists import comma_list
from core.jobs.kinds.over_primitive import DEFAULT_DECISIONS, OverPrimitiveSpec, over_primitive_spec
from core.jobs.registry import check_free_name, free_name
from core.learn.over_policy import check_menu
from core.learn.primitives import list_primitives
from core.learn.reward_model import list_reward_models
from core.store.demonstrations import MAX_MENU, SEGMENT_STEPS
from core.store.workspace import Workspace
from tui.markup import lit
from tui.screens.checked_dialog import CheckedDialog
from tui.widgets.check import Check
from tui.widgets.fields import field, whole_number


def acting_primitives(ws: Workspace) -> list[str]:
    """The menu offered first: the primitives that act in the env, oldest first (a policy over
    primitives may be typed in too, for the next level)."""
    return [p.name for p in list_primitives(ws, []) if p.kind != "over"]


class OverPrimitiveModal(CheckedDialog[OverPrimitiveSpec]):
    def __init__(self, ws: Workspace, goal: str | None, goal_pays: bool) -> None:
        """`goal`: the goal under the Goals screen's cursor; `goal_pays`: it has a discriminator."""
        super().__init__()
        self.ws, self.goal, self.goal_pays = ws, goal, goal_pays
        models = list_reward_models(ws)
        self.reward = models[-1].name if models else None

    def compose(self) -> ComposeResult:
        menu = ",".join(acting_primitives(self.ws)[:MAX_MENU])
        with Vertical(id="train-modal"):
            yield Label(
                "Train a policy over primitives: each action runs one to its end"
                "  (enter: start · esc: cancel)"
            )
            yield Label("name")
            yield field(
                free_name(self.ws, "over"), placeholder="primitive name", id="over-name", compact=True
            )
            yield Label(f"menu: up to {MAX_MENU} primitives, comma-separated, in the order of its actions")
            yield field(menu, placeholder="stabilize,left,right", id="over-menu", compact=True)
            yield Label(self._paid_text())
            yield Check(
                "paid by the latest reward model",
                value=not self.goal_pays and self.reward is not None,
                id="over-by-reward",
                disabled=self.reward is None,
            )
            yield Label("PPO decisions (each runs a primitive to its end)")
            yield field(str(DEFAULT_DECISIONS), id="over-steps", type="integer", compact=True)
            yield Label(
                "steps a primitive that does not end at its goal runs"
                f" ({SEGMENT_STEPS.lo}-{SEGMENT_STEPS.hi:,})"
            )
            yield field("20", id="over-segment", type="integer", compact=True)
            yield Static(id="train-error")

    def _paid_text(self) -> str:
        goal = f"the goal {lit(self.goal)}'s discriminator" if self.goal and self.goal_pays else None
        reward = f"the reward model {lit(self.reward)}" if self.reward else None
        if goal and reward:
            return f"paid by {goal}, or, ticked, by {reward}"
        if goal:
            return f"paid by {goal} (no reward model yet)"
        if reward:
            return f"paid by {reward} ({self._no_goal()})"
        return f"nothing can pay it yet: {self._no_goal()}, and no reward model (W)"

    def _no_goal(self) -> str:
        if self.goal is None:
            return "no goal picked"
        return f"the goal {lit(self.goal)} has no discriminator yet (d)"

    def answer(self) -> OverPrimitiveSpec:
        """What was typed, checked; PrimerError says what is wrong (the dialog stays open)."""
        name = self.query_one("#over-name", Input).value.strip()
        menu = comma_list(self.query_one("#over-menu", Input).value, "the menu")
        steps = whole_number(self.query_one("#over-steps", Input).value, "decisions")
        segment = whole_number(self.query_one("#over-segment", Input).value, "the segment")
        check_free_name(self.ws, name)
        check_menu(self.ws, menu)
        if self.query_one("#over-by-reward", Checkbox).value:
            if self.reward is None:
                raise PrimerError("no reward model yet: demonstrate (D), then W")
            reward, reward_name = "reward", self.reward
        elif self.goal is None or not self.goal_pays:
            why = (
                "no goal picked"
                if self.goal is None
                else f"the goal {self.goal!r} has no discriminator yet: press d"
            )
            raise PrimerError(f"{why}; or tick the reward model" if self.reward else why)
        else:
            reward, reward_name = "goal", self.goal
        return replace(over_primitive_spec(self.ws, name, menu, reward, reward_name, steps), segment=segment)

    @on(Input.Submitted)
    def submitted(self) -> None:
        self.finish()
