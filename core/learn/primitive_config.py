"""What a primitive's job stored about how it was made: one frozen record per kind of primitive.

A primitive's row (and its folder's `config.json`) holds one of these as JSON; `config_of`
reads it back by the primitive's kind through the strict loader, so a field Primer does not
know, or one of the wrong type, is damage that names the primitive. The rounds of a task
primitive's job are `Round`s, the same records its job's progress file and its result hold.
"""

from dataclasses import dataclass, fields
from typing import Any

from core.common.errors import PrimerError
from core.common.numbers import check_setting
from core.common.typed_json import dump, load
from core.learn.ppo import PPOConfig
from core.learn.temperature import check_temperature
from core.store.demonstrations import SEGMENT_STEPS
from core.store.goals import check_name
from core.store.option_ends import GoalEnd


def without_none(value: Any) -> dict[str, Any]:
    """A record as JSON, its empty optional fields left out (as its job always wrote it)."""
    return {f.name: dump(getattr(value, f.name)) for f in fields(value) if getattr(value, f.name) is not None}


@dataclass(frozen=True)
class Candidate:
    """One of a goal primitive's candidates: its PPO seed and its score under the goal's
    discriminator (the worse of its two ways of acting, each given too)."""

    seed: int
    score: float
    most_likely: float | None = None
    sampled: float | None = None

    def to_json(self) -> dict[str, Any]:
        return without_none(self)

    @classmethod
    def from_json(cls, raw: Any) -> "Candidate":
        return load(cls, raw, "a candidate")


@dataclass(frozen=True)
class Round:
    """One round of a learner trained in rounds: its PPO steps so far, how its validation
    episodes went with its most likely actions (`success`, `mean_return`) and sampled ones,
    and the feedback given after it. Fields a job had no use for stay None and are not stored."""

    round: int
    steps: int
    mean_return: float
    """The validation episodes' mean return under the env's own reward (stored as `return`)."""
    success: float = 0.0
    """The share of them that succeeded, most likely actions (0 in rounds written before it)."""
    decisions: int | None = None
    """An expert's answers so far (a DAgger learner's rounds)."""
    reward_version: int | None = None
    reward_accuracy: float | None = None
    episode_length: float | None = None
    success_sampled: float | None = None
    return_sampled: float | None = None
    learned: float | None = None
    """The reward model's value of the validation episodes, most likely actions."""
    learned_sampled: float | None = None
    candidate: int | None = None
    """Which learner of the job (None: its only one)."""
    judged: int | None = None
    rule_comparisons: int | None = None
    next_reward_accuracy: float | None = None

    @property
    def learner(self) -> int:
        return self.candidate or 0

    def to_json(self) -> dict[str, Any]:
        return {(k if k != "mean_return" else "return"): v for k, v in without_none(self).items()}

    @classmethod
    def from_json(cls, raw: Any) -> "Round":
        # `landing` is what rounds written before success had its own name called it.
        return load(cls, raw, "a round", legacy={"return": "mean_return", "landing": "success"})


def _counts_checked(config: "PrimitiveConfig", where: str) -> None:
    """Steps are counts: a negative one was written by no job."""
    for name in ("steps", "planned_steps", "discriminator_version", "kept_round"):
        value = getattr(config, name, None)
        if isinstance(value, int) and value < 0:
            raise PrimerError(f"{where}: {name} must not be negative, not {value}")


def _rounds_checked(rounds: tuple[Round, ...], where: str) -> None:
    for r in rounds:
        for name in ("success", "success_sampled"):
            v = getattr(r, name)
            if v is not None and not 0 <= v <= 1:
                raise PrimerError(f"{where}: a round's {name} must be a rate from 0 to 1, not {v}")
        if r.round < 1 or r.steps < 0:
            raise PrimerError(f"{where}: a round must be numbered from 1 and count steps from 0")


def check_after(after: str | None, share: float) -> None:
    """A primitive to start after (None, or a name a primitive can have) and the share of
    training episodes that start where it ends, refused in their own words."""
    if after is not None:
        try:
            check_name(after, "primitive")
        except PrimerError as exc:
            raise PrimerError(f"after: {exc}") from None
    check_setting("a goal primitive's", "after_share", share, 0.01, 1.0, why="at 0 none would start there")


@dataclass(frozen=True)
class GoalConfig:
    """A goal primitive: PPO on its goal's discriminator, the best of its candidates kept."""

    ppo: PPOConfig
    steps: int
    goal: str
    discriminator_version: int
    candidates: tuple[Candidate, ...] | None = None
    ends: GoalEnd | None = None
    """When it runs as an option, it ends at its goal by this rule (None: after a fixed number of
    steps, a demonstration's segment)."""
    as_option: bool | None = None
    """With `ends`: True if its training episodes ended where the option ends, False if they were
    whole (None: stored before the two were told apart, whole)."""
    temperature: float = 1.0
    """The kept policy's action distribution was sharpened by this after training
    (`core.learn.temperature`; 1: as PPO left it, as every primitive stored before it was)."""
    after: str | None = None
    """It was trained from the states where this primitive, run as its option, ends at its goal
    (`core.learn.option_starts`); None: from the env's own start."""
    after_share: float | None = None
    """The share of its training episodes that started there (the rest as the env starts)."""

    def __post_init__(self) -> None:
        check_temperature("a goal primitive's temperature", self.temperature)
        # Read back from a row as well; a primitive trained from the env's start has no share.
        check_after(self.after, 1.0 if self.after_share is None else self.after_share)

    def to_json(self) -> dict[str, Any]:
        return without_none(self)


@dataclass(frozen=True)
class TaskConfig:
    """A primitive trained in rounds on a learned reward (`reward` its name) or on the env's
    own (`reward` "env"): every round of every learner, and the one kept."""

    ppo: PPOConfig
    steps: int
    """PPO steps of all its learners."""
    planned_steps: int
    """PPO steps each learner was planned to take."""
    reward: str
    reward_version: int | None
    rounds: tuple[Round, ...]
    kept_round: int
    kept_candidate: int | None = None

    def to_json(self) -> dict[str, Any]:
        return without_none(self) | {"reward_version": self.reward_version}

    @property
    def learners(self) -> int:
        return 1 + max((r.learner for r in self.rounds), default=0)


@dataclass(frozen=True)
class CloningRun:
    epochs: int
    seed: int
    steps: int
    """Demonstrated steps it was fitted to."""
    demonstrations: int
    train_accuracy: float | None = None
    train_mse: float | None = None

    def to_json(self) -> dict[str, Any]:
        return without_none(self)


@dataclass(frozen=True)
class ClonedConfig:
    """A primitive cloned from the demonstrations."""

    bc: CloningRun


@dataclass(frozen=True)
class DaggerRun:
    decisions: int
    rounds: int
    seed: int
    steps: int


@dataclass(frozen=True)
class DaggerConfig:
    """A primitive learned from an expert's answers in rounds (DAgger); the best round kept."""

    dagger: DaggerRun
    rounds: tuple[Round, ...]
    kept_round: int


@dataclass(frozen=True)
class OverConfig:
    """A policy over primitives: PPO whose actions run the primitives of `menu` to their ends."""

    ppo: PPOConfig
    steps: int
    """PPO steps: decisions, each a whole run of a primitive."""
    menu: tuple[str, ...]
    segment: int
    """Steps a primitive of the menu that does not end at its goal runs for."""
    reward: str
    """What pays it: "goal" (a goal's discriminator) or "reward" (a learned reward model)."""
    reward_name: str
    reward_version: int
    env_steps: int | None = None
    """The env steps its training took, every step of every decision's run (None: trained
    before they were counted)."""

    def __post_init__(self) -> None:
        # Read back from a row as well: a segment of 0 would end every fixed run at once.
        SEGMENT_STEPS.check("its segment", self.segment)

    def to_json(self) -> dict[str, Any]:
        return without_none(self)


PrimitiveConfig = GoalConfig | TaskConfig | ClonedConfig | DaggerConfig | OverConfig

CONFIGS: dict[str, type[PrimitiveConfig]] = {
    "goal": GoalConfig,
    "reward": TaskConfig,
    "true-reward": TaskConfig,
    "bc": ClonedConfig,
    "dagger": DaggerConfig,
    "over": OverConfig,
}
"""The record each kind of primitive stores."""


def config_of(kind: str, raw: Any, where: str) -> PrimitiveConfig:
    if kind not in CONFIGS:
        raise PrimerError(f"{where}: unknown kind {kind!r}; run `primer doctor`")
    try:
        config = load(CONFIGS[kind], raw, where)
        _counts_checked(config, where)
        if isinstance(config, TaskConfig | DaggerConfig):
            _rounds_checked(config.rounds, where)
    except PrimerError as exc:
        raise PrimerError(f"{exc} (in primer.sqlite; run `primer doctor`)") from None
    return config
