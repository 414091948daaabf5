"""What a comparison runs: its methods, their budgets, and the row each (method, seed) gives."""

import json
import math
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

from core.common.errors import Bound, PrimerError
from core.common.fileio import MAX_JSON_FILE, read_bounded, write_bytes_atomic
from core.common.jsonl import stored_loads
from core.common.numbers import is_finite, is_int
from core.common.seeds import check_data_seeds
from core.common.text import path_text
from core.common.typed_json import load
from core.store.defaults import default_study
from core.study.casestudy import CaseStudyConfig

COMPARE_SEEDS = Bound(1, 100, "each seed is a whole case study and its baselines: hours of PPO")


@dataclass(frozen=True)
class Method:
    """One method of a comparison: what it is, how it is drawn, and what it needs. Its runner is
    `core.study.compare.methods.RUNNERS[name]` (a test holds the two in step)."""

    name: str
    about: str
    colour: str
    """Its colour in the plots and on the compare screen."""
    needs_primer: bool = True
    """Its budget (or data) comes from primer's run on the same seed."""
    default: bool = False
    """`primer compare` runs it unless told otherwise (the budgets matched by counts)."""


METHODS = (
    Method("primer", "the case study", "#1f77b4", needs_primer=False, default=True),
    Method(
        "drlhp",
        "PPO from scratch on a reward learned from a judge's answers on random pairs of the "
        "learner's own segments, with primer's comparison budget",
        "#d62728",
        default=True,
    ),
    Method(
        "drlhp-active", "drlhp with the pairs the reward ensemble disagrees on most", "#ff7f0e", default=True
    ),
    Method("drlhp-time", "drlhp given primer's person-time instead of its counts", "#e377c2"),
    Method(
        "dagger",
        "the scripted demonstrator chooses a primitive at states the learner visits and the "
        "learner clones it, with as many decisions as primer's demonstrations made",
        "#2ca02c",
        default=True,
    ),
    Method("dagger-4x", "dagger with four times as many decisions", "#98df8a", default=True),
    Method("dagger-time", "dagger given primer's person-time instead of its counts", "#17becf"),
    Method("bc", "cloning primer's demonstrations", "#9467bd", default=True),
    Method(
        "ppo-true",
        "PPO on the env's own reward with the task's budget, no feedback",
        "#7f7f7f",
        needs_primer=False,
        default=True,
    ),
    Method(
        "ppo-true-steps",
        "ppo-true with every PPO step primer spent on that seed (its goal primitives' too) in one learner",
        "#bcbd22",
    ),
)
"""Every method, in the order reports list them. Person-time is priced at `SECONDS_EACH`."""

METHOD_NAMES = tuple(m.name for m in METHODS)
BY_NAME = {m.name: m for m in METHODS}
DEFAULT_METHODS = tuple(m.name for m in METHODS if m.default)
NEEDS_PRIMER = {m.name for m in METHODS if m.needs_primer}


@dataclass(frozen=True)
class CompareConfig:
    """One comparison (saved beside its results)."""

    seeds: tuple[int, ...] = (0, 1, 2)
    """Seeds of the whole pipeline: each seed is one case study and one run of every baseline."""
    methods: tuple[str, ...] = DEFAULT_METHODS
    """Methods to run (see `METHODS`)."""
    casestudy: CaseStudyConfig = field(default_factory=CaseStudyConfig)
    """primer's settings; the baselines take their PPO budget, rounds and evaluation from it."""
    dagger_rounds: int = 5
    """DAgger iterations: the first from the expert's own episodes, the rest at the learner's states."""
    expert_depth: int | None = None
    """Look-ahead of DAgger's expert (None: the demonstrator's plan, as in primer's demonstrations)."""
    study: str = field(default_factory=default_study)
    """The case study (an env kit's) that primer runs and the baselines take their settings from."""

    def __post_init__(self) -> None:
        bad = [m for m in self.methods if m not in BY_NAME]
        if bad or not self.methods:
            raise PrimerError(f"methods are {', '.join(METHOD_NAMES)}; got {', '.join(bad) or 'none'}")
        twice = sorted({m for m in self.methods if self.methods.count(m) > 1})
        if twice:
            raise PrimerError(f"methods are distinct names; {', '.join(twice)} is given twice")
        if not self.seeds or any(s < 0 for s in self.seeds) or len(set(self.seeds)) != len(self.seeds):
            raise PrimerError("seeds are distinct numbers >= 0, e.g. --seeds 0,1,2")
        COMPARE_SEEDS.check("the number of seeds", len(self.seeds))
        for seed in self.seeds:  # its case study's first recording seed, checked before any file
            check_data_seeds(seed)
        if self.dagger_rounds < 1:
            raise PrimerError("DAgger needs at least one round")

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, raw: dict[str, Any]) -> "CompareConfig":
        # A comparison stored before there was more than one case study ran the default one
        # (the `study` field's default).
        return load(cls, raw, "the comparison's config")


@dataclass(frozen=True)
class Feedback:
    """What a person gave (or would have given) a method, by kind."""

    labels: int = 0
    demonstration_choices: int = 0
    demonstration_comparisons: int = 0
    """Comparisons the choices implied (not extra effort: they come with the choices)."""
    judged_pairs: int = 0
    expert_decisions: int = 0
    validation_episodes: int = 0
    """Episodes watched to keep the best round (a person judging rounds by eye)."""

    def person_seconds(self) -> float:
        """The person-time these took at `SECONDS_EACH` (validation episodes left out: every
        method watches the same number, so they change no comparison)."""
        return float(sum(getattr(self, kind) * seconds for kind, seconds in SECONDS_EACH.items()))


SECONDS_EACH = {"labels": 5.2, "demonstration_choices": 3.9, "judged_pairs": 2.5, "expert_decisions": 3.9}
"""Seconds a person spends on each kind of feedback, measured in the TUI (docs/compare.md,
"Person-time"): the total time of a session over the items given, so reading the screen and
waiting for it count. One operator: 8 labels in 41.4 s, 10 judged pairs (one skipped) in 25.0 s,
12 demonstration choices in 47.0 s; an expert decision of DAgger is a choice on the same screen."""


@dataclass(frozen=True)
class Row:
    """One method on one seed."""

    method: str
    seed: int
    success: float
    """Success (LunarLander: landing) on the unseen evaluation seeds, most likely actions."""
    success_ci95: tuple[float, float]
    success_sampled: float
    """The same with sampled actions."""
    success_sampled_ci95: tuple[float, float]
    mean_return: float
    episodes: int
    feedback: Feedback
    ppo_steps: int
    """PPO steps of the learner and of every primitive it was built from."""
    wall_seconds: float
    curve: tuple[tuple[int, float], ...] = ()
    """(PPO steps, validation success) after each round, for the learning-curve plot."""
    notes: str = ""

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, raw: Any) -> "Row":
        """A stored row, every field checked: a rate outside [0, 1], a negative count or a
        curve longer than any run draws is refused (ValueError), never drawn as 750%."""
        if not isinstance(raw, dict):
            raise ValueError("a row is a JSON object")
        # A row stored before success had its own name calls it landing.
        raw = {k.replace("landing", "success"): v for k, v in raw.items()}
        method = raw["method"]
        if method not in BY_NAME:
            raise ValueError(f"method must be one of {', '.join(METHOD_NAMES)}")
        feedback = raw["feedback"]
        known = {f.name for f in fields(Feedback)}
        if not isinstance(feedback, dict) or not set(feedback) <= known:
            raise ValueError(f"feedback holds only {', '.join(sorted(known))}")
        curve = raw.get("curve", [])
        if not isinstance(curve, list) or len(curve) > MAX_CURVE:
            raise ValueError(f"curve must be a list of at most {MAX_CURVE} points")
        notes = raw.get("notes", "")
        if not isinstance(notes, str) or len(notes) > MAX_NOTES:
            raise ValueError(f"notes must be text of at most {MAX_NOTES} characters")
        return cls(
            method=method,
            seed=_count(raw, "seed"),
            success=_rate(raw["success"], "success"),
            success_ci95=_interval(raw, "success_ci95"),
            success_sampled=_rate(raw["success_sampled"], "success_sampled"),
            success_sampled_ci95=_interval(raw, "success_sampled_ci95"),
            mean_return=_finite(raw["mean_return"], "mean_return"),
            episodes=_count(raw, "episodes"),
            feedback=Feedback(**{k: _count(feedback, k) for k in feedback}),
            ppo_steps=_count(raw, "ppo_steps"),
            wall_seconds=_finite(raw["wall_seconds"], "wall_seconds", 0.0),
            curve=tuple(_point(p) for p in curve),
            notes=notes,
        )


MAX_CURVE = 10_000
"""Points a row's curve may hold: one a round, and no study runs near this many rounds."""
MAX_NOTES = 10_000


def _count(raw: dict[str, Any], key: str) -> int:
    value = raw[key]
    if not is_int(value) or not 0 <= value < 2**62:
        raise ValueError(f"{key} must be a whole number >= 0")
    return value


def _finite(value: Any, key: str, low: float = -math.inf) -> float:
    if not is_finite(value) or value < low:
        raise ValueError(f"{key} must be a finite number" + (f" >= {low:g}" if low > -math.inf else ""))
    return float(value)


def _rate(value: Any, key: str) -> float:
    if not is_finite(value) or not 0 <= value <= 1:
        raise ValueError(f"{key} must be a rate from 0 to 1")
    return float(value)


def _interval(raw: dict[str, Any], key: str) -> tuple[float, float]:
    ci = raw[key]
    if not isinstance(ci, list) or len(ci) != 2:
        raise ValueError(f"{key} must be a pair of rates")
    lo, hi = _rate(ci[0], key), _rate(ci[1], key)
    if lo > hi:
        raise ValueError(f"{key} must be a pair of rates, the lower first")
    return lo, hi


def _point(point: Any) -> tuple[int, float]:
    if not isinstance(point, list) or len(point) != 2:
        raise ValueError("each point of curve is [PPO steps, success]")
    return _count({"curve steps": point[0]}, "curve steps"), _rate(point[1], "curve success")


def seed_dir(root: Path, seed: int) -> Path:
    """A seed's folder of a comparison; refused where it is a symbolic link, as everything
    written there would be written wherever it leads."""
    path = root / f"seed-{seed}"
    if path.is_symlink():
        raise PrimerError(f"{path_text(path)} is a symbolic link; a comparison writes in its own folders")
    return path


def row_path(root: Path, method: str, seed: int) -> Path:
    return seed_dir(root, seed) / f"{method}.json"


def load_row(root: Path, method: str, seed: int) -> Row | None:
    """The stored row, or None if that method has not finished on that seed."""
    path = row_path(root, method, seed)
    if not path.exists():
        return None
    try:
        row = Row.from_json(stored_loads(read_bounded(path, MAX_JSON_FILE)))
        if (row.method, row.seed) != (method, seed):  # a row copied in under another name
            raise ValueError(f"it holds {row.method} on seed {row.seed}, not {method} on seed {seed}")
        return row
    except (OSError, ValueError, KeyError, TypeError, RecursionError) as exc:
        raise PrimerError(
            f"{path} is not a comparison row ({exc}); remove it to run that method again"
        ) from None


def save_row(root: Path, row: Row) -> None:
    path = row_path(root, row.method, row.seed)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_bytes_atomic(path, json.dumps(row.to_json(), indent=2).encode())  # never through a link


def feedback_items(row: Row) -> int:
    """Everything a person gave, one item a label, choice, judged pair, expert decision or
    validation episode watched (the comparisons a choice implies come with it)."""
    fb = row.feedback
    return (
        fb.labels + fb.demonstration_choices + fb.judged_pairs + fb.expert_decisions + fb.validation_episodes
    )
