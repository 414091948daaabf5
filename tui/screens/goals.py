"""Goals & Primitives: label counts, discriminators, PPO primitives, their jobs and evaluations.

Every training starts a job (the same path as the CLI) and returns at once; the
screen polls the workspace twice a second and draws the watched job's progress
bar and training curve. Evaluation and recording run in worker threads.
"""

from dataclasses import replace
from typing import Any

from textual import on, work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.screen import ModalScreen
from textual.widgets import Checkbox, DataTable, Footer, Input, Label, ProgressBar, Sparkline, Static

from core.discriminator import list_discriminators
from core.episodes import list_episodes
from core.errors import PrimerError
from core.evaluate import EvalConfig, evaluate
from core.goals import list_goals
from core.jobs import Job, list_jobs, pump, read_events, submit
from core.labels import label_counts
from core.ppo import DEFAULT_CANDIDATES, PPOConfig
from core.primitives import check_new_primitive, list_primitives
from tui.screens.base import PrimerScreen

EVAL_EPISODES = 20
RECORD_EPISODES = 10


class TrainPrimitiveModal(ModalScreen[tuple[str, int, int, bool | None] | None]):
    """Ask for the new primitive's name, PPO steps, candidate seeds and how episode ends are valued."""

    BINDINGS = [Binding("escape", "cancel", "cancel")]

    def __init__(self, goal: str) -> None:
        super().__init__()
        self.goal = goal

    def compose(self) -> ComposeResult:
        with Vertical(id="train-modal"):
            yield Label(f"Train a primitive on goal [b]{self.goal}[/b]  (enter: start · esc: cancel)")
            yield Label("name")
            yield Input(value=self.goal, placeholder="primitive name", id="prim-name")
            yield Label("PPO env steps (per candidate)")
            yield Input(value="300000", placeholder="PPO env steps", id="prim-steps", type="integer")
            yield Label("candidate seeds (K): the one its own discriminator scores best is kept")
            yield Input(
                value=str(DEFAULT_CANDIDATES), placeholder="candidates", id="prim-candidates", type="integer"
            )
            yield Checkbox(
                "its goal ends episodes (absorbing end; default for obs+action goals)", id="prim-absorbing"
            )

    @on(Input.Submitted)
    def submitted(self) -> None:
        name = self.query_one("#prim-name", Input).value.strip()
        try:
            steps = int(self.query_one("#prim-steps", Input).value)
            candidates = int(self.query_one("#prim-candidates", Input).value)
        except ValueError:
            self.notify("steps and candidates must be whole numbers", severity="error")
            return
        absorbing = True if self.query_one(Checkbox).value else None
        self.dismiss((name, steps, candidates, absorbing))

    def action_cancel(self) -> None:
        self.dismiss(None)


class GoalsScreen(PrimerScreen[None]):
    BINDINGS = [
        Binding("d", "train_discriminator", "train discriminator"),
        Binding("t", "train_primitive", "train primitive"),
        Binding("e", "evaluate", "evaluate"),
        Binding("v", "evaluation_view", "evaluation view"),
        Binding("R", "record", "record with primitive"),
        Binding("l", "label", "label goal"),
        Binding("D", "demonstrate", "demonstrate"),
        Binding("W", "train_reward", "reward from demos"),
        Binding("P", "reward_primitive", "primitive on reward"),
        Binding("J", "jobs", "jobs"),
        Binding("C", "compare", "comparison"),
        Binding("q,escape", "back", "back"),
    ]

    def __init__(self) -> None:
        super().__init__()
        self.evals: dict[str, dict[str, Any]] = {}
        self.watched: int | None = None
        self._states: dict[int, str] = {}
        self._curve_at: tuple[int, int] | None = None

    def compose(self) -> ComposeResult:
        yield Static(" [b]Goals & Primitives[/b]  ·  tab switches table", id="goals-title")
        with Horizontal(id="goals-body"):
            yield DataTable(id="goal-table", cursor_type="row", zebra_stripes=True)
            yield DataTable(id="prim-table", cursor_type="row", zebra_stripes=True)
        with Vertical(id="activity"):
            yield Static(id="job-line")
            yield ProgressBar(id="job-progress", total=1, show_eta=True)
            yield Sparkline([], id="job-curve")
            yield Static(id="eval-line")
        yield Footer()

    def on_mount(self) -> None:
        self.query_one("#goal-table", DataTable).add_columns("goal", "features", "+", "−", "disc", "accuracy")
        self.query_one("#prim-table", DataTable).add_columns(
            "primitive", "goal", "steps", "time", "evaluation"
        )
        self.refresh_tables()
        # Jobs already done are in the tables; only a job that ends from now on refreshes them.
        self._states = {j.id: j.state for j in list_jobs(self.ws)}
        self.set_interval(0.5, self.poll)
        self.query_one("#goal-table", DataTable).focus()

    def on_screen_resume(self) -> None:
        self.refresh_tables()

    # -- data ----------------------------------------------------------------------

    def _cursor_key(self, table_id: str) -> str | None:
        table = self.query_one(table_id, DataTable)
        if table.row_count == 0:
            return None
        return table.coordinate_to_cell_key(table.cursor_coordinate).row_key.value

    def goal(self) -> str | None:
        return self._cursor_key("#goal-table")

    def primitive(self) -> str | None:
        return self._cursor_key("#prim-table")

    def refresh_tables(self) -> None:
        latest = {d.goal: d for d in list_discriminators(self.ws)}
        goals = self.query_one("#goal-table", DataTable)
        row = goals.cursor_row
        goals.clear()
        for g in list_goals(self.ws):
            c = label_counts(self.ws, g.name)
            d = latest.get(g.name)
            goals.add_row(
                g.name,
                g.features,
                str(c["positive"]),
                str(c["negative"]),
                f"v{d.version}" if d else "—",
                f"{d.metrics['accuracy']:.3f}" if d else "—",
                key=g.name,
            )
        if goals.row_count:
            goals.move_cursor(row=min(row, goals.row_count - 1))
        prims = self.query_one("#prim-table", DataTable)
        row = prims.cursor_row
        prims.clear()
        for p in list_primitives(self.ws):
            prims.add_row(
                p.name, p.goal or "", str(p.steps), f"{p.seconds:.0f}s", self._eval_text(p.name), key=p.name
            )
        if prims.row_count:
            prims.move_cursor(row=min(row, prims.row_count - 1))

    def _eval_text(self, name: str) -> str:
        r = self.evals.get(name)
        if r is None:
            return "— (e)"
        parts = []
        if "hold_rate" in r:
            parts.append(f"hold {r['hold_rate']['mean']:.2f}")
        if "landing" in r:
            parts.append(f"land {r['landing']['rate']:.2f}")
        parts.append(f"ret {r['return']['mean']:.0f}")
        return " ".join(parts)

    def poll(self) -> None:
        pump(self.ws)
        jobs = list_jobs(self.ws)
        job = self._watched_job(jobs)
        if job is not None:
            self.show_job(job)
        # Tables change when a job ends (a new discriminator or primitive), not on every poll.
        states = {j.id: j.state for j in jobs}
        if any(s == "done" and self._states.get(i) != "done" for i, s in states.items()):
            self.refresh_tables()
        self._states = states

    def _watched_job(self, jobs: list[Job]) -> Job | None:
        running = [j for j in jobs if j.state == "running"]
        if running:
            self.watched = running[-1].id
        elif self.watched is None and jobs:
            self.watched = jobs[-1].id
        return next((j for j in jobs if j.id == self.watched), None)

    def show_job(self, job: Job) -> None:
        self.query_one("#job-line", Static).update(
            f" job {job.id} · {job.kind} [b]{job.name}[/b] · {job.state} · {job.step}/{job.total}"
            f" · {job.seconds:.0f}s" + (f" · {job.error.splitlines()[0]}" if job.error else "")
        )
        bar = self.query_one(ProgressBar)
        bar.update(total=max(job.total, 1), progress=min(job.step, job.total))
        if job.kind in ("ppo", "preference") and self._curve_at != (job.id, job.step):
            self._curve_at = (job.id, job.step)  # the events file grows only with the step
            curve = [e["metrics"].get("learned_reward_per_step") for e in read_events(self.ws, job.id)]
            self.query_one(Sparkline).data = [float(v) for v in curve if isinstance(v, int | float)]

    # -- actions -------------------------------------------------------------------

    def action_train_discriminator(self) -> None:
        goal = self.goal()
        if goal is None:
            self.notify("no goal yet: create one from the label screen (g)", severity="warning")
            return
        job = submit(self.ws, "discriminator", goal, {"goal": goal}, total=1)
        self.watched = job.id
        self.notify(f"job {job.id}: training the discriminator of {goal!r}")

    def action_train_primitive(self) -> None:
        goal = self.goal()
        if goal is None:
            self.notify("pick a goal first", severity="warning")
            return
        latest = {d.goal: d for d in list_discriminators(self.ws)}
        if goal not in latest:
            self.notify(f"{goal!r} has no discriminator yet: press d first", severity="warning")
            return

        def start(answer: tuple[str, int, int, bool | None] | None) -> None:
            if answer is None:
                return
            name, steps, candidates, absorbing = answer
            try:
                check_new_primitive(self.ws, name)
                if steps < 1 or candidates < 1:
                    raise PrimerError("steps and candidates must be at least 1")
            except PrimerError as exc:
                self.notify(str(exc), severity="error")
                return
            from core.primitive_job import submit_goal_primitive

            cfg = replace(PPOConfig(), absorbing=absorbing)
            job = submit_goal_primitive(self.ws, name, goal, steps, cfg, candidates)
            self.watched = job.id
            self.notify(f"job {job.id}: training primitive {name!r} ({job.state})")

        self.app.push_screen(TrainPrimitiveModal(goal), start)

    def action_evaluate(self) -> None:
        name = self.primitive()
        if name is None:
            self.notify("no primitive yet", severity="warning")
            return
        self.query_one("#eval-line", Static).update(f" evaluating {name} on {EVAL_EPISODES} unseen seeds…")
        self.run_eval(name)

    @work(thread=True, exclusive=True, group="eval")
    def run_eval(self, name: str) -> None:
        report = evaluate(self.ws, name, EvalConfig(episodes=EVAL_EPISODES))
        self.app.call_from_thread(self._eval_done, name, report)

    def _eval_done(self, name: str, report: dict[str, Any]) -> None:
        self.evals[name] = report
        r = report["return"]
        text = f" {name}: return {r['mean']:.1f} [{r['ci95'][0]:.1f}, {r['ci95'][1]:.1f}]"
        if "hold_rate" in report:
            h = report["hold_rate"]
            text += f" · hold {h['mean']:.3f} [{h['ci95'][0]:.3f}, {h['ci95'][1]:.3f}]"
        if "landing" in report:
            lnd = report["landing"]
            text += f" · landing {lnd['rate']:.2f} [{lnd['ci95'][0]:.2f}, {lnd['ci95'][1]:.2f}]"
        self.query_one("#eval-line", Static).update(text)
        self.refresh_tables()

    def action_evaluation_view(self) -> None:
        name = self.primitive()
        if name is None:
            self.notify("no primitive yet", severity="warning")
            return
        from tui.screens.evaluation import EvaluationScreen

        self.app.push_screen(EvaluationScreen(name))

    def action_record(self) -> None:
        name = self.primitive()
        if name is None:
            self.notify("no primitive yet", severity="warning")
            return
        self.notify(f"recording {RECORD_EPISODES} episodes with {name}…")
        self.run_record(name)

    @work(thread=True, exclusive=True, group="record")
    def run_record(self, name: str) -> None:
        from core.episodes import record
        from core.primitives import load_policy

        infos = record(self.ws, RECORD_EPISODES, policy=load_policy(self.ws, name))
        self.app.call_from_thread(self.notify, f"recorded episodes {infos[0].id}..{infos[-1].id} with {name}")

    def action_label(self) -> None:
        goal = self.goal()
        episodes = list_episodes(self.ws)
        if goal is None or not episodes:
            self.notify("need a goal and an episode", severity="warning")
            return
        from tui.screens.label import LabelScreen

        self.primer.goal = goal
        self.app.push_screen(LabelScreen(episodes[-1].id, goal))

    def action_demonstrate(self) -> None:
        names = [p.name for p in list_primitives(self.ws)]
        if not names:
            self.notify("no primitives yet: train one with t", severity="warning")
            return
        from tui.screens.demo import DemoScreen
        from tui.screens.demo_setup import DemoSetup

        def start(answer: tuple[list[str], int] | None) -> None:
            if answer is not None:
                self.app.push_screen(DemoScreen(answer[0], answer[1]))

        self.app.push_screen(DemoSetup(names), start)

    def action_train_reward(self) -> None:
        self.query_one("#eval-line", Static).update(" training reward model 'land' from the demonstrations…")
        self.run_train_reward()

    @work(thread=True, exclusive=True, group="reward")
    def run_train_reward(self) -> None:
        from core.reward_model import RewardConfig, train_reward_model

        try:
            info = train_reward_model(self.ws, "land", RewardConfig(sources=("demo", "judge")))
        except PrimerError as exc:
            self.app.call_from_thread(self.query_one("#eval-line", Static).update, f" [red]{exc}[/red]")
            return
        m = info.metrics
        text = (
            f" reward model {info.name} v{info.version}: held-out accuracy {m['accuracy']:.3f}"
            f" on {m['n_holdout']:.0f} of {m['n_train'] + m['n_holdout']:.0f} comparisons"
            " · P trains a primitive on it"
        )
        self.app.call_from_thread(self.query_one("#eval-line", Static).update, text)

    def action_reward_primitive(self) -> None:
        from core.preference_job import submit_reward_primitive
        from core.reward_model import list_reward_models
        from tui.screens.reward_setup import RewardJob, RewardPrimitiveModal

        models = list_reward_models(self.ws)
        if not models:
            self.notify("no reward model yet: demonstrate (D), then W", severity="warning")
            return
        info = models[-1]

        def start(answer: RewardJob | None) -> None:
            if answer is None:
                return
            name, steps, rounds, pairs, bc = answer
            try:
                check_new_primitive(self.ws, name)
            except PrimerError as exc:
                self.notify(str(exc), severity="error")
                return
            job = submit_reward_primitive(
                self.ws, name, info.name, steps, rounds=rounds, judge_pairs=pairs, bc_init=bc
            )
            self.watched = job.id
            self.notify(f"job {job.id}: training {name!r} on reward model {info.name} v{info.version}")

        self.app.push_screen(RewardPrimitiveModal(info.name, float(info.metrics["accuracy"])), start)

    def action_jobs(self) -> None:
        from tui.screens.jobs import JobsScreen

        self.app.push_screen(JobsScreen())

    def action_compare(self) -> None:
        from tui.screens.compare import CompareScreen

        self.app.push_screen(CompareScreen(self.primer.compare))

    def action_back(self) -> None:
        self.app.pop_screen()
