"""Ask for a new goal primitive's name, PPO steps, candidates, seed and how episode ends are valued.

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
from core.jobs.kinds.goal_primitive import GoalPrimitiveSpec, goal_primitive_spec
from core.jobs.registry import check_free_name, free_name
from core.learn.ppo import CANDIDATES, PPO_STEPS
from core.learn.primitives import next_ppo_seed
from core.store.goals import get_goal
from core.store.workspace import Workspace
from core.study.casestudy import env_study_config
from tui.markup import lit
from tui.screens.checked_dialog import CheckedDialog
from tui.widgets.check import Check
from tui.widgets.fields import field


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
            yield field(value=d.primitive, placeholder="primitive name", id="prim-name")
            yield Label("PPO env steps (per candidate)")
            yield field(value=str(d.steps), placeholder="PPO env steps", id="prim-steps", type="integer")
            yield Label("candidate seeds (K): the one its own discriminator scores best is kept")
            yield field(
                value=str(d.candidates), placeholder="candidates", id="prim-candidates", type="integer"
            )
            yield Label("PPO seed of the first candidate (the rest take the next ones): a new one")
            yield field(value=str(d.ppo.seed), placeholder="seed", id="prim-seed", type="integer")
            yield Label("how an episode's end is valued (from the goal's settings)")
            yield Check(
                "absorbing end: an ended episode stays in its last state",
                value=get_goal(self.ws, self.goal).absorbing_end,
                id="prim-absorbing",
            )
            yield Static(id="train-error")

    def answer(self) -> GoalPrimitiveSpec:
        """What was typed, checked; PrimerError says what is wrong."""
        name = self.query_one("#prim-name", Input).value.strip()
        try:
            steps = int(self.query_one("#prim-steps", Input).value)
            candidates = int(self.query_one("#prim-candidates", Input).value)
            seed = int(self.query_one("#prim-seed", Input).value)
        except ValueError:
            raise PrimerError("steps, candidates and the seed must be whole numbers") from None
        PPO_STEPS.check("PPO steps", steps)
        CANDIDATES.check("candidates", candidates)  # before the seed, whose range depends on them
        if not 0 <= seed <= 2**32 - candidates:
            raise PrimerError(f"the seed must be from 0 to {2**32 - candidates:,}")
        check_free_name(self.ws, name)
        ppo = replace(self.default.ppo, seed=seed, absorbing=self.query_one(Checkbox).value)
        return replace(self.default, primitive=name, steps=steps, candidates=candidates, ppo=ppo)

    @on(Input.Submitted)
    def submitted(self) -> None:
        self.finish()
