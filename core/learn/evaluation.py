"""Evaluate a primitive on unseen seeds with the definitions of docs/method.md.

Episodes run in lockstep so the policy (and the discriminator) see one batch
per step. Seeds start at EVAL_SEED_BASE, a range recording and training never
use. Hold rate is the fraction of steps in [warmup, horizon) at which the
goal's preset predicate holds, averaged per episode.

An evaluation is deterministic given the primitive, the seeds and the settings,
so it is stored (one JSON file per primitive id and settings, written atomically)
and shown again after a restart instead of being run again. A primitive's id is
its version: names are never reused, and a new training is a new row.
"""

import json
import math
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from core.common.errors import PrimerError
from core.common.fileio import MAX_JSON_FILE, read_bounded, write_bytes_atomic
from core.common.jsonl import stored_loads
from core.common.seeds import EVAL_EPISODES, EVAL_SEED_BASE
from core.common.stats import mean_ci, success_title, wilson
from core.common.typed_json import dump, load
from core.envs.env import EnvSource, action_space_of, as_actions, make_env
from core.envs.kits import kit_for
from core.learn.discriminator import load_discriminator
from core.learn.over_policy import load_any_policy
from core.learn.primitive_config import GoalConfig
from core.learn.primitives import get_primitive
from core.store.goals import get_goal
from core.store.option_ends import GoalEnd, option_end
from core.store.presets import Preset, load_preset
from core.store.replay import env_action
from core.store.workspace import Workspace


@dataclass(frozen=True)
class Mean:
    """A mean over episodes and its 95% interval (NaN where nothing was counted)."""

    mean: float
    ci95: tuple[float, float]


@dataclass(frozen=True)
class HoldRate:
    """The fraction of steps in `window` at which the goal's preset holds, over the episodes."""

    mean: float
    ci95: tuple[float, float]
    """Resampling whole episodes (steps of one episode are not independent)."""
    preset: str
    window: tuple[int, int]
    episodes_counted: int
    steps_counted: int


@dataclass(frozen=True)
class Success:
    """Episodes the env's kit judged a success, of all."""

    rate: float
    count: int
    ci95: tuple[float, float]
    """Wilson's interval."""
    name: str
    """The kit's word for it ("landing"), or "success"."""

    @property
    def title(self) -> str:
        return success_title(self.name)


@dataclass(frozen=True)
class OptionEnds:
    """How a primitive that ends at its goal ended, run as an option from each episode's start
    (`core.store.option_ends`)."""

    rule: GoalEnd
    at_goal: float
    """The share of episodes in which it ended at its goal (the rest ran to the cap or the
    episode's end)."""
    ci95: tuple[float, float]
    """Wilson's interval."""
    steps: float
    """Mean steps it ran, of the episodes in which it ended at its goal (NaN: none did)."""
    preset_agrees: float | None = None
    """Of those, the share at whose last step the goal's preset holds too: how often the
    discriminator's "reached" is true (None: the goal has no preset)."""


@dataclass(frozen=True)
class EvalReport:
    """One evaluation of a primitive on unseen seeds; with `sampled`, the same episodes' seeds
    with sampled actions too. Stored and printed (`--json`) as `to_json` gives it."""

    primitive: str
    episodes: int
    seeds: tuple[int, int]
    """The first and the last seed."""
    ret: Mean
    """The episodes' return (`return` in JSON)."""
    episode_length: float
    goal: str | None = None
    """The goal of a goal primitive, whose scores follow."""
    discriminator_score: Mean | None = None
    hold_rate: HoldRate | None = None
    success: Success | None = None
    """Where the env's kit judges success."""
    ends: OptionEnds | None = None
    """For a primitive that ends at its goal: how it ended."""
    sampled: "EvalReport | None" = None

    @property
    def judged(self) -> Success:
        """Its success, for a task whose env's kit judges one (a clear error where none does)."""
        if self.success is None:
            raise PrimerError(
                f"{self.primitive}: the env's kit judges no success, so there is no success rate"
            )
        return self.success

    @property
    def hold(self) -> HoldRate:
        """Its hold rate, for a goal primitive whose goal has a preset."""
        if self.hold_rate is None:
            raise PrimerError(
                f"{self.primitive}: no hold rate (not a goal primitive whose goal has a preset)"
            )
        return self.hold_rate

    @property
    def both(self) -> "EvalReport":
        """Its evaluation with sampled actions (`evaluate_both`)."""
        if self.sampled is None:
            raise PrimerError(f"{self.primitive}: evaluated one way only")
        return self.sampled

    def to_json(self) -> dict[str, Any]:
        out = {k: dump(v) for k, v in asdict(self).items() if v is not None}
        out["return"] = out.pop("ret")
        if self.sampled is not None:
            out["sampled"] = self.sampled.to_json()
        return out

    @classmethod
    def from_json(cls, raw: dict[str, Any]) -> "EvalReport":
        return load(cls, raw, "an evaluation report", {"return": "ret"})


@dataclass(frozen=True)
class EvalConfig:
    episodes: int = 50
    """Evaluation episodes (each with its own unseen seed)."""
    seed: int = EVAL_SEED_BASE
    """First reset seed."""
    deterministic: bool = True
    """Take the most likely action instead of sampling."""
    warmup: int = 50
    """First step counted in the hold rate."""
    horizon: int = 200
    """Steps from here on are not counted in the hold rate."""

    def __post_init__(self) -> None:
        EVAL_EPISODES.check("--episodes", self.episodes)
        last = self.seed + self.episodes - 1
        if last >= 2**32:  # a reset seed is 32 bits: the range must end inside it
            raise PrimerError(
                f"--seed {self.seed:,} with {self.episodes:,} episodes runs to seed {last:,}, past"
                f" the largest reset seed ({2**32 - 1:,})"
            )


def run_episodes(
    ws: EnvSource, policy: Any, cfg: EvalConfig, max_steps: int | None = None
) -> list[dict[str, Any]]:
    """Roll out `cfg.episodes` episodes in lockstep; per episode obs, actions, return, and
    success (True, False, or None where the env's kit cannot tell). With `max_steps`, each stops
    after that many steps (`cut` True, success None, its return so far): a score of the hold
    window needs no step past it, and the steps before are the same as in a whole episode."""
    kit = kit_for(ws.env_id)
    space = action_space_of(ws.env_id, ws.env_kwargs)
    envs = [make_env(ws.env_id, ws.env_kwargs) for _ in range(cfg.episodes)]
    obs = [env.reset(seed=cfg.seed + i)[0] for i, env in enumerate(envs)]
    out: list[dict[str, Any]] = [
        {"seed": cfg.seed + i, "obs": [o], "actions": [], "rewards": [], "return": 0.0, "success": None}
        for i, o in enumerate(obs)
    ]
    # A policy that keeps state between steps (a policy over primitives) acts in one episode at a
    # time, reset at its start; the others see every running episode at once.
    if getattr(policy, "stateful", False):
        for i in range(len(envs)):
            policy.reset(cfg.seed + i)
            _lockstep([i], envs, obs, out, policy, kit, max_steps)
    else:
        policy.reset(cfg.seed)
        _lockstep(list(range(len(envs))), envs, obs, out, policy, kit, max_steps)
    for env in envs:
        env.close()
    for ep in out:
        ep["actions"] = as_actions(ep["actions"], space)
    return out


def _lockstep(
    active: list[int],
    envs: list[Any],
    obs: list[Any],
    out: list[dict[str, Any]],
    policy: Any,
    kit: Any,
    max_steps: int | None = None,
) -> None:
    """Step the episodes `active` together until each has ended (or run `max_steps`)."""
    while active:
        acts = policy.act_batch(np.stack([obs[i] for i in active]))
        still = []
        for i, a in zip(active, acts, strict=True):
            a = env_action(a)
            o, r, term, trunc, info = envs[i].step(a)
            ep = out[i]
            ep["actions"].append(a)
            ep["obs"].append(o)
            ep["rewards"].append(float(r))
            ep["return"] += float(r)
            obs[i] = o
            if term or trunc:
                ep["success"] = kit.success(envs[i], o, float(r), bool(term), info)
                ep["terminated"] = bool(term)
                ep["length"] = len(ep["actions"])
            elif max_steps is not None and len(ep["actions"]) >= max_steps:
                ep["terminated"], ep["cut"] = False, True
                ep["length"] = len(ep["actions"])
            else:
                still.append(i)
        active = still


def evaluate(
    ws: Workspace,
    name: str,
    cfg: EvalConfig | None = None,
    reuse: bool = False,
    unkept: list[str] | None = None,
) -> EvalReport:
    """Evaluate and store the report with the primitive's version; with `reuse`, a report stored
    for this version and these settings is returned instead of running it again. A report that
    cannot be stored is returned all the same, and why it was not is added to `unkept`."""
    cfg = cfg or EvalConfig()
    if reuse and (kept := stored_evaluation(ws, name, cfg)) is not None:
        return kept
    report = _evaluate(ws, name, cfg)
    if not ws.read_only:  # a read-only workspace is evaluated all the same, only not kept
        try:
            store_evaluation(ws, name, cfg, report)
        except (OSError, PrimerError) as exc:  # a file where its folder belongs, a full disk...
            why = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
            said = f"the evaluation of {name!r} was not kept in {FOLDER}: {why}; `primer doctor` checks it"
            if unkept is not None and said not in unkept:
                unkept.append(said)
    return report


def _evaluate(ws: Workspace, name: str, cfg: EvalConfig) -> EvalReport:
    policy = load_any_policy(ws, name, deterministic=cfg.deterministic)
    episodes = run_episodes(ws, policy, cfg)
    m, lo, hi = mean_ci([e["return"] for e in episodes])
    goal_name = policy.info.goal if policy.info else None
    score, hold, ends = None, None, None
    if goal_name:
        goal = get_goal(ws, goal_name)
        config = get_primitive(ws, name).config
        rule = (
            (config.ends, config.discriminator_version)
            if isinstance(config, GoalConfig) and config.ends
            else None
        )
        score, hold, ends = _goal_scores(ws, goal_name, goal.features, goal.preset, episodes, cfg, rule)
    return EvalReport(
        primitive=name,
        episodes=cfg.episodes,
        seeds=(cfg.seed, cfg.seed + cfg.episodes - 1),
        ret=Mean(m, (lo, hi)),
        episode_length=float(np.mean([e["length"] for e in episodes])),
        goal=goal_name or None,
        discriminator_score=score,
        hold_rate=hold,
        success=success_of(ws.env_id, episodes),
        ends=ends,
    )


def success_of(env_id: str, episodes: list[dict[str, Any]]) -> Success | None:
    """Where the env's kit judges success (an episode it cannot judge counts as no success)."""
    if all(e["success"] is None for e in episodes):
        return None
    k, n = sum(bool(e["success"]) for e in episodes), len(episodes)
    return Success(k / n, k, wilson(k, n), kit_for(env_id).success_name)


def evaluate_both(
    ws: Workspace, name: str, cfg: EvalConfig | None = None, unkept: list[str] | None = None
) -> EvalReport:
    """`evaluate` with the most likely actions, and as its `sampled` the same with sampled actions
    (SB3's `predict` samples by default, and a policy can land 99% one way and 54% the other)."""
    cfg = replace(cfg or EvalConfig(), deterministic=True)
    report = evaluate(ws, name, cfg, unkept=unkept)
    return replace(report, sampled=evaluate(ws, name, replace(cfg, deterministic=False), unkept=unkept))


def cluster_ci(k: np.ndarray, n: np.ndarray, resamples: int = 2000) -> tuple[float, float]:
    """95% bootstrap interval of sum(k)/sum(n), resampling whole episodes (steps correlate)."""
    if len(n) == 0:
        return (float("nan"), float("nan"))
    rng = np.random.default_rng(0)
    idx = rng.integers(0, len(n), size=(resamples, len(n)))
    rates = k[idx].sum(axis=1) / np.maximum(n[idx].sum(axis=1), 1)
    return (float(np.quantile(rates, 0.025)), float(np.quantile(rates, 0.975)))


def hold_window(e: dict[str, Any], cfg: EvalConfig, with_action: bool) -> tuple[np.ndarray, np.ndarray]:
    """Observations and actions of episode `e` at the steps a hold rate counts."""
    last = len(e["actions"]) if with_action else len(e["obs"])
    steps = np.arange(cfg.warmup, min(cfg.horizon, last))
    acts = np.asarray(e["actions"])
    padded = np.concatenate([acts, np.zeros((1, *acts.shape[1:]), dtype=acts.dtype)])
    return np.asarray(e["obs"])[steps], padded[steps]


def _goal_scores(
    ws: Workspace,
    goal_name: str,
    features: str,
    preset_name: str | None,
    episodes: list[dict[str, Any]],
    cfg: EvalConfig,
    rule: tuple[GoalEnd, int] | None = None,
) -> tuple[Mean, HoldRate | None, OptionEnds | None]:
    """The discriminator's mean probability over the episodes, the preset's hold rate, and with
    `rule` (an option's end and the discriminator version it ends by, the one it was trained
    on) how the primitive ended as an option."""
    with_action = features == "obs+action"
    disc = load_discriminator(ws, goal_name)
    by = disc
    if rule is not None and rule[1] != disc.info.version:
        by = load_discriminator(ws, goal_name, rule[1])
    scores, per_step = [], []
    for e in episodes:
        obs = np.asarray(e["obs"][:-1] if with_action else e["obs"])
        acts = np.asarray(e["actions"]) if with_action else None
        probs = disc.prob(obs, acts)
        scores.append(float(probs.mean()))
        if rule is not None:
            theirs = probs if by is disc else by.prob(obs, acts)
            per_step.append(theirs if with_action else theirs[1:])  # what each step led to
    m, lo, hi = mean_ci(scores, within=(0.0, 1.0))  # means of probabilities
    preset = load_preset(preset_name) if preset_name else None
    ends = _option_ends(rule[0], episodes, per_step, with_action, preset) if rule else None
    if preset is None:
        return Mean(m, (lo, hi)), None, ends
    return Mean(m, (lo, hi)), preset_hold(preset, episodes, cfg, with_action), ends


def preset_hold(
    preset: Preset, episodes: list[dict[str, Any]], cfg: EvalConfig, with_action: bool
) -> HoldRate:
    """The hold rate of episodes already run: the fraction of the hold window's steps (pooled over
    episodes) at which the preset's predicate holds."""
    held, counted = [], []
    for e in episodes:
        obs, acts = hold_window(e, cfg, with_action)
        if len(obs):
            held.append(int(preset.holds(obs, acts if preset.uses_action else None).sum()))
            counted.append(len(obs))
    k, n = np.asarray(held), np.asarray(counted)
    rate = float(k.sum() / n.sum()) if n.sum() else float("nan")
    return HoldRate(rate, cluster_ci(k, n), preset.name, (cfg.warmup, cfg.horizon), len(n), int(n.sum()))


def _option_ends(
    rule: GoalEnd,
    episodes: list[dict[str, Any]],
    per_step: list[np.ndarray],
    with_action: bool,
    preset: "Preset | None",
) -> OptionEnds:
    ended, steps, agrees = 0, [], 0
    for e, probs in zip(episodes, per_step, strict=True):
        t, at_goal = option_end(rule, probs)
        if not at_goal:
            continue
        ended += 1
        steps.append(t)
        if preset is not None:  # what step t led to: its observation (and the action taken at it)
            obs = np.asarray(e["obs"][t - 1 : t] if with_action else e["obs"][t : t + 1])
            act = np.asarray(e["actions"][t - 1 : t]) if preset.uses_action else None
            agrees += int(preset.holds(obs, act).sum())
    n = len(episodes)
    return OptionEnds(
        rule=rule,
        at_goal=ended / n,
        ci95=wilson(ended, n),
        steps=float(np.mean(steps)) if steps else float("nan"),
        preset_agrees=(agrees / ended if ended else float("nan")) if preset is not None else None,
    )


FOLDER = "models/evaluations"


def _key(cfg: EvalConfig) -> str:
    kind = "likely" if cfg.deterministic else "sampled"
    return f"{cfg.seed}-{cfg.episodes}-{kind}-{cfg.warmup}-{cfg.horizon}"


def _folder(ws: Workspace, primitive_id: int) -> Path:
    return ws.folder(f"{FOLDER}/{primitive_id}")


def store_evaluation(ws: Workspace, name: str, cfg: EvalConfig, report: EvalReport) -> None:
    prim = get_primitive(ws, name)
    folder = _folder(ws, prim.id)
    folder.mkdir(parents=True, exist_ok=True)
    record = {**report.to_json(), "primitive_id": prim.id, "config": asdict(cfg)}
    write_bytes_atomic(folder / f"{_key(cfg)}.json", json.dumps(record).encode("utf-8"))


def stored_evaluation(ws: Workspace, name: str, cfg: EvalConfig) -> EvalReport | None:
    """The stored report of this primitive version with these settings, if there is one."""
    prim = get_primitive(ws, name)
    found = _read(_folder(ws, prim.id) / f"{_key(cfg)}.json", prim.id)
    if found is None:
        return None
    # The settings the file's name encodes must be the ones stored inside it.
    stored, report = found
    asked = asdict(cfg)
    keyed = ("seed", "episodes", "deterministic", "warmup", "horizon")
    return report if all(stored.get(k) == asked[k] for k in keyed) else None


def evaluations_stamp(ws: Workspace) -> float:
    """The latest time an evaluation was stored (0 if none): cheap to poll for a change."""
    if ws.outside_reason(FOLDER) or not ws.path(FOLDER).is_dir():
        return 0.0
    try:
        return max((f.stat().st_mtime for f in ws.path(FOLDER).glob("*/*.json")), default=0.0)
    except OSError:  # removed meanwhile: the next poll sees it
        return 0.0


def latest_evaluation(ws: Workspace, name: str) -> EvalReport | None:
    """The most recently stored report of this primitive version with its most likely actions
    (any other settings), as the screens say they show; a sampled one only where there is no
    other (`primer eval` stores the sampled one after the most likely one)."""
    prim = get_primitive(ws, name)
    files = sorted(_folder(ws, prim.id).glob("*.json"), key=lambda p: (p.stat().st_mtime, p.name))
    likely = [p for p in files if "-likely-" in p.name]
    files = likely or files
    found = _read(files[-1], prim.id) if files else None
    return found[1] if found else None


def _read(path: Path, primitive_id: int) -> tuple[dict[str, Any], EvalReport] | None:
    """The settings and the report stored in `path`, or None (evaluate again) if it is absent,
    cut short, of another primitive, or not in the shape the screens and commands read."""
    try:
        record = stored_loads(read_bounded(path, MAX_JSON_FILE).decode("utf-8"))
    except (OSError, ValueError, RecursionError):
        return None
    if not isinstance(record, dict) or record.get("primitive_id") != primitive_id:
        return None
    report = upgraded(record)
    config = report.pop("config", {})
    report.pop("primitive_id")
    if not isinstance(config, dict):
        return None
    try:
        typed = EvalReport.from_json(report)
    except PrimerError:
        return None
    return (config, typed) if _sound(typed) else None


def _sound(report: EvalReport, nested: bool = False) -> bool:
    """Each figure in its range; the typed reader has checked every shape and type already. A
    rate may be NaN: no step was counted."""

    def rate(x: float) -> bool:
        return math.isnan(x) or 0 <= x <= 1

    if not (1 <= report.episodes <= 10**6 and all(0 <= s < 2**32 for s in report.seeds)):
        return False
    if not (math.isfinite(report.episode_length) and 0 <= report.episode_length <= 10**7):
        return False
    if report.success is not None and not (report.success.count >= 0 and rate(report.success.rate)):
        return False
    if report.hold_rate is not None and not rate(report.hold_rate.mean):
        return False
    if report.ends is not None and not (
        rate(report.ends.at_goal) and rate(report.ends.preset_agrees or 0.0) and not report.ends.steps < 0
    ):
        return False
    return report.sampled is None or (not nested and _sound(report.sampled, nested=True))


def upgraded(report: dict[str, Any]) -> dict[str, Any]:
    """A report stored before success had its own name (LunarLander's `landing`) in today's shape."""
    old = report.pop("landing", None)
    if isinstance(old, dict) and "success" not in report:
        report["success"] = {
            "rate": old.get("rate"),
            "count": old.get("landed"),
            "ci95": old.get("ci95"),
            "name": "landing",
        }
    if isinstance(report.get("sampled"), dict):
        upgraded(report["sampled"])
    return report
