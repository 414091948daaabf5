"""Goals & Primitives: label counts, discriminators, PPO primitives, their jobs and evaluations.

Every training starts a job (the same path as the CLI) and returns at once; the
screen polls the workspace twice a second in a worker thread (the database and the
events file are read there, never on the UI thread) and draws the watched job's
progress bar and training curve. Evaluation and recording run in worker threads.
"""

from collections.abc import Callable
from typing import Protocol, TypeVar

from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.widgets import DataTable, Footer, ProgressBar, Static

from core.common.errors import PrimerError
from core.common.seeds import EVAL_SEED_BASE
from core.common.text import number_text, shown
from core.jobs import Job, list_jobs, pump
from core.jobs.record import EventFollower
from core.jobs.registry import training_kinds
from core.learn.discriminator import is_stale, list_discriminators
from core.learn.evaluation import EvalConfig, EvalReport, evaluate, evaluations_stamp
from core.learn.ppo import PPOConfig
from core.learn.primitive_config import GoalConfig, OverConfig
from core.learn.primitives import PrimitiveInfo, list_primitives
from core.store.episodes import list_episodes
from core.store.goals import list_goals
from core.store.labels import label_counts
from core.store.workspace import Workspace
from tui.markup import lit
from tui.screens.base import PrimerScreen
from tui.screens.job_log import SCREEN_LOG_BYTES
from tui.widgets.curve import Curve

Rows = list[tuple[str, list[str]]]
"""A table's rows: each its key and its cells."""
Tables = tuple[Rows, Rows, list[str]]
"""Both tables' rows, and the damaged rows left out of them."""
Polled = tuple[
    int | None,
    Job | None,
    list[tuple[int, float]] | None,
    dict[int, str],
    tuple[Tables, int] | None,
    tuple[object, ...],
]
"""A poll: the watched job's id and row, its curve's points where its step moved, every job's
state, both tables where a job has ended or what they show changed since the last poll (with
the count of UI-thread reads when it began), and the fingerprint of what they show."""

EVAL_EPISODES = 20
RECORD_EPISODES = 10


class TrainingSpec(Protocol):
    """What the training dialogs answer with: a job's spec that trains a primitive by PPO."""

    @property
    def primitive(self) -> str: ...
    @property
    def ppo(self) -> PPOConfig: ...
    @property
    def steps(self) -> int: ...


S = TypeVar("S", bound=TrainingSpec)


def rounded(ppo: PPOConfig, steps: int) -> str:
    """What `primer train-primitive` says too: PPO learns in whole rollouts, so a run may take
    more steps than were asked for."""
    run = ppo.steps_run(steps)
    if run == steps:
        return ""
    rollout = f"{ppo.n_envs} x {ppo.n_steps:,}"
    return f"; PPO learns in whole rollouts ({rollout}): each run trains {run:,} steps, not {steps:,}"


def ends_text(p: PrimitiveInfo) -> str:
    """How the primitive ends when it runs as an option: at its goal (within at most N steps),
    or after a demonstration's fixed segment; and the option it was trained after, if any."""
    if isinstance(p.config, OverConfig):  # it runs its menu's primitives, each to its end
        return f"over {len(p.config.menu)}"
    config = p.config if isinstance(p.config, GoalConfig) else None
    ends = config.ends if config else None
    after = f", after {config.after}" if config and config.after else ""  # trained where that one ends
    return (f"at goal ≤{ends.max_steps}" if ends else "fixed") + after


class GoalsScreen(PrimerScreen[None]):
    BINDINGS = [
        Binding("d", "train_discriminator", "discriminator", tooltip="train the goal's discriminator"),
        Binding("t", "train_primitive", "primitive", tooltip="train a PPO primitive on the goal"),
        Binding("o", "goal_settings", "goal settings: what it ignores, its absorbing end", show=False),
        Binding("e", "evaluate", "evaluate", tooltip=f"evaluate the primitive on {EVAL_EPISODES} new seeds"),
        Binding("D", "demonstrate", "demonstrate", tooltip="demonstrate with a menu of primitives"),
        Binding("J", "jobs", "jobs", tooltip="the training jobs"),
        Binding("v", "evaluation_view", "evaluation view", show=False),
        Binding("j", "judge", "judge pairs of the primitive's behaviour", show=False),
        Binding("R", "record", f"record {RECORD_EPISODES} episodes with the primitive", show=False),
        Binding("l", "label", "label the goal", show=False),
        Binding("W", "train_reward", "learn a reward model from the comparisons", show=False),
        Binding("P", "reward_primitive", "train a primitive on the latest reward model", show=False),
        Binding("O", "over_primitive", "train a policy over primitives (each action runs one)", show=False),
        Binding("C", "compare", "the comparison of methods (primer compare)", show=False),
        Binding("q,escape", "back", "back", show=False),
    ]
    HELP_TITLE = "Goals & Primitives"
    HELP_NOTES = (
        "tab switches between the goals and the primitives. accuracy is the discriminator's "
        "held-out accuracy. settings: the observation components the goal ignores and whether its "
        "primitive has an absorbing end (an episode that ends counts as staying there); a preset "
        "of the goal's name sets them, o changes them. A primitive's evaluation: hold is its goal "
        "hold rate, the fraction "
        "of evaluation steps (after a warm-up) at which the goal's preset predicate holds; win "
        "is the success rate where the env's kit judges success (landing between the flags, "
        "reaching the goal square; README: env kits); ret is the mean env return; ends, for a "
        "primitive that ends at its goal (the ends column: at goal within at most N steps, set "
        "when it is trained), is the share of episodes in which it reached its goal by its "
        "discriminator. All on unseen seeds with the most likely actions."
    )

    def __init__(self) -> None:
        super().__init__()
        self.evals: dict[str, EvalReport] = {}
        self.watched: int | None = None
        self._states: dict[int, str] = {}
        self._fingerprint: tuple[object, ...] | None = None  # of what the tables show (`_stored_fingerprint`)
        self._curve_at: tuple[int, int] | None = None
        self._events: EventFollower | None = None  # the watched job's log, read as it grows

    def compose(self) -> ComposeResult:
        yield Static(" [b]Goals & Primitives[/b]  ·  tab switches table  ·  ? all keys", id="goals-title")
        # Stacked, each table as wide as the terminal: a number is never cut at a table's edge.
        with Vertical(id="goals-body"):
            yield DataTable(id="goal-table", cursor_type="row", zebra_stripes=True)
            yield DataTable(id="prim-table", cursor_type="row", zebra_stripes=True)
        with Vertical(id="activity"):
            yield Static(id="job-line")
            yield ProgressBar(id="job-progress", total=1, show_eta=True)
            yield Curve("learned reward per step", id="job-curve")
            yield Static(id="eval-line")
        yield Footer()

    def on_mount(self) -> None:
        self.query_one("#goal-table", DataTable).add_columns(
            "goal", "features", "+", "−", "disc", "accuracy", "settings"
        )
        self.query_one("#prim-table", DataTable).add_columns(
            "primitive", "goal", "steps", "time", "ends", "evaluation"
        )
        self.refresh_tables()
        # Jobs already done are in the tables; only a job that ends from now on refreshes them.
        self._states = {j.id: j.state for j in list_jobs(self.ws, [])}  # the tables said what is damaged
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
        """The tables again; a stored row that is damaged says so in a toast (the person can
        still reach every other screen) instead of ending the app."""
        try:
            self._refresh_tables()
        except PrimerError as exc:  # said once while the screen is open, not on every return to it
            self.tell_once([str(exc)])

    _refreshed = 0
    """How many times the tables were read on the UI thread: a poll that began before the latest
    (a primitive's figures set meanwhile) does not put its older rows over them."""

    def _refresh_tables(self) -> None:
        self._refreshed += 1
        self._fill_tables(*self._table_rows())

    def _table_rows(self) -> Tables:
        """The rows of both tables and the damaged rows left out, read from the workspace (in
        the polling worker, or on a key press)."""
        damaged: list[str] = []  # a damaged discriminator row hides no goal: it is left out, and said
        latest = {d.goal: d for d in list_discriminators(self.ws, damaged)}
        jobs = {j.id: j for j in list_jobs(self.ws, damaged)}
        goal_rows = []
        for g in list_goals(self.ws, damaged):
            c = label_counts(self.ws, g.name)
            d = latest.get(g.name)
            version = "—"
            if d:
                version = (
                    f"v{d.version} [yellow](labels changed: d)[/]"
                    if is_stale(self.ws, d)
                    else f"v{d.version}"
                )
            cells = [lit(g.name, 40), lit(g.features), str(c["positive"]), str(c["negative"]), version]
            cells += [f"{d.metrics['accuracy']:.3f}" if d else "—", lit(g.settings_text())]
            goal_rows.append((g.name, cells))
        prim_rows = []
        for p in list_primitives(self.ws, damaged):
            # The time a person waited: its job's, where it has one (the training alone is shorter).
            job = jobs.get(p.job_id) if p.job_id is not None else None
            seconds = job.seconds if job is not None and job.finished_at else p.seconds
            cells = [lit(p.name, 40), lit(p.goal or "", 40), str(p.steps), f"{seconds:.0f}s", ends_text(p)]
            prim_rows.append((p.name, [*cells, self._eval_text(p.name)]))
        return goal_rows, prim_rows, damaged

    def _fill_tables(self, goal_rows: Rows, prim_rows: Rows, damaged: list[str]) -> None:
        self.tell_once(damaged)
        for table_id, rows in (("#goal-table", goal_rows), ("#prim-table", prim_rows)):
            table = self.query_one(table_id, DataTable)
            row = table.cursor_row
            table.clear()
            for key, cells in rows:
                table.add_row(*cells, key=key)
            if table.row_count:
                table.move_cursor(row=min(row, table.row_count - 1))

    def _eval_text(self, name: str) -> str:
        from core.learn.evaluation import latest_evaluation

        r = self.evals.get(name) or latest_evaluation(self.ws, name)  # kept across restarts
        if r is None:
            return "— (e)"
        parts = []
        if r.hold_rate is not None:
            parts.append(f"hold {r.hold_rate.mean:.2f}")
        if r.success is not None:
            parts.append(f"win {r.success.rate:.2f}")
        if r.ends is not None:
            parts.append(f"ends {r.ends.at_goal:.2f}")
        parts.append(f"ret {number_text(r.ret.mean, 0)}")
        # What it rests on: a one-episode evaluation reads as confidently as a hundred.
        seeds = f" @{r.seeds[0]}" if r.seeds[0] < EVAL_SEED_BASE else ""  # maybe seen seeds
        parts.append(f"· {r.episodes} ep{seeds}")
        return " ".join(parts)

    def poll(self) -> None:
        self.read_in_worker(self._read_poll, self._polled)

    def _read_poll(self) -> "Polled":
        """What the screen shows, read in the polling worker."""
        began = self._refreshed
        pump(self.ws)
        jobs = list_jobs(self.ws, [])  # a damaged row is said once, by the tables
        watched = self._watched_id(jobs)
        job = next((j for j in jobs if j.id == watched), None)
        points = self._curve_points(job) if job is not None else None
        # Tables change when a job ends (a new discriminator or primitive) or another command
        # labels, adds a goal or trains in-process: read again then, not on every poll.
        states = {j.id: j.state for j in jobs}
        ended = any(s == "done" and self._states.get(i) != "done" for i, s in states.items())
        stored = self._stored_fingerprint()
        changed = ended or stored != self._fingerprint
        return watched, job, points, states, (self._table_rows(), began) if changed else None, stored

    def _stored_fingerprint(self) -> tuple[object, ...]:
        """Cheap to read, and different whenever what the tables show may have changed: the
        labels by their counts, and every field of the goal, discriminator and primitive rows
        (a row another program changed or damaged shows at the next poll, not the next key)."""
        row = self.ws.query(
            "SELECT (SELECT COUNT(*) FROM labels), (SELECT COALESCE(SUM(positive), 0) FROM labels),"
            " (SELECT COALESCE(MAX(created_at), 0) FROM labels)"
        )[0]
        rows = hash(
            tuple(
                tuple(r)
                for table in ("goals", "discriminators", "primitives")
                for r in self.ws.query(f"SELECT * FROM {table} ORDER BY id")  # our own table names
            )
        )
        return (*tuple(row), rows, evaluations_stamp(self.ws))

    def _polled(self, polled: "Polled") -> None:
        watched, job, points, states, rows, stored = polled
        if job is None and watched is not None:  # its row deleted (or damaged) by another program
            self.tell_once([f"job {watched} is no longer in the workspace (its row was removed or changed)"])
            self.query_one("#job-line", Static).update(f" job {watched} · gone")
            self.query_one("#job-progress", ProgressBar).update(total=1, progress=0)
            watched = None
        self.watched = watched
        if job is not None:
            self.show_job(job, points)
        if rows is not None and rows[1] == self._refreshed:  # else the tables are newer already
            self._fill_tables(*rows[0])
        self._states, self._fingerprint = states, stored

    def _watched_id(self, jobs: list[Job]) -> int | None:
        running = [j for j in jobs if j.state == "running"]
        if running:
            return running[-1].id
        if self.watched is None and jobs:
            return jobs[-1].id
        return self.watched

    def _curve_points(self, job: Job) -> list[tuple[int, float]] | None:
        """The watched training job's learned reward by step, read again only when its step moved."""
        if job.kind not in training_kinds() or self._curve_at == (job.id, job.step):
            return None
        if self._events is None or self._events.job_id != job.id:
            self._events = EventFollower(self.ws, job.id, SCREEN_LOG_BYTES)
        return [
            (int(e.get("step", 0)), float(v))
            for e in self._events.read()
            if isinstance(v := e.get("metrics", {}).get("learned_reward_per_step"), int | float)
        ]

    def show_job(self, job: Job, points: list[tuple[int, float]] | None = None) -> None:
        self.query_one("#job-line", Static).update(
            f" job {job.id} · {lit(job.kind)} [b]{lit(job.name)}[/b] · {lit(job.state)}"
            f" · {job.step}/{job.total}"
            f" · {job.seconds:.0f}s" + (f" · {lit(job.error.splitlines()[0])}" if job.error else "")
        )
        bar = self.query_one(ProgressBar)
        bar.update(total=max(job.total, 1), progress=min(job.step, job.total))
        bar.show_eta = job.state == "running"  # an ended job has nothing left to wait for
        if points is not None:
            self._curve_at = (job.id, job.step)  # the events file grows only with the step
            self.query_one(Curve).set_points(
                f"job {job.id}: learned reward per step, by PPO env step",
                [p for p, _ in points],
                [v for _, v in points],
            )

    # -- actions -------------------------------------------------------------------

    def _no_goal(self) -> None:
        """Why there is no goal under the cursor: none yet, or only damaged ones (left out)."""
        damaged: list[str] = []
        list_goals(self.ws, damaged)
        if damaged:
            self.notify(f"no goal to act on here: {shown(damaged[0], 300)}", severity="error", markup=False)
        else:
            self.notify("no goal yet: create one from the label screen (g)", severity="warning")

    def action_train_discriminator(self) -> None:
        goal = self.goal()
        if goal is None:
            self._no_goal()
            return
        from core.jobs.kinds.discriminator import discriminator_spec, submit_discriminator

        # `d d d` is one discriminator, not three identical jobs one after another.
        live = [j for j in list_jobs(self.ws, []) if j.state in ("queued", "running")]
        if going := next((j for j in live if j.kind == "discriminator" and j.name == goal), None):
            self.notify(
                f"job {going.id} is already training the discriminator of {goal!r} (J shows it):"
                " another can start once it ends",
                severity="warning",
            )
            return
        try:
            job = submit_discriminator(self.ws, discriminator_spec(self.ws, goal))
        except PrimerError as exc:
            self.notify(str(exc), severity="warning")
            return
        self.watched = job.id
        self.notify(f"job {job.id}: training the discriminator of {goal!r}")

    def action_goal_settings(self) -> None:
        goal = self.goal()
        if goal is None:
            self._no_goal()
            return
        from core.store.goals import Goal
        from tui.screens.goal_settings import GoalSettingsModal

        def saved(g: Goal | None) -> None:
            if g is not None:
                self.refresh_tables()
                self.notify(f"{g.name}: {g.settings_text()}; the next discriminator and primitive use it")

        self.app.push_screen(GoalSettingsModal(self.ws, goal), saved)

    def action_train_primitive(self) -> None:
        goal = self.goal()
        if goal is None:
            self.notify("pick a goal first", severity="warning")
            return
        latest = {d.goal: d for d in list_discriminators(self.ws)}
        if goal not in latest:
            self.notify(f"{goal!r} has no discriminator yet: press d first", severity="warning")
            return

        from core.jobs.kinds.goal_primitive import GoalPrimitiveSpec, submit_goal_primitive
        from tui.screens.train_setup import TrainPrimitiveModal

        def start(spec: GoalPrimitiveSpec | None) -> None:
            self._start_job(
                spec,
                submit_goal_primitive,
                lambda s, job: f"training primitive {s.primitive!r} ({job.state})",
            )

        self.app.push_screen(TrainPrimitiveModal(self.ws, goal), start)

    def _start_job(
        self, spec: S | None, submit: Callable[[Workspace, S], Job], said: Callable[[S, Job], str]
    ) -> None:
        """Queue the job a training dialog answered with (None: it was cancelled), with the same
        checks and words as the CLI's; watch it, and say so, with PPO's rounding of its steps."""
        if spec is None:
            return
        try:
            job = submit(self.ws, spec)
        except PrimerError as exc:
            self.notify(str(exc), severity="warning")
            return
        self.watched = job.id
        self.notify(f"job {job.id}: {said(spec, job)}" + rounded(spec.ppo, spec.steps))

    def action_evaluate(self) -> None:
        name = self.primitive()
        if name is None:
            self.notify("no primitive yet", severity="warning")
            return
        self.query_one("#eval-line", Static).update(
            f" evaluating {lit(name)} on {EVAL_EPISODES} unseen seeds…"
        )
        self._evaluating = name
        self.run_eval(name)

    @work(thread=True, exclusive=True, group="eval")
    def run_eval(self, name: str) -> None:
        try:
            unkept: list[str] = []
            report = evaluate(self.ws, name, EvalConfig(episodes=EVAL_EPISODES), reuse=True, unkept=unkept)
        except PrimerError as exc:  # its files removed or damaged meanwhile: said, the app goes on
            self.app.call_from_thread(self._worker_refused, f"evaluating {name!r}: {exc}")
            return
        if unkept:
            self.app.call_from_thread(self.tell_once, unkept)
        self.app.call_from_thread(self._eval_done, name, report)

    def _worker_refused(self, message: str) -> None:
        self.query_one("#eval-line", Static).update("")
        self.notify(shown(message, 400), severity="error", timeout=10, markup=False)

    _evaluating: str | None = None
    """The primitive asked for last: the line shows its result, not an earlier one's."""

    def _eval_done(self, name: str, report: EvalReport) -> None:
        self.evals[name] = report
        if name != self._evaluating:  # a thread worker replaced by a newer ask still ends
            self.refresh_tables()
            return
        r = report.ret
        lo, hi = (number_text(x) for x in r.ci95)
        text = f" {lit(name)}: return {number_text(r.mean)} [{lo}, {hi}]"
        if (h := report.hold_rate) is not None:
            w = h.window
            text += (
                f" · hold {h.mean:.3f} [{h.ci95[0]:.3f}, {h.ci95[1]:.3f}]"
                f" (share of steps {w[0]}-{w[1]} in the goal)"
            )
        if (won := report.success) is not None:
            text += f" · {lit(won.title)} {won.rate:.2f} [{won.ci95[0]:.2f}, {won.ci95[1]:.2f}]"
        self.query_one("#eval-line", Static).update(text)
        self.refresh_tables()

    def action_judge(self) -> None:
        name = self.primitive()
        if name is None:
            self.notify("no primitive yet: train one (t) to judge its behaviour", severity="warning")
            return
        self.open("judge", name)

    def action_evaluation_view(self) -> None:
        name = self.primitive()
        if name is None:
            self.notify("no primitive yet", severity="warning")
            return
        self.open("evaluation", name)

    def action_record(self) -> None:
        name = self.primitive()
        if name is None:
            self.notify("no primitive yet", severity="warning")
            return
        self.notify(f"recording {RECORD_EPISODES} episodes with {name}…")
        self.run_record(name)

    @work(thread=True, exclusive=True, group="record")
    def run_record(self, name: str) -> None:
        from core.learn.over_policy import load_any_policy
        from core.store.episodes import record

        try:
            infos = record(self.ws, RECORD_EPISODES, policy=load_any_policy(self.ws, name))
        except PrimerError as exc:  # its files removed or damaged meanwhile, a busy workspace
            self.app.call_from_thread(self._worker_refused, f"recording with {name!r}: {exc}")
            return
        self.app.call_from_thread(self.notify, f"recorded episodes {infos[0].id}..{infos[-1].id} with {name}")

    def action_label(self) -> None:
        goal = self.goal()
        episodes = list_episodes(self.ws)
        if goal is None or not episodes:
            self.notify("need a goal and an episode", severity="warning")
            return
        # The episode selected on the episodes screen below, where the person chose it.
        chosen = (sc.selection() for sc in reversed(self.app.screen_stack) if isinstance(sc, PrimerScreen))
        episode, step = next((c for c in chosen if c is not None), (episodes[-1].id, 0))
        self.primer.goal = goal
        self.open("label", episode, goal, step)

    def action_demonstrate(self) -> None:
        from core.feedback.previews import repeat_items

        names = [p.name for p in list_primitives(self.ws)]
        repeats = repeat_items(self.ws)
        if not names and not repeats:
            self.notify("no primitives yet: train one with t", severity="warning")
            return
        from tui.screens.demo_setup import DemoSetup

        def start(answer: tuple[list[str], int] | None) -> None:
            if answer is not None:
                self.open("demo", answer[0], answer[1])

        self.app.push_screen(DemoSetup(names, repeats=repeats), start)

    def reward_name(self) -> str:
        """The reward model W trains: the latest one's name, else the env kit's task ("land")."""
        from core.envs.kits import kit_for
        from core.learn.reward_model import list_reward_models

        models = list_reward_models(self.ws)
        return models[-1].name if models else kit_for(self.ws.env_id).task_name

    def action_train_reward(self) -> None:
        name = self.reward_name()
        self.query_one("#eval-line", Static).update(
            f" training reward model {lit(repr(name))} from the comparisons…"
        )
        self.run_train_reward(name)

    @work(thread=True, exclusive=True, group="reward")
    def run_train_reward(self, name: str) -> None:
        from core.learn.reward_model import RewardConfig, TooFewComparisons, train_reward_model

        try:
            info = train_reward_model(self.ws, name, RewardConfig(sources=("demo", "judge")))
        except TooFewComparisons as exc:  # the way to more of them here is a key, not a command
            how = f" [red]{exc.what()}[/red]: demonstrate with D, or judge a primitive with j"
            self.app.call_from_thread(self.query_one("#eval-line", Static).update, how)
            return
        except PrimerError as exc:
            self.app.call_from_thread(self.query_one("#eval-line", Static).update, f" [red]{lit(exc)}[/red]")
            return
        m = info.metrics
        text = (
            f" reward model {lit(info.name)} v{info.version}: held-out accuracy {m['accuracy']:.3f}"
            f" on {m['n_holdout']:.0f} of {m['n_train'] + m['n_holdout']:.0f} comparisons"
            " · P trains a primitive on it"
        )
        self.app.call_from_thread(self.query_one("#eval-line", Static).update, text)

    def action_reward_primitive(self) -> None:
        from core.jobs.kinds.reward_primitive import RewardPrimitiveSpec, submit_reward_primitive
        from core.learn.reward_model import list_reward_models
        from tui.screens.reward_setup import RewardPrimitiveModal

        models = list_reward_models(self.ws)
        if not models:
            self.notify("no reward model yet: demonstrate (D), then W", severity="warning")
            return
        info = models[-1]

        def start(spec: RewardPrimitiveSpec | None) -> None:
            said = f"on reward model {info.name} v{info.version}"
            self._start_job(spec, submit_reward_primitive, lambda s, job: f"training {s.primitive!r} {said}")

        self.app.push_screen(RewardPrimitiveModal(self.ws, info.name, float(info.metrics["accuracy"])), start)

    def action_over_primitive(self) -> None:
        from core.jobs.kinds.over_primitive import OverPrimitiveSpec, submit_over_primitive
        from tui.screens.over_setup import OverPrimitiveModal, acting_primitives

        if not acting_primitives(self.ws):
            self.notify("no primitive yet: train one with t", severity="warning")
            return
        goal = self.goal()
        pays = goal is not None and goal in {d.goal for d in list_discriminators(self.ws)}

        def start(spec: OverPrimitiveSpec | None) -> None:
            self._start_job(
                spec,
                submit_over_primitive,
                lambda s, job: f"training {s.primitive!r} over {', '.join(s.menu)}",
            )

        self.app.push_screen(OverPrimitiveModal(self.ws, goal, pays), start)

    def action_jobs(self) -> None:
        self.open("jobs")

    def action_compare(self) -> None:
        self.open("compare", self.primer.compare)

    def action_back(self) -> None:
        self.app.pop_screen()
