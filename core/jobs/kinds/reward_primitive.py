"""The PPO job on a learned reward model, in rounds (Christiano et al. 2017; Ibarz et al. 2018)
(kind "preference"); on the env's own reward with `true_reward`.

Each round trains PPO for `steps / rounds` env steps on the current reward model; then, if
feedback is on, rolls out the learner, has the scripted judge compare `judge_pairs` pairs of
its segments (`core.feedback.learner_judge`), refits the reward model on every enabled source, and swaps it
into the running PPO. With `bc_init` PPO starts from a policy cloned from the demonstrations.
Each round logs the reward model's held-out accuracy and the policy's success rate on
validation seeds; the round whose policy did best there is the one kept (a person would keep
the round that looked best). A resumed job continues after its last finished round.

The PPO learner is an actor that lives across the rounds (`RoundLearner`): in the job's
process, or in a Ray worker; the job's process judges, refits and validates in between.
"""

import json
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from stable_baselines3 import PPO

from core.common.errors import PrimerError
from core.common.fileio import MAX_JSON_FILE, read_bounded, write_bytes_atomic
from core.common.jsonl import stored_loads
from core.common.numbers import is_finite, is_int
from core.common.seeds import VALIDATION_SEED_BASE, feedback_seed
from core.common.text import shown
from core.common.typed_json import load
from core.envs.env import EnvRef, validate_env
from core.feedback.learner_judge import (
    QUERIES,
    RULE,
    by_disagreement,
    demonstrated_segments,
    judge,
    learner_segments,
    make_teacher,
    rule_pairs,
    store_judged,
    store_pairs,
    success_rate,
)
from core.feedback.selection import objective_of
from core.jobs.kinds.training import PPOProgress
from core.jobs.queue import enqueue
from core.jobs.record import Job
from core.jobs.registry import check_free_name
from core.jobs.spec import JobKind, JobSpec
from core.jobs.work import Actor, WorkContext, keep_rng, load_shipped, pack_dir, replace_dir, unpack_dir
from core.learn.evaluation import EvalConfig, run_episodes
from core.learn.limits import PAIRS, ROUNDS
from core.learn.policy_store import load_ppo, save_policy
from core.learn.ppo import CANDIDATES, PPOConfig, make_vec_env, ppo_kwargs, task_ppo_config
from core.learn.primitive_config import Round, TaskConfig, without_none
from core.learn.primitives import PrimitivePolicy, register_primitive
from core.learn.reward_model import (
    RewardConfig,
    RewardModelInfo,
    get_reward_model_info,
    load_reward_model,
    read_reward_model,
    train_reward_model,
)
from core.learn.reward_wrapper import LearnedReward
from core.learn.start_states import StartState, demonstration_starts
from core.store.demonstrations import list_demos
from core.store.episodes import load_rollout
from core.store.workspace import Workspace, read_npz, write_npz_atomic

if TYPE_CHECKING:
    from core.jobs.context import JobContext


SELECT_BY = ("success", "reward")


@dataclass(frozen=True)
class RewardPrimitiveSpec(JobSpec):
    """Train primitive `primitive` by PPO on reward model `reward`, in rounds of feedback."""

    kind: ClassVar[str] = "preference"
    primitive: str
    """The new primitive's name."""
    steps: int
    """PPO env steps in all."""
    reward: str = ""
    """The reward model it learns from (empty with `true_reward`)."""
    reward_version: int | None = None
    """The reward model's version it starts from (the latest when submitted)."""
    true_reward: bool = False
    """Learn from the env's own reward instead (the reward-engineering anchor, no feedback)."""
    rounds: int = 1
    """Rounds of training, each ended by validation and (if any) feedback."""
    judge_pairs: int = 0
    """Pairs of the learner's segments the scripted judge compares after each round but the last."""
    rule_pairs: int = 0
    """Pairs made by rule (demonstrated against learner segments) after each round but the last."""
    bc_init: bool = False
    """Start PPO from a policy cloned from the demonstrations."""
    reward_config: RewardConfig = field(default_factory=RewardConfig)
    """How the reward model is refitted after a round (the model's own settings when submitted)."""
    ppo: PPOConfig = field(default_factory=PPOConfig)
    """PPO settings."""
    feedback_episodes: int = 20
    """Learner episodes rolled out for the judge's segments each round."""
    segment: int = 20
    """Steps of a judged segment."""
    validation_episodes: int = 20
    """Validation episodes each round (success on them picks the round kept)."""
    query: str = "random"
    """How the judged pairs are chosen: at random, or where the reward ensemble disagrees most."""
    teacher: dict[str, Any] = field(default_factory=dict)
    """The scripted judge's settings (`core.feedback.learner_judge.make_teacher`: mistake rate,
    look-ahead)."""
    stop_at: float | None = None
    """Stop after a round whose validation success reaches this fraction (None: never)."""
    candidates: int = 1
    """Learners trained one after another, from PPO seeds `seed`, `seed + 1`, ..., until one
    has a round whose validation success reaches `enough`; the best round of all is kept. Only
    the first is judged: the later ones train on the reward its feedback left, and cost no more
    of the person's time."""
    enough: float = 0.9
    """With `select_by` "success": the validation success after which no further learner is
    trained. With "reward": the fraction of the demonstrations' own learned value (under the
    reward model) that a round must reach, both ways, for none to be."""
    select_by: str = "success"
    """How the round kept (and `enough`) is judged. "success": a person watches each round's
    validation episodes (the env kit's success with the most likely actions, then the return).
    "reward": nobody watches; the reward model judges what the person's comparisons taught it,
    the learned value of the validation episodes, the worse of the most likely and sampled
    actions' (a policy that lands only one way is not kept)."""
    seconds_before: float = 0.0
    """Training time spent before this job (added to the primitive's)."""
    cpus: int = 1

    def __post_init__(self) -> None:
        self.ppo.check_steps(self.steps)
        CANDIDATES.check("learners", self.candidates)
        ROUNDS.check("rounds", self.rounds)
        PAIRS.check("judged pairs a round", self.judge_pairs)
        PAIRS.check("rule pairs a round", self.rule_pairs)
        if self.query not in QUERIES:
            raise PrimerError(f"the judge's pairs are chosen by {' or '.join(QUERIES)}, not {self.query!r}")
        if min(self.feedback_episodes, self.segment, self.validation_episodes, self.cpus) < 1:
            raise PrimerError("feedback and validation episodes, segment steps and cpus must be at least 1")
        if self.stop_at is not None and not 0.0 <= self.stop_at <= 1.0:
            raise PrimerError(f"stop_at is a success rate in [0, 1], not {self.stop_at}")
        if self.candidates < 1:
            raise PrimerError(f"a reward job trains at least one learner, not {self.candidates}")
        if not 0.0 <= self.enough <= 1.0:
            raise PrimerError(f"enough is a validation success rate in [0, 1], not {self.enough}")
        if self.select_by not in SELECT_BY:
            raise PrimerError(f"rounds are kept by {' or '.join(SELECT_BY)}, not {self.select_by!r}")
        if self.select_by == "reward" and self.true_reward:
            raise PrimerError("rounds on the env's own reward are kept by their success, not a reward model")
        if not self.true_reward and not self.reward:
            raise PrimerError("a reward primitive needs a reward model (or the env's own reward)")

    def total(self) -> int:
        return self.ppo.steps_run(self.steps) * self.candidates

    def check_inputs(self, ws: Workspace) -> None:
        """The reward model's version, and the demonstrations that cloning or starting along
        them need."""
        if not self.true_reward:  # its files read back checked, as the job will read them
            load_reward_model(ws, self.reward, self.reward_version)
        if (self.bc_init or self.ppo.demo_starts) and not has_demonstrations(ws):
            if self.true_reward:  # it never clones
                raise PrimerError("starting along the demonstrations needs a demonstration: `primer demo`")
            raise PrimerError(
                "starting from cloning or along the demonstrations needs a demonstration: `primer demo`"
                " (or --demo-starts 0 without --bc)"
            )


def has_demonstrations(ws: Workspace) -> bool:
    """Whether a saved demonstration has steps of its own (to clone, or to start along)."""
    return bool(ws.query("SELECT 1 FROM demonstrations WHERE episode_id IS NOT NULL AND choices > 0 LIMIT 1"))


def reward_primitive_spec(ws: Workspace, name: str, reward: str, steps: int) -> RewardPrimitiveSpec:
    """Primitive `name` trained on reward model `reward` for `steps` PPO steps, as it starts: the
    model's latest version and its own settings for the refits, the env kit's PPO settings for a
    task, every other field the spec's default. A front-end changes fields by name
    (`dataclasses.replace`) and hands the spec to `submit_reward_primitive`."""
    info = get_reward_model_info(ws, reward)
    return RewardPrimitiveSpec(
        primitive=name,
        steps=steps,
        reward=reward,
        reward_version=info.version,
        reward_config=RewardConfig.from_json(info.config),
        ppo=task_ppo_config(ws.env_id),
    )


def true_reward_primitive_spec(ws: Workspace, name: str, steps: int) -> RewardPrimitiveSpec:
    """Primitive `name` trained on the env's own reward, in rounds judged and kept like a learned
    reward's: the reward-engineering anchor, with no feedback at all."""
    return RewardPrimitiveSpec(primitive=name, steps=steps, true_reward=True, ppo=task_ppo_config(ws.env_id))


def submit_reward_primitive(ws: Workspace, spec: RewardPrimitiveSpec) -> Job:
    """Queue the job of `spec` after the checks its run would meet too late: the primitive's name
    is free, the reward model's version is there, and the demonstrations that cloning or
    starting along them need are."""
    check_free_name(ws, spec.primitive)
    spec.check_inputs(ws)
    return enqueue(ws, spec, spec.primitive)


class RoundLearner:
    """The PPO learner of a reward primitive, alive across rounds wherever it runs."""

    def __init__(
        self,
        w: WorkContext,
        env: EnvRef,
        cfg: PPOConfig,
        reward: tuple[RewardModelInfo, dict[str, bytes]] | None,
        starts: list[StartState] | None,
        bc: tuple[np.ndarray, np.ndarray] | None,
        resume: dict[str, bytes] | None,
        total: int,
    ) -> None:
        """`total`: the learner's PPO steps over all its rounds (its entropy schedule's span)."""
        self.w = w
        horizon = validate_env(env.env_id, env.env_kwargs).max_episode_steps or 1000
        envs = make_vec_env(env.env_id, env.env_kwargs, cfg, starts)
        self.venv: Any = envs
        if reward is not None:
            self.venv = LearnedReward(
                envs,
                _reward_model(*reward),
                absorbing=bool(cfg.absorbing if cfg.absorbing is not None else True),
                gamma=cfg.gamma,
                horizon=horizon,
            )
        tb = str(w.logs)
        self.cfg, self.total = cfg, total
        if resume is not None:
            unpack_dir(resume, w.dir / "resume")
            self.model = load_ppo(w.dir / "resume", env=self.venv, tensorboard_log=tb)
        else:
            self.model = PPO("MlpPolicy", self.venv, tensorboard_log=tb, **ppo_kwargs(cfg))
            if bc is not None:
                from core.learn.cloning import bc_model

                cloned = bc_model(env, bc[0], bc[1], cfg)
                self.model.policy.load_state_dict(cloned.policy.state_dict())

    def learn(self, until: int) -> int:
        if until > self.model.num_timesteps:
            self.model.learn(
                total_timesteps=until - self.model.num_timesteps,
                callback=PPOProgress(self.w, entropy=(self.cfg, self.total)),
                reset_num_timesteps=False,
                tb_log_name="preference",
            )
        return int(self.model.num_timesteps)

    def save(self) -> dict[str, bytes]:
        """The learner as it stands, optimizer and all (a round's checkpoint)."""
        folder = self.w.dir / "round"
        save_policy(self.model, folder, optimizer=True)
        return pack_dir(folder)

    def swap_reward(self, info: RewardModelInfo, files: dict[str, bytes]) -> None:
        self.venv.disc = _reward_model(info, files)

    def close(self) -> None:
        self.venv.close()


class LearnerProxy:
    """The round learner wherever it lives (this process, or a Ray actor), its methods typed:
    only here is the actor called by a method's name, and the names are `RoundLearner`'s own."""

    def __init__(self, actor: Actor) -> None:
        self.actor = actor

    def learn(self, until: int) -> int:
        return int(self.actor.call(RoundLearner.learn.__name__, until))

    def save(self) -> dict[str, bytes]:
        saved: dict[str, bytes] = self.actor.call(RoundLearner.save.__name__)
        return saved

    def swap_reward(self, info: RewardModelInfo, files: dict[str, bytes]) -> None:
        self.actor.call(RoundLearner.swap_reward.__name__, info, files)

    def close(self) -> None:
        """Ends the learner, then the actor that holds it."""
        self.actor.call(RoundLearner.close.__name__)
        self.actor.close()


def _reward_model(info: RewardModelInfo, files: dict[str, bytes]) -> Any:
    return load_shipped(files, lambda folder: read_reward_model(folder, info))


def _shipped(ws: Workspace, info: RewardModelInfo) -> tuple[RewardModelInfo, dict[str, bytes]]:
    return info, pack_dir(ws.folder(info.path))


ROUNDS_FILE = "rounds.json"
"""The job's progress through its learners and rounds, rewritten after each round."""


@dataclass(frozen=True)
class RoundsState:
    """The job's progress: learner `candidate` has finished `done` rounds; `rounds` holds every
    learner's rounds so far, `reward_version` the reward model as the feedback left it."""

    done: int
    rounds: tuple[Round, ...]
    reward_version: int | None
    candidate: int = 0

    def to_json(self) -> dict[str, Any]:
        return {
            "done": self.done,
            "candidate": self.candidate,
            "rounds": [r.to_json() for r in self.rounds],
            "reward_version": self.reward_version,
        }


def _save_state(ctx: "JobContext", state: RoundsState) -> None:
    write_bytes_atomic(ctx.dir / ROUNDS_FILE, json.dumps(state.to_json(), indent=2).encode())


def _read_state(path: Path, spec: "RewardPrimitiveSpec") -> RoundsState:
    """The job's progress as it saved it, every field the run goes on checked: a file changed
    outside Primer fails the job in one line instead of somewhere in the middle of a run."""

    def bad(why: str) -> PrimerError:
        return PrimerError(f"the job's progress {shown(str(path))} is damaged: {why}")

    try:
        state = stored_loads(read_bounded(path, MAX_JSON_FILE))
    except (OSError, ValueError, RecursionError) as exc:
        raise bad(shown(str(exc), 200)) from None
    if not isinstance(state, dict):
        raise bad("not a JSON object")
    state.setdefault("candidate", 0)
    rows = state.get("rounds")
    if not isinstance(rows, list) or len(rows) > spec.rounds * spec.candidates:
        raise bad(f"'rounds' must be a list of at most {spec.rounds * spec.candidates} rows")

    def whole(raw: dict[str, Any], key: str, low: int, high: int) -> None:
        if not (is_int(raw.get(key)) and low <= raw[key] <= high):
            raise bad(f"{key!r} must be a whole number from {low} to {high}")

    def version(raw: dict[str, Any]) -> None:
        if "reward_version" not in raw:
            raise bad("'reward_version' is missing")
        if raw["reward_version"] is not None:
            whole(raw, "reward_version", 1, 2**62)

    whole(state, "done", 0, spec.rounds)
    whole(state, "candidate", 0, spec.candidates - 1)
    version(state)
    most = spec.steps + spec.ppo.n_envs * spec.ppo.n_steps  # a learner runs past its goal by up to a rollout
    for old in rows:
        if not isinstance(old, dict):
            raise bad("each round is a JSON object")
        whole(old, "round", 1, spec.rounds)
        whole(old, "steps", 0, most)
        whole(old | {"candidate": old.get("candidate", 0)}, "candidate", 0, spec.candidates - 1)
        version(old)
        for key in ("success", "landing", "success_sampled"):  # `landing`: success's name before
            if not (is_finite(old.get(key, 0.0)) and 0 <= old.get(key, 0.0) <= 1):
                raise bad(f"a round's {key!r} must be a rate from 0 to 1")
        if not is_finite(old.get("return")):
            raise bad("a round's 'return' must be a finite number")
        for key in ("learned", "learned_sampled"):
            if key in old and not is_finite(old[key]):
                raise bad(f"a round's {key!r} must be a finite number")
    # The current learner's rows end at round `done` (or earlier, if it stopped at `stop_at`
    # and so counts as done with all of them); a learner not yet started has none.
    done = state["done"]
    mine = sorted(r["round"] for r in rows if r.get("candidate", 0) == state["candidate"])
    fits = (not mine) if done == 0 else bool(mine) and (mine[-1] == done or done == spec.rounds)
    if not fits:
        raise bad(f"'done' is {done}, but the rounds list holds rounds {mine} of that learner")
    if state["candidate"] and not rows:
        raise bad("a later learner is under way, but no round of an earlier one is listed")
    try:
        return load(RoundsState, state, "the progress")  # the rest: every field's type, no unknown one
    except PrimerError as exc:
        raise bad(str(exc)) from None


def _round_folder(candidate: int, r: int) -> str:
    # Candidate 0 keeps the plain names, so a one-candidate job looks as before.
    return f"round-{r}" if candidate == 0 else f"candidate-{candidate}-round-{r}"


@dataclass(frozen=True)
class TaskPrimitiveResult:
    """The primitive the job registered (None: it stopped first), the PPO steps of all its
    learners, every round, and the round (and learner) kept."""

    primitive: str | None
    steps: int
    rounds: tuple[Round, ...]
    kept_round: int | None = None
    kept_candidate: int | None = None

    def to_json(self) -> dict[str, Any]:
        return without_none(self)


def run(ctx: "JobContext", spec: RewardPrimitiveSpec) -> TaskPrimitiveResult:
    cfg, total, rounds, name = spec.ppo, spec.steps, spec.rounds, spec.reward
    teacher = make_teacher(ctx.ws, spec.teacher)
    info = None if spec.true_reward else get_reward_model_info(ctx.ws, name, spec.reward_version)
    starts = demonstration_starts(ctx.ws) if cfg.demo_starts else None
    state_path = ctx.dir / ROUNDS_FILE
    state = RoundsState(done=0, rounds=(), reward_version=info.version if info else None)
    if state_path.exists():
        state = _read_state(state_path, spec)
        if info is not None:
            info = get_reward_model_info(ctx.ws, name, state.reward_version)
    env = EnvRef(ctx.ws.env_id, ctx.ws.env_kwargs)
    with keep_rng():  # building networks draws from torch: only the learner's draws count
        disc = load_reward_model(ctx.ws, name, info.version) if info is not None else None
    t0 = time.monotonic()
    grand_total = spec.total()
    while state.candidate < spec.candidates and not ctx.cancel_requested:
        c = state.candidate
        if state.done < rounds:
            state, info, disc = _train_candidate(
                ctx, spec, state, c, env, starts, info, disc, teacher, grand_total
            )
        if ctx.cancel_requested:
            break
        if _enough(ctx, spec, state, disc):
            break
        # A person whose learner never got there trains another from a new seed, on the reward
        # model as the feedback so far has made it.
        state = replace(state, candidate=c + 1, done=0)
        if c + 1 < spec.candidates:
            _save_state(ctx, state)
    rows = state.rounds
    spent = sum(row.steps for row in _last_rounds(rows))
    if ctx.cancel_requested:
        return TaskPrimitiveResult(None, spent, rows)
    if spec.select_by == "reward" and disc is not None:
        rows = _rescore(ctx, rows, disc)  # every round under the reward as the feedback left it
    best = max(rows, key=lambda x: kept_by(spec, x))
    kept_candidate = best.learner
    with keep_rng():
        kept = load_ppo(ctx.dir / _round_folder(kept_candidate, best.round))
    seconds = time.monotonic() - t0 + spec.seconds_before
    config = TaskConfig(
        ppo=replace(cfg, seed=cfg.seed + kept_candidate),
        steps=spent,
        planned_steps=total,
        reward=name if info else "env",
        reward_version=best.reward_version,
        rounds=rows,
        kept_round=best.round,
        kept_candidate=kept_candidate if spec.candidates > 1 else None,
    )
    ctx.check_owned()  # still this runner's job: else nothing is stored
    prim = register_primitive(
        ctx.ws,
        kept,
        name=spec.primitive,
        kind="true-reward" if spec.true_reward else "reward",
        goal=None,
        disc_id=None,
        job_id=ctx.job.id,
        config=config,
        steps=best.steps,
        seconds=seconds,
    )
    return TaskPrimitiveResult(
        prim.name, prim.steps, rows, best.round, kept_candidate if spec.candidates > 1 else None
    )


def kept_by(spec: RewardPrimitiveSpec, row: Round) -> tuple[float, ...]:
    """What the round kept is the best of: success then return for a person watching; else the
    reward model's value of the worse way of acting."""
    if spec.select_by == "reward":
        both = _learned(row)
        return (min(both), both[0])
    return (row.success, row.mean_return)


def _learned(row: Round) -> tuple[float, float]:
    """The reward model's value of a round's validation episodes, most likely and sampled."""
    if row.learned is None or row.learned_sampled is None:
        raise PrimerError(f"round {row.round} was not scored by a reward model")
    return row.learned, row.learned_sampled


def _enough(ctx: "JobContext", spec: RewardPrimitiveSpec, state: RoundsState, disc: Any) -> bool:
    """Whether some round is good enough that no further learner is trained."""
    by_reward = spec.select_by == "reward" and disc is not None
    target = demonstrations_value(ctx.ws, disc) if by_reward else None
    return good_enough(state.rounds, spec.enough, target)


def good_enough(rows: "Sequence[Round]", enough: float, target: float | None) -> bool:
    """Some round's validation success reaches `enough`; or, judged by a reward model (`target`
    the demonstrations' value), its worse way reaches `enough` of the target."""
    if target is None:
        return bool(max(row.success for row in rows) >= enough)
    best = max(min(_learned(row)) for row in rows)
    return bool(best >= target - (1 - enough) * abs(target))


def demonstrations_value(ws: Workspace, disc: Any) -> float:
    """The reward model's value of the person's own demonstrations that succeeded (whole
    episodes, as a round's validation episodes are scored)."""
    runs = []
    for d in list_demos(ws):
        if d.success and d.episode_id is not None:
            ro = load_rollout(ws, d.episode_id)
            runs.append({"obs": ro.observations, "actions": ro.actions, "terminated": ro.terminated})
    if not runs:
        raise PrimerError("a reward model judges rounds against the demonstrations that succeeded: none did")
    return objective_of(runs, disc, disc.features == "obs+action", True, _horizon(ws))


def _horizon(ws: Workspace) -> int:
    return validate_env(ws.env_id, ws.env_kwargs).max_episode_steps or 1000


def _tracks_file(ctx: "JobContext", candidate: int, r: int) -> Path:
    return ctx.dir / "validation" / f"{candidate}-{r}.npz"


def _save_tracks(path: Path, ways: dict[str, list[dict[str, Any]]]) -> None:
    """The validation episodes' observations and actions both ways, to score them again."""
    arrays: dict[str, np.ndarray] = {}
    for way, runs in ways.items():
        arrays[f"{way}_obs"] = np.concatenate([np.asarray(e["obs"], dtype=np.float32) for e in runs])
        arrays[f"{way}_actions"] = np.concatenate([np.asarray(e["actions"]) for e in runs])
        arrays[f"{way}_lengths"] = np.array([len(e["actions"]) for e in runs], dtype=np.int64)
        arrays[f"{way}_terminated"] = np.array([bool(e["terminated"]) for e in runs])
    path.parent.mkdir(parents=True, exist_ok=True)
    write_npz_atomic(path, arrays)


def _load_tracks(path: Path, way: str) -> list[dict[str, Any]]:
    a = read_npz(path)
    runs, o, k = [], 0, 0
    for n, term in zip(a[f"{way}_lengths"], a[f"{way}_terminated"], strict=True):
        runs.append(
            {
                "obs": a[f"{way}_obs"][o : o + n + 1],
                "actions": a[f"{way}_actions"][k : k + n],
                "terminated": term,
            }
        )
        o, k = o + int(n) + 1, k + int(n)
    return runs


def _rescore(ctx: "JobContext", rows: tuple[Round, ...], disc: Any) -> tuple[Round, ...]:
    """Every round scored again by the reward model as it is now."""
    horizon, action = _horizon(ctx.ws), disc.features == "obs+action"

    def scored(row: Round) -> Round:
        path = _tracks_file(ctx, row.learner, row.round)
        learned, learned_sampled = (
            objective_of(_load_tracks(path, way), disc, action, True, horizon)
            for way in ("most_likely", "sampled")
        )
        return replace(row, learned=learned, learned_sampled=learned_sampled)

    return tuple(scored(row) for row in rows)


def _last_rounds(rows: "Sequence[Round]") -> list[Round]:
    """Each candidate's last round (whose `steps` are all that candidate's PPO steps)."""
    last: dict[int, Round] = {}
    for row in rows:
        last[row.learner] = row
    return list(last.values())


def _train_candidate(
    ctx: "JobContext",
    spec: RewardPrimitiveSpec,
    state: RoundsState,
    c: int,
    env: EnvRef,
    starts: list[StartState] | None,
    info: RewardModelInfo | None,
    disc: Any,
    teacher: Any,
    grand_total: int,
) -> tuple[RoundsState, RewardModelInfo | None, Any]:
    """Candidate `c`'s rounds from its last finished one: PPO from seed `seed + c`, validated
    after each round, judged and refitted in between; `state` (saved after each round) gains
    its rows. Returns the state and the reward model as the rounds left them."""
    total, rounds, rcfg, name = spec.steps, spec.rounds, spec.reward_config, spec.reward
    cfg = replace(spec.ppo, seed=spec.ppo.seed + c)
    pairs, rules = (spec.judge_pairs, spec.rule_pairs) if c == 0 else (0, 0)
    resume = bc = None
    if state.done:
        resume = pack_dir(ctx.dir / _round_folder(c, state.done))
    elif spec.bc_init:
        from core.learn.cloning import demo_dataset

        obs, actions, _ = demo_dataset(ctx.ws)
        bc = (obs, actions)
    reward = _shipped(ctx.ws, info) if info is not None else None
    args = (env, cfg, reward, starts, bc, resume, total)
    band = cfg.steps_run(total)  # this learner's share of the job's progress
    learner = LearnerProxy(
        ctx.executor.actor(ctx, RoundLearner, args, "learner", grand_total, spec.cpus, c * band)
    )
    per_round = total // rounds
    rng = np.random.default_rng(cfg.seed + 17)
    for r in range(state.done, rounds):
        goal = per_round * (r + 1) if r < rounds - 1 else total
        steps = learner.learn(goal)
        if ctx.cancel_requested:
            break
        folder = ctx.dir / _round_folder(c, r + 1)
        replace_dir(learner.save(), folder)
        with keep_rng():  # looking at the learner must not change what it draws next
            model = load_ppo(folder)
        check = EvalConfig(episodes=spec.validation_episodes, seed=VALIDATION_SEED_BASE)
        ways = {
            way: run_episodes(ctx.ws, PrimitivePolicy(model, spec.primitive, deterministic=det), check)
            for way, det in (("most_likely", True), ("sampled", False))
        }
        val, tried = ways["most_likely"], ways["sampled"]
        row = Round(
            round=r + 1,
            steps=steps,
            reward_version=info.version if info else None,
            reward_accuracy=info.metrics.get("accuracy") if info else None,
            success=success_rate(val),
            mean_return=float(np.mean([e["return"] for e in val])),
            episode_length=float(np.mean([len(e["actions"]) for e in val])),
            success_sampled=success_rate(tried),
            return_sampled=float(np.mean([e["return"] for e in tried])),
            candidate=c if spec.candidates > 1 else None,
        )
        if disc is not None:
            action, horizon = disc.features == "obs+action", _horizon(ctx.ws)
            row = replace(
                row,
                learned=objective_of(val, disc, action, True, horizon),
                learned_sampled=objective_of(tried, disc, action, True, horizon),
            )
            _save_tracks(_tracks_file(ctx, c, r + 1), ways)
        # A person watching the rounds stops once the validation episodes succeed often enough.
        reached = spec.stop_at is not None and row.success >= spec.stop_at
        if info is not None and (pairs or rules) and r < rounds - 1 and not reached:
            sampled = PrimitivePolicy(model, spec.primitive, deterministic=False)
            sampled.reset(cfg.seed * 1000 + r)
            segs, _ = learner_segments(
                ctx.ws,
                sampled,
                spec.feedback_episodes,
                feedback_seed(cfg.seed, r),
                spec.segment,
            )
            if pairs:
                choose = by_disagreement(disc, segs) if spec.query == "disagreement" else None
                row = replace(
                    row, judged=store_judged(ctx.ws, judge(segs, pairs, rng, choose=choose, teacher=teacher))
                )
            if rules:
                made = rule_pairs(demonstrated_segments(ctx.ws), segs, rules, rng)
                row = replace(row, rule_comparisons=store_pairs(ctx.ws, made, "rule", RULE))
            info = train_reward_model(ctx.ws, name, replace(rcfg, seed=rcfg.seed + c * rounds + r + 1))
            with keep_rng():
                disc = load_reward_model(ctx.ws, name, info.version)
            learner.swap_reward(*_shipped(ctx.ws, info))
            row = replace(row, next_reward_accuracy=info.metrics["accuracy"])
        state = RoundsState(
            done=rounds if reached else r + 1,  # a candidate that got there is finished
            rounds=(*state.rounds, row),
            reward_version=info.version if info else None,
            candidate=state.candidate,
        )
        _save_state(ctx, state)
        ctx.progress(c * band + steps, grand_total, force=True, **row.to_json())
        if reached:
            break
    learner.close()
    return state, info, disc


KIND = JobKind(RewardPrimitiveSpec, run, TaskPrimitiveResult, makes_primitive=True)
