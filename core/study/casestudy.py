"""A case study, headless, with scripted users; resumable phase by phase.

An env kit declares its case study as a `Study`: stages of goals, each labelled by
the scripted labeller on random episodes or on episodes of a primitive trained in
an earlier stage, the goal primitives trained from them, then scripted
demonstrations with those primitives -> reward model -> the task primitive (PPO
in rounds with scripted judging), BC beside it. The paper's (LunarLander's kit):
random episodes -> `stable`, `off` -> `stabilize`, `drop`; episodes of
`stabilize` -> `left`, `right`; demonstrations -> `land`. Every phase first looks
at what the workspace already holds and does only what is missing, so an
interrupted run picks up where it stopped (a training job that died is resumed
from its checkpoint). Two jobs run at a time.
"""

import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields, replace
from typing import TYPE_CHECKING, Any

from core.common.errors import Bound, PrimerError
from core.common.jsonl import stored_loads
from core.common.numbers import decimal_number, whole_number
from core.common.seeds import EVAL_EPISODES
from core.common.text import quoted
from core.common.typed_json import dump, load
from core.envs.kits.study import Stage, Study
from core.feedback.autolabel import candidates, label_auto, label_suggested
from core.feedback.scripted_demonstrator import DEMONSTRATIONS
from core.jobs import Job, list_jobs, wait_job
from core.jobs.kinds.discriminator import discriminator_spec, submit_discriminator
from core.jobs.kinds.goal_primitive import GoalPrimitiveSpec, goal_primitive_spec, submit_goal_primitive
from core.jobs.kinds.over_primitive import (
    DEFAULT_DECISIONS,
    OVER_PPO,
    OverPrimitiveSpec,
    over_primitive_spec,
    submit_over_primitive,
)
from core.jobs.kinds.reward_primitive import RewardPrimitiveSpec
from core.jobs.registry import kinds, resume_checked
from core.jobs.settings import command_cluster, job_settings, overridden
from core.learn.discriminator import DiscriminatorConfig, get_discriminator_info, list_discriminators
from core.learn.evaluation import EvalConfig, Mean, Success, evaluate, evaluate_both
from core.learn.limits import PAIRS, ROUNDS
from core.learn.option_chain import ChainPolicy, chain_of, chain_runs
from core.learn.ppo import CANDIDATES, DEFAULT_CANDIDATES, PPO_STEPS, PPOConfig
from core.learn.primitive_config import OverConfig, TaskConfig
from core.learn.primitives import get_primitive, list_primitives, load_policy
from core.store.comparisons import list_comparisons
from core.store.demonstrations import list_demos
from core.store.episodes import RECORD_EPISODES, list_episodes, record
from core.store.goals import add_goal_from_preset, goal_ignore, list_goals
from core.store.labels import label_counts
from core.store.option_ends import GoalEnd
from core.store.presets import load_preset
from core.store.workspace import Workspace

if TYPE_CHECKING:
    from core.learn.reward_model import RewardModelInfo

Progress = Callable[[str, int, int], None]
"""progress(phase, done, total)."""


@dataclass(frozen=True)
class CaseStudyConfig:
    seed: int = 0
    """Seed of the random episodes (and of everything seeded after them)."""
    random_episodes: int = 50
    labels: int = 400
    """Scripted labels per goal (the paper needed about 400)."""
    suggested: tuple[str, ...] = ()
    """Goals whose scripted labeller follows `primer suggest` (40 random frames, then rounds
    of 40 suggested ones) instead of labelling balanced random frames; a kit's study names
    the goals that need it (LunarLander's `stable`: docs/primitives.md S6)."""
    primitive_steps: int = 300_000
    candidates: int = DEFAULT_CANDIDATES
    """PPO seeds trained per primitive; the best by its own discriminator is kept (one run of
    300k steps is a coin toss for some goals: docs/primitives.md)."""
    stage_episodes: int = 30
    """Episodes recorded of a stage's primitive for the goals labelled on them (`Stage.on`)."""
    demonstrations: int = 8
    task_steps: int = 1_000_000
    """PPO steps of the task primitive (`Study.task`: LunarLander's `land`); stored runs and
    `--set` also take its old name, `land_steps` (`RENAMED`)."""
    task_rounds: int = 5
    """Rounds of the task primitive's PPO, judged pairs between them."""
    task_decisions: int = DEFAULT_DECISIONS
    """PPO steps, in decisions, of a task that is a policy over primitives (`Study.task_over`):
    each decision runs a primitive to its end."""
    task_candidates: int = 3
    """Learners of the task primitive trained one after another (PPO seeds `seed`, `seed + 1`,
    ...) while none has a round that succeeds on `enough` of its validation episodes; the later
    ones train on the reward the first one's feedback left, without more judged pairs. One
    learner is a draw: two of three seeds' `land` hovered in every round, and a second learner
    on the same reward landed 80 and 100 of 100 (docs/land.md K1)."""
    enough: float = 0.9
    """Validation success of a task round after which no further learner is trained."""
    judge_pairs: int = 50
    """Learner segment pairs the scripted judge compares between rounds (human effort, counted):
    200 in all over 5 rounds. With half the training episodes started along the demonstrations
    (`task_ppo_config`) they were enough where 800 had been needed (docs/land.md J1)."""
    eval_episodes: int = 100
    validation_episodes: int = 20
    """Validation episodes a round of `land` is judged by (the best round is kept)."""
    feedback_episodes: int = 20
    """Learner episodes cut into segments for the judge, per round."""
    ppo: dict[str, Any] = field(default_factory=dict)
    """PPO settings that override the defaults of every primitive (small budgets for tests)."""
    mistake: float = 0.0
    """Chance that the scripted demonstrator or judge answers wrongly (B-Pref's noisy teacher)."""
    label_noise: float = 0.0
    """Chance that a scripted label is wrong."""

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, raw: dict[str, Any]) -> "CaseStudyConfig":
        """Stored settings, under their old names too (`RENAMED`); `sideways_candidates` was
        folded into `candidates` and is dropped."""
        return load(cls, raw, "the case study settings", {**RENAMED, "sideways_candidates": None})


SETTING_BOUNDS = {
    "random_episodes": RECORD_EPISODES,
    "stage_episodes": RECORD_EPISODES,
    "labels": Bound(
        DiscriminatorConfig().min_labels,
        100_000,
        "a discriminator is fitted on them; each is a label the scripted person gives",
    ),
    "primitive_steps": PPO_STEPS,
    "task_steps": PPO_STEPS,
    "task_decisions": PPO_STEPS,
    "candidates": CANDIDATES,
    "task_candidates": CANDIDATES,
    "demonstrations": DEMONSTRATIONS,
    "task_rounds": ROUNDS,
    "judge_pairs": PAIRS,
    "eval_episodes": EVAL_EPISODES,
    "validation_episodes": EVAL_EPISODES,
    "feedback_episodes": EVAL_EPISODES,
}
"""The range of each whole-number setting of `--set`, with its reason."""


RENAMED = {"land_steps": "task_steps", "land_rounds": "task_rounds", "stabilize_episodes": "stage_episodes"}
"""Settings by their old names, which stored runs and `--set` may still use: generic settings
speak of the task and the stages, not of one env's task."""


def current_names(settings: dict[str, Any], where: str) -> dict[str, Any]:
    """`settings` with old names (`RENAMED`) under their new ones; both at once is refused."""
    out = {RENAMED.get(k, k): v for k, v in settings.items()}
    if len(out) < len(settings):
        both = sorted(k for k in settings if k in RENAMED and RENAMED[k] in settings)
        raise PrimerError(f"{where} sets {both[0]} and {RENAMED[both[0]]}, one setting by two names")
    return out


def parse_settings(items: list[str]) -> dict[str, int | float]:
    """`FIELD=VALUE` items (`--set task_steps=1000000`) as overrides of the case study's number
    settings (the seed has its own option); a field that is not one, or a value out of its
    range, is refused."""
    numbers = {
        f.name: int if f.type in (int, "int") else float
        for f in fields(CaseStudyConfig)
        if f.type in (int, float, "int", "float") and f.name != "seed"
    }
    chances = {"enough", "mistake", "label_noise"}
    out: dict[str, int | float] = {}
    for item in items:
        key, eq, text = item.partition("=")
        key = RENAMED.get(key.strip(), key.strip())
        if not eq or key not in numbers:
            raise PrimerError(
                f"--set takes FIELD=VALUE with FIELD one of {', '.join(sorted(numbers))}; got {item!r}"
            )
        kind = numbers[key]
        try:
            value = whole_number(text) if kind is int else decimal_number(text)
        except ValueError:
            what = "a whole number" if kind is int else "a number"
            raise PrimerError(f"--set {key} takes {what}, not {quoted(text, 40)}") from None
        if key in out:
            raise PrimerError(f"--set {key} is given twice")
        if key in chances:
            if not 0 <= value <= 1:
                raise PrimerError(f"--set {key} takes a number in [0, 1], not {quoted(text, 40)}")
        else:
            SETTING_BOUNDS[key].check(f"--set {key}", value)
        out[key] = value
    return out


def find_study(name: str) -> Study:
    """The case study of that name, from the env kits."""
    from core.envs.kits import known_kits

    studies = {s.name: s for k in known_kits() for s in studies_of(k)}
    if name not in studies:
        raise PrimerError(f"no case study {name!r} (there are: {', '.join(sorted(studies)) or 'none'})")
    return studies[name]


def study_names() -> list[str]:
    from core.envs.kits import known_kits

    return sorted(s.name for k in known_kits() for s in studies_of(k))


def studies_of(kit: Any) -> tuple[Study, ...]:
    """A kit's case studies: `case_studies()` where it offers several, else its `case_study()`;
    one that sets a setting `CaseStudyConfig` does not have is refused."""
    several = getattr(kit, "case_studies", None)
    if callable(several):
        found = tuple(several())
    else:
        one = kit.case_study()
        found = (one,) if one is not None else ()
    known = {f.name for f in fields(CaseStudyConfig)}
    for study in found:
        if bad := sorted(set(study.settings) - known):
            raise PrimerError(f"case study {study.name!r} sets unknown settings: {', '.join(bad)}")
    return found


def study_config(study: Study, **overrides: Any) -> CaseStudyConfig:
    """The settings a study runs with: the defaults, its own, then `overrides`."""
    return CaseStudyConfig(**(study.settings | overrides))


def env_study_config(env_id: str) -> CaseStudyConfig:
    """The settings of the first case study on this env, else the defaults: the budgets the
    app's training dialogs offer."""
    for name in study_names():
        study = find_study(name)
        if study.env_id == env_id:
            return study_config(study)
    return CaseStudyConfig()


def _job_for(ws: Workspace, name: str) -> Job | None:
    jobs = [j for j in list_jobs(ws) if j.name == name and j.kind in kinds()]
    return jobs[-1] if jobs else None


def ensure_job(ws: Workspace, name: str, kind: str, start: Callable[[], Job]) -> Job:
    """The job that makes primitive `name`: the running one, a resumed failed one, or `start()`."""
    job = _job_for(ws, name)
    if job is not None and job.kind == kind and job.state != "done":
        return resume_checked(ws, job.id) if job.state in ("failed", "cancelled") else job
    return start()


def wait_done(ws: Workspace, job: Job, phase: str, progress: Progress) -> Job:
    """Wait for `job`, reporting its progress as `phase`; an error unless it finished."""
    job = wait_job(ws, job.id, on_update=lambda j: progress(phase, j.step, max(j.total, 1)))
    if job.state != "done":
        raise PrimerError(
            f"{phase}: job {job.id} {job.state}: {job.error.splitlines()[0] if job.error else ''}"
        )
    return job


class CaseStudy:
    def __init__(self, ws: Workspace, cfg: CaseStudyConfig, progress: Progress, study: Study) -> None:
        self.ws, self.cfg, self.progress, self.study = ws, cfg, progress, study
        self.phases: list[dict[str, Any]] = []

    def _phase(self, name: str, t0: float, **figures: Any) -> None:
        self.phases.append({"phase": name, "seconds": round(time.monotonic() - t0, 1), **figures})

    # -- labels and discriminators ---------------------------------------------------

    def labels_for(self, goal: str, episodes: range | None) -> dict[str, Any]:
        preset = self.study.preset(goal)
        if goal not in {g.name for g in list_goals(self.ws)}:
            add_goal_from_preset(self.ws, goal, preset)
        ignore = goal_ignore(self.ws, goal)
        have = label_counts(self.ws, goal)["total"]
        extra_random = False
        if episodes is not None and int(
            candidates(self.ws, goal, load_preset(preset), episodes).truth.sum()
        ) < (self.cfg.labels // 4):
            episodes, extra_random = None, True  # the stabilize episodes lack positives: add random ones
        if have < self.cfg.labels and goal in self.cfg.suggested:
            label_suggested(
                self.ws,
                goal,
                preset,
                self.cfg.labels - have,
                seed=self.cfg.seed + 1,
                ignore=ignore,
                episodes=episodes,
                noise=self.cfg.label_noise,
            )
        elif have < self.cfg.labels:
            label_auto(
                self.ws,
                goal,
                preset,
                self.cfg.labels - have,
                seed=self.cfg.seed + 1,
                episodes=episodes,
                noise=self.cfg.label_noise,
            )
        return {"labels": label_counts(self.ws, goal)["total"], "random_episodes_added": extra_random}

    def discriminator(self, goal: str) -> float:
        if not any(d.goal == goal for d in list_discriminators(self.ws)):
            # The goal's own settings: what it ignores, whose range it trusts.
            job = submit_discriminator(self.ws, discriminator_spec(self.ws, goal))
            wait_done(self.ws, job, f"discriminator {goal}", self.progress)
        return float(get_discriminator_info(self.ws, goal).metrics["accuracy"])

    def start_primitive(self, name: str) -> Job | None:
        if name in {p.name for p in list_primitives(self.ws)}:
            return None

        def submit() -> Job:
            spec = goal_primitive_spec(self.ws, name, self.study.primitives[name], self.cfg.primitive_steps)
            ppo = PPOConfig.from_json(spec.ppo.to_json() | self.cfg.ppo)  # absorbing, gamma: the goal's
            spec = replace(spec, ppo=ppo, candidates=self.cfg.candidates)
            if self.study.ends_at_goal:  # an option, trained from where the one before it ends
                spec = replace(spec, ends=GoalEnd(), after=self.study.after.get(name))
            return submit_goal_primitive(self.ws, spec)

        return ensure_job(self.ws, name, GoalPrimitiveSpec.kind, submit)

    def finish_primitive(self, name: str, job: Job | None) -> dict[str, Any]:
        if job is not None:
            wait_done(self.ws, job, f"primitive {name}", self.progress)
        prim = get_primitive(self.ws, name)
        report = evaluate(self.ws, name, EvalConfig(episodes=min(50, self.cfg.eval_episodes)))
        n = prim.candidates
        return {
            "primitive": name,
            "ppo_steps": prim.steps * n,
            "train_seconds": round(prim.seconds),
            "hold_rate": report.hold.mean,
            "hold_rate_ci95": list(report.hold.ci95),
        }

    # -- the phases -------------------------------------------------------------------

    def iterations(self) -> None:
        cfg, study = self.cfg, self.study
        t0 = time.monotonic()
        random_eps = [e for e in list_episodes(self.ws) if e.source == "record" and e.policy == "random"]
        if len(random_eps) < cfg.random_episodes:
            record(self.ws, cfg.random_episodes - len(random_eps), seed=cfg.seed + len(random_eps))
        self._phase("random episodes", t0, episodes=cfg.random_episodes)
        jobs: dict[str, Job | None] = {}
        finished: set[str] = set()
        for k, stage in enumerate(study.stages):
            t0 = time.monotonic()
            span = self.record_for(stage, k) if stage.on else None
            labelled = {g: self.labels_for(g, span) for g in stage.goals}
            acc = {g: self.discriminator(g) for g in stage.goals}
            extra: dict[str, Any] = {}
            if stage.on:
                extra["random_episodes_added"] = {g: s["random_episodes_added"] for g, s in labelled.items()}
            self._phase(
                f"labels {', '.join(stage.goals)}",
                t0,
                labels=sum(s["labels"] for s in labelled.values()),
                accuracy=acc,
                **extra,
            )
            t0 = time.monotonic()
            for n in [n for n, g in study.primitives.items() if g in stage.goals]:
                before = study.after.get(n)  # its starts are where that one ends: it is needed first
                if before is not None and before in jobs and before not in finished:
                    self._phase(f"primitive {before}", t0, **self.finish_primitive(before, jobs[before]))
                    finished.add(before)
                    t0 = time.monotonic()
                jobs[n] = self.start_primitive(n)
            # A later stage labels on episodes of this primitive: it is needed before that stage.
            later = [s.on for s in study.stages[k + 1 :] if s.on in jobs and s.on not in finished]
            for name in later:
                assert name is not None
                self._phase(f"primitive {name}", t0, **self.finish_primitive(name, jobs[name]))
                finished.add(name)
        t0 = time.monotonic()
        for name in [n for n in jobs if n not in finished]:
            self._phase(f"primitive {name}", t0, **self.finish_primitive(name, jobs[name]))
            t0 = time.monotonic()

    def record_for(self, stage: Stage, k: int) -> range:
        """Episodes of the stage's primitive (recorded once), as a range of episode ids: after
        its chain where it was trained after another (each option of it to its goal, then it to
        the episode's end), else from the env's start."""
        assert stage.on is not None
        chain = chain_of(self.ws, stage.on)
        policy: Any = (
            ChainPolicy(chain_runs(self.ws, chain)) if len(chain) > 1 else load_policy(self.ws, stage.on)
        )
        mine = [e for e in list_episodes(self.ws) if e.policy == policy.name]
        if len(mine) < self.cfg.stage_episodes:
            record(self.ws, self.cfg.stage_episodes - len(mine), seed=self.cfg.seed + 200 * k, policy=policy)
        mine = [e for e in list_episodes(self.ws) if e.policy == policy.name]
        return range(mine[0].id, mine[-1].id + 1)

    def demonstrations(self) -> None:
        from core.feedback.previews import parse_menu
        from core.feedback.scripted_demonstrator import run_scripted

        t0 = time.monotonic()
        who = self.study.demo_who
        done = [d for d in list_demos(self.ws) if d.who == who and d.state == "ended"]
        need = self.cfg.demonstrations - len(done)
        if need > 0:
            items = [*self.study.primitives, *(f"repeat:{a}" for a in self.study.repeats)]
            menu = parse_menu(self.ws, items)
            run_scripted(
                self.ws,
                self.study.plan,
                menu,
                need,
                segment=self.study.segment,
                seed=10_000 + self.cfg.seed * 100 + len(done),
                progress=lambda k, n: self.progress("demonstrations", k, n),
                mistake=self.cfg.mistake,
            )
        demos = [d for d in list_demos(self.ws) if d.who == who and d.state == "ended"]
        self._phase(
            "demonstrations",
            t0,
            demonstrations=len(demos),
            succeeded=sum(d.success for d in demos),
            choices=sum(d.choices for d in demos),
            comparisons=len(list_comparisons(self.ws, ("demo",))),
        )

    def task(self) -> None:
        if self.study.task_over:
            self.task_over()
            return
        from core.jobs.kinds.reward_primitive import reward_primitive_spec, submit_reward_primitive
        from core.learn.ppo import task_ppo_config

        t0 = time.monotonic()
        task = self.study.task
        first = self.first_reward(("demo", "judge") if self.cfg.judge_pairs else ("demo",))
        if task not in {p.name for p in list_primitives(self.ws)}:
            ppo = PPOConfig.from_json(
                replace(task_ppo_config(self.ws.env_id), seed=self.cfg.seed).to_json() | self.cfg.ppo
            )
            job = ensure_job(
                self.ws,
                task,
                RewardPrimitiveSpec.kind,
                lambda: submit_reward_primitive(
                    self.ws,
                    replace(
                        reward_primitive_spec(self.ws, task, task, self.cfg.task_steps),
                        rounds=self.cfg.task_rounds,
                        judge_pairs=self.cfg.judge_pairs,
                        bc_init=True,
                        ppo=ppo,
                        feedback_episodes=self.cfg.feedback_episodes,
                        validation_episodes=self.cfg.validation_episodes,
                        teacher=self.study.teacher(self.cfg.mistake),
                        segment=self.study.segment,
                        candidates=self.cfg.task_candidates,
                        enough=self.cfg.enough,
                    ),
                ),
            )
            wait_done(self.ws, job, f"primitive {task}", self.progress)
        made = get_primitive(self.ws, task).config_as(TaskConfig)
        self._phase(
            f"primitive {task}",
            t0,
            ppo_steps=made.steps,
            reward_accuracy=first.metrics["accuracy"],
            judge_comparisons=len(list_comparisons(self.ws, ("judge",))),
            rounds=[r.to_json() for r in made.rounds],
            kept_round=made.kept_round,
            learners=made.learners,
            kept_learner=made.kept_candidate or 0,
        )

    def first_reward(self, sources: tuple[str, ...]) -> "RewardModelInfo":
        """The task's reward model as first learned from the comparisons of `sources` (learned
        now unless a run before this one did)."""
        from core.learn.reward_model import (
            RewardConfig,
            get_reward_model_info,
            list_reward_models,
            train_reward_model,
        )

        task = self.study.task
        if not any(m.name == task for m in list_reward_models(self.ws)):
            train_reward_model(self.ws, task, RewardConfig(sources=sources, seed=self.cfg.seed))
        return get_reward_model_info(self.ws, task, 1)

    def task_over(self) -> None:
        """The task as a policy over the study's primitives, on the reward learned from the
        demonstrations' comparisons (one PPO run: its decisions are whole runs of them)."""
        t0 = time.monotonic()
        task = self.study.task
        first = self.first_reward(("demo",))
        if task not in {p.name for p in list_primitives(self.ws)}:
            ppo = PPOConfig.from_json(replace(OVER_PPO, seed=self.cfg.seed).to_json() | self.cfg.ppo)

            def submit() -> Job:
                spec = over_primitive_spec(
                    self.ws, task, self.study.task_over, "reward", task, self.cfg.task_decisions
                )
                return submit_over_primitive(self.ws, replace(spec, segment=self.study.segment, ppo=ppo))

            job = ensure_job(self.ws, task, OverPrimitiveSpec.kind, submit)
            wait_done(self.ws, job, f"primitive {task}", self.progress)
        made = get_primitive(self.ws, task).config_as(OverConfig)
        self._phase(
            f"primitive {task}",
            t0,
            ppo_steps=made.env_steps,
            decisions=made.steps,
            menu=list(made.menu),
            reward_accuracy=first.metrics["accuracy"],
        )

    def bc(self) -> None:
        from core.learn.cloning import train_bc

        t0 = time.monotonic()
        if "bc" not in {p.name for p in list_primitives(self.ws)}:
            train_bc(self.ws, "bc", seed=self.cfg.seed)
        self._phase("behavioural cloning", t0)

    def evaluate(self) -> dict[str, "FinalEvaluation"]:
        out = {}
        for name in (self.study.task, "bc"):
            self.progress(f"evaluate {name}", 0, 1)
            r = evaluate_both(self.ws, name, EvalConfig(episodes=self.cfg.eval_episodes))
            out[name] = FinalEvaluation(r.judged, r.both.judged, r.ret, r.episode_length)
            self.progress(f"evaluate {name}", 1, 1)
        return out


@dataclass(frozen=True)
class FinalEvaluation:
    """A primitive at the end of a study, on unseen seeds: its most likely actions and sampled."""

    success: Success
    success_sampled: Success
    ret: Mean
    episode_length: float

    def to_json(self) -> dict[str, Any]:
        return {
            "success": dump(self.success),
            "success_sampled": dump(self.success_sampled),
            "return": dump(self.ret),
            "episode_length": self.episode_length,
        }


@dataclass(frozen=True)
class StudyFeedback:
    """What the scripted person gave: labels, demonstration choices and judged pairs."""

    labels: int
    demonstration_choices: int
    judged_pairs: int


@dataclass(frozen=True)
class CaseStudyReport:
    """A whole case study: each phase's figures as it ran, the feedback given, and the task
    primitive and behavioural cloning evaluated (`final`, by primitive)."""

    seed: int
    phases: tuple[dict[str, Any], ...]
    study: str
    task: str
    labels_per_goal: dict[str, int]
    demonstrations: int
    comparisons: dict[str, int]
    """Comparisons stored, by source (demo, judge, rule)."""
    feedback: StudyFeedback
    final: dict[str, FinalEvaluation]
    wall_seconds: int

    def to_json(self) -> dict[str, Any]:
        """As `primer casestudy --json` prints it: each evaluated primitive under its name."""
        out = {
            f.name: dump(getattr(self, f.name))
            for f in fields(self)
            if f.name not in ("final", "wall_seconds")
        }
        return (
            out | {name: e.to_json() for name, e in self.final.items()} | {"wall_seconds": self.wall_seconds}
        )


def run_casestudy(
    ws: Workspace, cfg: CaseStudyConfig, progress: Progress, study: Study, slots: int | None = 2
) -> CaseStudyReport:
    """The whole study; `slots` jobs at a time (two cores: two; None: the workspace's setting)."""
    if ws.env_id != study.env_id:
        raise PrimerError(f"the {study.name} case study needs a {study.env_id} workspace, not {ws.env_id}")
    check_settings(ws, cfg, study)
    with overridden(slots=slots), command_cluster(job_settings(ws)):
        try:
            return _run(ws, cfg, progress, study)
        except PrimerError as exc:
            # What the run made before it stopped is stored; a user should know it is not lost.
            raise PrimerError(
                f"{exc} (the case study stopped there; what it made is kept in {ws.root}, and once"
                " that is mended, running it again on that folder resumes from there)"
            ) from None


def stored_casestudy(ws: Workspace) -> tuple[str, dict[str, Any]] | None:
    """The case study run a workspace holds (its name and settings), None when it holds none, or
    a `PrimerError` when what is stored is not what a run wrote."""
    rows = ws.query("SELECT value FROM meta WHERE key = 'casestudy'")
    if not rows:
        return None
    try:
        theirs = stored_loads(rows[0]["value"])
        settings = current_names(dict(theirs["settings"]), f"{ws.root}: the stored case study")
        name = theirs["study"]
        if not isinstance(name, str) or not all(isinstance(k, str) for k in settings):
            raise TypeError
    except (ValueError, TypeError, KeyError, RecursionError):
        raise PrimerError(
            f"{ws.root}: the stored case study settings are damaged; run the case study in another folder"
        ) from None
    return name, settings


def check_settings(ws: Workspace, cfg: CaseStudyConfig, study: Study) -> None:
    """A workspace holds one case study run: its name and settings are stored when it starts and
    must match when it resumes, as a resume at other budgets would mix two runs' models."""
    mine = {"study": study.name, "settings": json.loads(json.dumps(asdict(cfg)))}
    stored = stored_casestudy(ws)
    if stored is None:
        with ws.transaction() as conn:
            conn.execute("INSERT INTO meta VALUES ('casestudy', ?)", (json.dumps(mine),))
        return
    their_study, their_settings = stored
    if their_study != study.name:
        raise PrimerError(
            f"{ws.root} holds the {their_study} case study, not {study.name}; use another folder"
        )
    # Settings added since the run started are not compared: it ran before they existed.
    changed = [
        k
        for k in sorted(their_settings.keys() & mine["settings"].keys())
        if their_settings[k] != mine["settings"][k]
    ]
    if changed:
        what = ", ".join(f"{k} {their_settings[k]} now {mine['settings'][k]}" for k in changed)
        raise PrimerError(
            f"{ws.root} holds a {study.name} case study run at other settings ({what}); "
            "resume it with its own or use another folder"
        )


def _run(ws: Workspace, cfg: CaseStudyConfig, progress: Progress, study: Study) -> CaseStudyReport:
    t0 = time.monotonic()
    cs = CaseStudy(ws, cfg, progress, study)
    cs.iterations()
    cs.demonstrations()
    cs.task()
    cs.bc()
    final = cs.evaluate()
    comps = {s: len(list_comparisons(ws, (s,))) for s in ("demo", "judge", "rule")}
    labels = {g: label_counts(ws, g)["total"] for g in study.goals}
    return CaseStudyReport(
        seed=cfg.seed,
        phases=tuple(cs.phases),
        study=study.name,
        task=study.task,
        labels_per_goal=labels,
        demonstrations=cfg.demonstrations,
        comparisons=comps,
        feedback=StudyFeedback(
            labels=sum(labels.values()),
            demonstration_choices=sum(d.choices for d in list_demos(ws) if d.who == study.demo_who),
            judged_pairs=comps["judge"],
        ),
        final=final,
        wall_seconds=round(time.monotonic() - t0),
    )
