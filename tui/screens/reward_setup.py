"""Train a primitive on a learned reward model: name, PPO steps, rounds of judged feedback, BC start."""

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.screen import ModalScreen
from textual.widgets import Checkbox, Input, Label

RewardJob = tuple[str, int, int, int, bool]
"""(primitive name, PPO steps, rounds, judged pairs per round, start from BC)."""


class RewardPrimitiveModal(ModalScreen[RewardJob | None]):
    BINDINGS = [Binding("escape", "cancel", "cancel"), Binding("enter", "start", "start", priority=True)]

    def __init__(self, reward: str, accuracy: float) -> None:
        super().__init__()
        self.reward, self.accuracy = reward, accuracy

    def compose(self) -> ComposeResult:
        with Vertical(id="train-modal"):
            yield Label(
                f"Train a primitive on reward model [b]{self.reward}[/b] (held-out accuracy"
                f" {self.accuracy:.2f})  (enter: start · esc: cancel)"
            )
            yield Label("name")
            yield Input(self.reward, id="rw-name")
            yield Label("PPO env steps")
            yield Input("1000000", id="rw-steps", type="integer")
            yield Label("rounds (the best one on validation seeds is kept)")
            yield Input("5", id="rw-rounds", type="integer")
            yield Label("judged learner pairs per round (scripted judge; 0: none)")
            yield Input("50", id="rw-pairs", type="integer")
            yield Checkbox("start PPO from behavioural cloning of the demonstrations", True, id="rw-bc")

    def action_start(self) -> None:
        try:
            steps, rounds, pairs = (
                int(self.query_one(f"#rw-{k}", Input).value) for k in ("steps", "rounds", "pairs")
            )
        except ValueError:
            self.notify("steps, rounds and pairs must be whole numbers", severity="error")
            return
        name = self.query_one("#rw-name", Input).value.strip()
        if steps < 1 or rounds < 1 or pairs < 0 or rounds > steps:
            self.notify("steps and rounds must be at least 1, pairs at least 0", severity="error")
            return
        self.dismiss((name, steps, rounds, pairs, self.query_one(Checkbox).value))

    def action_cancel(self) -> None:
        self.dismiss(None)
