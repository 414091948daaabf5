"""Ask for a new goal primitive's name, PPO steps, candidates, seed and how episode ends are valued.

The dialog checks what it was given before it closes (a name in use, steps below 1)
and stays open with the error, so nothing typed is lost and no job fails later.
"""

from textual import on
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.screen import ModalScreen
from textual.widgets import Checkbox, Input, Label, Static

from core.common.errors import PrimerError
from core.jobs.registry import check_free_name, free_name
from core.learn.ppo import DEFAULT_CANDIDATES
from core.learn.primitives import next_ppo_seed
from core.store.goals import get_goal
from core.store.workspace import Workspace
from tui.markup import lit
from tui.widgets.check import Check

GoalJob = tuple[str, int, int, int, bool]
"""(primitive name, PPO steps per candidate, candidates, first PPO seed, absorbing end)."""


class TrainPrimitiveModal(ModalScreen[GoalJob | None]):
    BINDINGS = [Binding("escape", "cancel", "cancel")]

    def __init__(self, ws: Workspace, goal: str) -> None:
        super().__init__()
        self.ws, self.goal = ws, goal

    def compose(self) -> ComposeResult:
        with Vertical(id="train-modal"):
            yield Label(f"Train a primitive on goal [b]{self.goal}[/b]  (enter: start · esc: cancel)")
            yield Label("name")
            yield Input(value=free_name(self.ws, self.goal), placeholder="primitive name", id="prim-name")
            yield Label("PPO env steps (per candidate)")
            yield Input(value="300000", placeholder="PPO env steps", id="prim-steps", type="integer")
            yield Label("candidate seeds (K): the one its own discriminator scores best is kept")
            yield Input(
                value=str(DEFAULT_CANDIDATES), placeholder="candidates", id="prim-candidates", type="integer"
            )
            yield Label("PPO seed of the first candidate (the rest take the next ones): a new one")
            yield Input(
                value=str(next_ppo_seed(self.ws, self.goal)),
                placeholder="seed",
                id="prim-seed",
                type="integer",
            )
            yield Label("how an episode's end is valued (from the goal's settings)")
            yield Check(
                "absorbing end: an ended episode stays in its last state",
                value=get_goal(self.ws, self.goal).absorbing_end,
                id="prim-absorbing",
            )
            yield Static(id="train-error")

    def answer(self) -> GoalJob:
        """What was typed, checked; PrimerError says what is wrong."""
        name = self.query_one("#prim-name", Input).value.strip()
        try:
            steps = int(self.query_one("#prim-steps", Input).value)
            candidates = int(self.query_one("#prim-candidates", Input).value)
            seed = int(self.query_one("#prim-seed", Input).value)
        except ValueError:
            raise PrimerError("steps, candidates and the seed must be whole numbers") from None
        if steps < 1 or candidates < 1:
            raise PrimerError("steps and candidates must be at least 1")
        if not 0 <= seed <= 2**32 - candidates:
            raise PrimerError(f"the seed must be from 0 to {2**32 - candidates:,}")
        check_free_name(self.ws, name)
        return name, steps, candidates, seed, self.query_one(Checkbox).value

    @on(Input.Submitted)
    def submitted(self) -> None:
        try:
            answer = self.answer()
        except PrimerError as exc:
            self.query_one("#train-error", Static).update(f"[red]{lit(exc)}[/red]")
            return
        self.dismiss(answer)

    def action_cancel(self) -> None:
        self.dismiss(None)
