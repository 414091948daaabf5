"""Train a primitive on a learned reward model: name, PPO steps, rounds of judged feedback, BC start."""

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.screen import ModalScreen
from textual.widgets import Checkbox, Input, Label, Static

from core.errors import PrimerError
from core.primitives import check_free_name, free_name
from core.workspace import Workspace

RewardJob = tuple[str, int, int, int, bool]
"""(primitive name, PPO steps, rounds, judged pairs per round, start from BC)."""


class RewardPrimitiveModal(ModalScreen[RewardJob | None]):
    BINDINGS = [Binding("escape", "cancel", "cancel"), Binding("enter", "start", "start", priority=True)]

    def __init__(self, ws: Workspace, reward: str, accuracy: float) -> None:
        super().__init__()
        self.ws, self.reward, self.accuracy = ws, reward, accuracy

    def compose(self) -> ComposeResult:
        with Vertical(id="train-modal"):
            yield Label(
                f"Train a primitive on reward model [b]{self.reward}[/b] (held-out accuracy"
                f" {self.accuracy:.2f})  (enter: start · esc: cancel)"
            )
            yield Label("name")
            yield Input(free_name(self.ws, self.reward), id="rw-name")
            yield Label("PPO env steps")
            yield Input("1000000", id="rw-steps", type="integer")
            yield Label("rounds (the best one on validation seeds is kept)")
            yield Input("5", id="rw-rounds", type="integer")
            yield Label("judged learner pairs per round (scripted judge; 0: none)")
            yield Input("50", id="rw-pairs", type="integer")
            yield Checkbox("start PPO from behavioural cloning of the demonstrations", True, id="rw-bc")
            yield Static(id="train-error")

    def answer(self) -> RewardJob:
        """What was typed, checked; PrimerError says what is wrong (the dialog stays open)."""
        try:
            steps, rounds, pairs = (
                int(self.query_one(f"#rw-{k}", Input).value) for k in ("steps", "rounds", "pairs")
            )
        except ValueError:
            raise PrimerError("steps, rounds and pairs must be whole numbers") from None
        name = self.query_one("#rw-name", Input).value.strip()
        if steps < 1 or rounds < 1 or pairs < 0 or rounds > steps:
            raise PrimerError("steps and rounds must be at least 1, pairs at least 0")
        check_free_name(self.ws, name)
        return name, steps, rounds, pairs, self.query_one(Checkbox).value

    def action_start(self) -> None:
        try:
            answer = self.answer()
        except PrimerError as exc:
            self.query_one("#train-error", Static).update(f"[red]{exc}[/red]")
            return
        self.dismiss(answer)

    def action_cancel(self) -> None:
        self.dismiss(None)
