"""The PPO job that turns a goal's discriminator into a behavioral primitive (kind "ppo").

Each of `candidates` PPO runs (seeds `seed`, `seed + 1`, ...) is a unit of work of its own,
checkpointed every `checkpoint_every` steps in its own folder, so they run side by side on Ray
and a resumed job trains only the remaining steps of each; the job keeps the run its goal's
discriminator scores best on validation seeds (`core.feedback.selection.hold_score`). Each is
scored, and the kept one stored, with its action distribution sharpened by the spec's
temperature (`core.learn.temperature`). A cancel stops every run at its next env step and
checkpoints it first.
"""

import time
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from core.common.errors import PrimerError
from core.common.seeds import option_start_seed
from core.envs.env import EnvRef, validate_env
from core.feedback.selection import both_ways, hold_score
from core.jobs.kinds.training import train_ppo
from core.jobs.queue import enqueue
from core.jobs.record import Job
from core.jobs.registry import check_free_name
from core.jobs.spec import JobKind, JobSpec
from core.jobs.work import Work, WorkContext, load_shipped, pack_dir
from core.learn.discriminator import (
    Discriminator,
    DiscriminatorInfo,
    get_discriminator_info,
    load_discriminator,
)
from core.learn.goal_options import option_of
from core.learn.option_chain import MAX_CHAIN, chain_of, not_an_option
from core.learn.option_starts import DEFAULT_START_RUNS, option_end_starts
from core.learn.option_training import EndsAsOption
from core.learn.policy_store import load_ppo
from core.learn.ppo import CANDIDATES, DEFAULT_CANDIDATES, PPOConfig, PPORun, make_vec_env
from core.learn.primitive_config import Candidate, GoalConfig, check_after, without_none
from core.learn.primitives import register_primitive
from core.learn.reward_wrapper import DiscriminatorReward
from core.learn.start_states import StartState
from core.learn.temperature import GOAL_TEMPERATURE, check_temperature, sharpen
from core.store.goals import get_goal
from core.store.option_ends import GoalEnd
from core.store.workspace import Workspace

if TYPE_CHECKING:
    from core.jobs.context import JobContext


@dataclass(frozen=True)
class GoalPrimitiveSpec(JobSpec):
    """Train primitive `primitive` by PPO on the reward of goal `goal`'s discriminator."""

    kind: ClassVar[str] = "ppo"
    primitive: str
    """The new primitive's name."""
    goal: str
    """The goal whose discriminator pays the reward."""
    disc_version: int
    """The discriminator's version (the latest when the job was submitted)."""
    steps: int
    """PPO env steps of each candidate."""
    candidates: int = DEFAULT_CANDIDATES
    """PPO runs with consecutive seeds; the best by its goal's discriminator is kept."""
    ppo: PPOConfig = field(default_factory=PPOConfig)
    """PPO settings (`absorbing` the goal's, as `goal_primitive_spec` states it)."""
    seconds_before: float = 0.0
    """Training time spent before this job (added to the primitive's)."""
    cpus: int = 1
    ends: GoalEnd | None = None
    """Run as an option, the primitive ends at its goal by this rule (None: a fixed number of
    steps); stored with it (`core.store.option_ends`)."""
    as_option: bool = True
    """With `ends`: each training episode ends where the option would, at its goal or its cap
    (`core.learn.option_training`); False: whole episodes, as a fixed-length primitive trains."""
    temperature: float = GOAL_TEMPERATURE
    """Each candidate's action distribution is sharpened by this after its PPO run, before it is
    scored and kept (`core.learn.temperature`; 1 keeps it as PPO left it)."""
    after: str | None = None
    """Train from the states where this primitive, run as its option, ends at its goal (a
    curriculum: `core.learn.option_starts`); None: from the env's own start."""
    after_share: float = 1.0
    """With `after`: the share of training episodes that start there; the rest start as the env
    does."""

    def __post_init__(self) -> None:
        # Checked on every spec, a stored one that a resume reads back too.
        self.ppo.check_steps(self.steps)
        CANDIDATES.check("candidates", self.candidates)
        check_temperature("temperature", self.temperature)
        check_after(self.after, self.after_share)
        if self.after == self.primitive:
            raise PrimerError(f"{self.after!r} cannot start where it ends itself")

    def total(self) -> int:
        return self.ppo.steps_run(self.steps) * self.candidates

    def checkpoints(self) -> dict[str, PPORun]:
        return {
            candidate_folder(i): PPORun(replace(self.ppo, seed=self.ppo.seed + i), self.steps)
            for i in range(self.candidates)
        }

    def check_inputs(self, ws: Workspace) -> None:
        """Its discriminator is there and its files read back checked: a damaged `spec.json` is
        named in the workspace now, not in a job's copy after it started; the primitive it
        starts after ends at its goal."""
        load_discriminator(ws, self.goal, self.disc_version)
        chain = chain_of(ws, self.after) if self.after is not None else []
        if len(chain) >= MAX_CHAIN:
            raise PrimerError(
                f"{self.after!r} ends a chain of {len(chain)} primitives already: a curriculum holds"
                f" at most {MAX_CHAIN}"
            )
        for name in chain:
            if option_of(ws, name) is None:
                raise not_an_option(name)

    @classmethod
    def from_json(cls, raw: Any) -> "GoalPrimitiveSpec":
        """A stored spec; one stored before the temperature existed ran, and resumes, as PPO left
        its policy (1), not with today's default."""
        if isinstance(raw, dict) and "temperature" not in raw:
            raw = {**raw, "temperature": 1.0}
        if isinstance(raw, dict) and "as_option" not in raw:  # stored before: whole episodes
            raw = {**raw, "as_option": False}
        return super().from_json(raw)


def goal_primitive_spec(ws: Workspace, name: str, goal: str, steps: int) -> GoalPrimitiveSpec:
    """Primitive `name` trained on goal `goal`'s latest discriminator for `steps` PPO steps a
    candidate, as it starts: the goal's absorbing end (None: the default for its features, decided
    when it runs) and discount (unset: PPO's), every other field the spec's default.
    Change fields by name (the PPO settings from `spec.ppo`, so the goal's end stays stated),
    then `submit_goal_primitive`."""
    version = get_discriminator_info(ws, goal).version
    g = get_goal(ws, goal)
    ppo = replace(PPOConfig(), absorbing=g.absorbing)
    ppo = ppo if g.gamma is None else replace(ppo, gamma=g.gamma)
    return GoalPrimitiveSpec(primitive=name, goal=goal, disc_version=version, steps=steps, ppo=ppo)


def submit_goal_primitive(ws: Workspace, spec: GoalPrimitiveSpec) -> Job:
    """Queue the job of `spec` after the checks its run would meet too late: the name is free
    (no primitive and no job training one) and the discriminator's version is there."""
    check_free_name(ws, spec.primitive)
    spec.check_inputs(ws)
    return enqueue(ws, spec, spec.primitive)


def candidate_unit(
    w: WorkContext,
    env: EnvRef,
    disc_files: dict[str, bytes],
    info: DiscriminatorInfo,
    features: str,
    cfg: PPOConfig,
    steps: int,
    score: bool,
    temperature: float = 1.0,
    starts: list[StartState] | None = None,
    share: float = 0.0,
    end: GoalEnd | None = None,
) -> dict[str, Any]:
    """One candidate's PPO run to `steps`, `share` of its episodes from `starts`, then (if
    `score`) its score on validation seeds, both ways, sharpened by `temperature` as it would be
    kept (its checkpoint stays as PPO left it, so a resumed run goes on from PPO's own policy).
    With `end`, each training episode ends where the option would (`EndsAsOption`)."""
    disc = load_shipped(disc_files, lambda folder: Discriminator(None, info, folder))
    disc.temperature = cfg.reward_temperature
    absorbing = cfg.absorbing_for(features)
    horizon = validate_env(env.env_id, env.env_kwargs).max_episode_steps or 1000
    envs: Any = make_vec_env(env.env_id, env.env_kwargs, cfg, starts, share if starts else None)
    if end is not None:
        envs = EndsAsOption(envs, end, disc, features == "obs+action")
    venv = DiscriminatorReward(
        envs,
        disc,
        absorbing=absorbing,
        gamma=cfg.gamma,
        horizon=horizon,
        log_floor=cfg.prob_floor if cfg.reward == "log_prob" else None,
    )
    model = train_ppo(w, venv, cfg, steps)
    venv.close()
    out: dict[str, Any] = {"steps": int(model.num_timesteps)}
    if score and not w.cancel_requested:
        out |= both_ways(lambda policy: hold_score(env, policy, disc), sharpen(model, temperature))
    return out


def candidate_folder(i: int) -> str:
    # Candidate 0 keeps the plain `checkpoint` folder, so a one-candidate job looks as before.
    return "checkpoint" if i == 0 else f"checkpoint-{i}"


@dataclass(frozen=True)
class GoalPrimitiveResult:
    """The primitive the job registered (None: it stopped first) and the PPO steps it took; with
    candidates, each one's score and the seed kept."""

    primitive: str | None
    steps: int
    seconds: float | None = None
    candidates: tuple[Candidate, ...] | None = None
    chosen_seed: int | None = None

    def to_json(self) -> dict[str, Any]:
        return without_none(self)


def run(ctx: "JobContext", spec: GoalPrimitiveSpec) -> GoalPrimitiveResult:
    cfg, n = spec.ppo, spec.candidates
    info = get_discriminator_info(ctx.ws, spec.goal, spec.disc_version)
    features = get_goal(ctx.ws, spec.goal).features
    env = EnvRef(ctx.ws.env_id, ctx.ws.env_kwargs)
    disc_files = pack_dir(ctx.ws.folder(info.path))
    t0 = time.monotonic()
    starts = None  # the same states for every candidate: where the earlier option ends
    if spec.after is not None:
        first = option_start_seed(cfg.seed)
        starts = option_end_starts(
            ctx.ws, spec.after, DEFAULT_START_RUNS, first, stop=lambda: ctx.cancel_requested
        )
        if starts is None:  # cancelled while it ran the option: nothing was trained
            return GoalPrimitiveResult(None, 0)
    t, share = spec.temperature, spec.after_share
    works = [
        Work(
            candidate_unit,
            (
                env,
                disc_files,
                info,
                features,
                replace(cfg, seed=cfg.seed + i),
                spec.steps,
                n > 1,
                t,
                starts,
                share,
                spec.ends if spec.as_option else None,
            ),
            candidate_folder(i),
            cfg.steps_run(spec.steps),
            spec.cpus,
        )
        for i in range(n)
    ]
    outs = ctx.executor.run(ctx, works)
    if ctx.cancel_requested:
        return GoalPrimitiveResult(None, sum(o["steps"] for o in outs if o))
    scores = [float(o["score"]) for o in outs] if n > 1 else []
    for i, s in enumerate(scores):
        ctx.progress(spec.total(), spec.total(), force=True, candidate=i, seed=cfg.seed + i, score=s)
    best = int(np.argmax(scores)) if scores else 0
    seconds = time.monotonic() - t0 + spec.seconds_before
    candidates: tuple[Candidate, ...] = ()  # none for one candidate: nothing was scored
    if n > 1:
        candidates = tuple(
            Candidate(cfg.seed + i, s, float(o["most_likely"]), float(o["sampled"]))
            for i, (s, o) in enumerate(zip(scores, outs, strict=True))
        )
    config = GoalConfig(
        ppo=replace(cfg, seed=cfg.seed + best),
        steps=spec.steps,
        goal=spec.goal,
        discriminator_version=info.version,
        candidates=candidates if n > 1 else None,
        ends=spec.ends,
        as_option=spec.as_option if spec.ends else None,
        temperature=spec.temperature,
        after=spec.after,
        after_share=spec.after_share if spec.after else None,
    )
    model = sharpen(load_ppo(ctx.dir / works[best].folder), spec.temperature)
    ctx.check_owned()  # still this runner's job: else nothing is stored
    prim = register_primitive(
        ctx.ws,
        model,
        name=spec.primitive,
        kind="goal",
        goal=spec.goal,
        disc_id=info.id,
        job_id=ctx.job.id,
        config=config,
        steps=int(outs[best]["steps"]),
        seconds=seconds,
    )
    return GoalPrimitiveResult(
        primitive=prim.name,
        steps=prim.steps,
        seconds=round(seconds, 1),
        candidates=candidates or None,
        chosen_seed=cfg.seed + best if n > 1 else None,
    )


KIND = JobKind(GoalPrimitiveSpec, run, GoalPrimitiveResult, makes_primitive=True)
