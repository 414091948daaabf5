"""Train a primitive on a learned reward model: name, PPO steps, rounds of judged feedback,
learners, BC start. The dialog's defaults are the env's case study's task budget, where its kit
declares one; it answers with the job's spec, made by the job's own defaults function
(`reward_primitive_spec`) with the fields typed here changed by name."""

from dataclasses import replace

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.widgets import Checkbox, Input, Label, Static

from core.common.errors import PrimerError
from core.jobs.kinds.reward_primitive import RewardPrimitiveSpec, reward_primitive_spec
from core.jobs.registry import check_free_name, free_name
from core.store.workspace import Workspace
from core.study.casestudy import env_study_config
from tui.markup import lit
from tui.screens.checked_dialog import CheckedDialog
from tui.widgets.check import Check
from tui.widgets.fields import field, whole_number


class RewardPrimitiveModal(CheckedDialog[RewardPrimitiveSpec]):
    BINDINGS = [Binding("enter", "start", "start", priority=True)]

    def __init__(self, ws: Workspace, reward: str, accuracy: float) -> None:
        super().__init__()
        self.ws, self.reward, self.accuracy = ws, reward, accuracy

    def compose(self) -> ComposeResult:
        cfg = env_study_config(self.ws.env_id)
        with Vertical(id="train-modal"):
            yield Label(
                f"Train a primitive on reward model [b]{lit(self.reward)}[/b] (held-out accuracy"
                f" {self.accuracy:.2f})  (enter: start · esc: cancel)"
            )
            yield Label("name")
            yield field(free_name(self.ws, self.reward), id="rw-name", compact=True)
            yield Label("PPO env steps")
            yield field(str(cfg.task_steps), id="rw-steps", type="integer", compact=True)
            yield Label("rounds (the best one on validation seeds is kept)")
            yield field(str(cfg.task_rounds), id="rw-rounds", type="integer", compact=True)
            yield Label("judged learner pairs per round (scripted judge; 0: none)")
            yield field(str(cfg.judge_pairs), id="rw-pairs", type="integer", compact=True)
            yield Label(f"learners (one more, new seed, while none reaches {cfg.enough:.0%} on validation)")
            yield field(str(cfg.task_candidates), id="rw-learners", type="integer", compact=True)
            yield Check("start PPO from behavioural cloning of the demonstrations", True, id="rw-bc")
            yield Static(id="train-error")

    def answer(self) -> RewardPrimitiveSpec:
        """What was typed, checked; PrimerError says what is wrong (the dialog stays open)."""
        steps, rounds, pairs, learners = (
            whole_number(self.query_one(f"#rw-{k}", Input).value, k)
            for k in ("steps", "rounds", "pairs", "learners")
        )
        name = self.query_one("#rw-name", Input).value.strip()
        if steps < 1 or rounds < 1 or pairs < 0 or learners < 1:
            raise PrimerError("steps, rounds and learners must be at least 1, pairs at least 0")
        if rounds > steps:
            raise PrimerError(f"{rounds} rounds need at least {rounds} steps (each round trains some)")
        check_free_name(self.ws, name)
        return replace(
            reward_primitive_spec(self.ws, name, self.reward, steps),
            rounds=rounds,
            judge_pairs=pairs,
            candidates=learners,
            bc_init=self.query_one(Checkbox).value,
            enough=env_study_config(self.ws.env_id).enough,
        )

    def action_start(self) -> None:
        self.in_order(self.finish)
