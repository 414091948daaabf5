"""Edit a goal's settings: the observation components it ignores, whose range its discriminator
trusts, its primitive's absorbing end and discount.

The next discriminator, the labelling suggestions and the next primitive trained on
the goal use them; labels are kept. The dialog checks what was typed before it
closes and stays open with the error.
"""

from textual import on
from textual.app import ComposeResult
from textual.containers import Vertical
from textual.widgets import Checkbox, Input, Label, Static

from core.common.lists import index_ranges
from core.store.goal_settings import SUPPORT_OF, parse_gamma
from core.store.goals import (
    Goal,
    default_absorbing,
    get_goal,
    obs_width,
    parse_ignore,
    set_goal_settings,
)
from core.store.workspace import Workspace
from tui.markup import lit
from tui.screens.checked_dialog import CheckedDialog
from tui.widgets.check import Check
from tui.widgets.fields import field


class GoalSettingsModal(CheckedDialog[Goal]):
    """Dismisses with the goal as saved, or None when cancelled."""

    def __init__(self, ws: Workspace, goal: str) -> None:
        super().__init__()
        self.ws, self.goal = ws, get_goal(ws, goal)

    def compose(self) -> ComposeResult:
        g = self.goal
        with Vertical(id="train-modal"):
            yield Label(f"Settings of goal [b]{lit(g.name)}[/b]  (enter: save · esc: cancel)")
            yield Label("observation components it does not depend on (e.g. 0,1 or 0-191; empty: none)")
            yield field(value=index_ranges(g.ignore), placeholder="none", id="goal-ignore")
            yield Check(
                "absorbing end: an ended episode counts as staying in its last state",
                value=g.absorbing_end,
                id="goal-absorbing",
            )
            yield Check(
                "its discriminator trusts only the range of the frames labelled yes",
                value=g.support_of == "positives",
                id="goal-support",
            )
            yield Label("its primitive's PPO discount gamma (empty: PPO's default, 0.999)")
            yield field(value="" if g.gamma is None else f"{g.gamma:g}", placeholder="0.999", id="goal-gamma")
            yield Label(
                "[dim]Set by its preset where one matched. Use absorbing ends for goals that end "
                "episodes (flying off the side); the default is on for obs+action goals.[/dim]"
            )
            yield Static(id="train-error")

    def on_mount(self) -> None:
        self.query_one("#goal-ignore", Input).focus()

    def answer(self) -> Goal:
        ignore = parse_ignore(self.query_one("#goal-ignore", Input).value, obs_width(self.ws))
        gamma_text = self.query_one("#goal-gamma", Input).value.strip()
        gamma = parse_gamma(gamma_text) if gamma_text else None
        wanted = self.query_one("#goal-absorbing", Checkbox).value
        # Stored as "unset" when it is what the features give anyway, as for a goal made bare.
        absorbing = None if wanted == default_absorbing(self.goal.features) else wanted
        positives = self.query_one("#goal-support", Checkbox).value
        support_of = SUPPORT_OF[1] if positives else None
        return set_goal_settings(
            self.ws, self.goal.name, ignore=ignore, absorbing=absorbing, support_of=support_of, gamma=gamma
        )

    @on(Input.Submitted)
    def submitted(self) -> None:
        self.finish()
