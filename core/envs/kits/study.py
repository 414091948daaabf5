"""A case study as an env kit declares it: stages of goals, the primitives made from them, the
scripted demonstrator's plan and the task. Plain data: `core.study.casestudy` runs it, with the
settings `CaseStudyConfig` holds (`study_config`).
"""

from dataclasses import dataclass, field
from typing import Any

from core.common.errors import PrimerError


@dataclass(frozen=True)
class Stage:
    """Goals labelled together, and where their frames come from."""

    goals: tuple[str, ...]
    on: str | None = None
    """Label them on episodes of this primitive (of an earlier stage, recorded first); None: on
    the random episodes."""


@dataclass(frozen=True)
class Study:
    """A case study as an env kit declares it. Each goal is made from its preset, as a person
    who makes the goal with `--preset` would, and takes the preset's settings."""

    name: str
    env_id: str
    presets: str
    """The preset file (`data/presets/NAME.json`) of the goals and the plan."""
    stages: tuple[Stage, ...]
    primitives: dict[str, str]
    """Primitive -> its goal, in the demonstration menu's order."""
    plan: str
    """The scripted demonstrator's plan, `FILE:PLAN`."""
    task: str
    """The name of the reward model and of the primitive trained on it."""
    about: str = ""
    segment: int = 20
    """Steps per demonstration choice (and per judged segment)."""
    repeats: tuple[int, ...] = ()
    """Discrete actions the demonstration menu offers besides the primitives (`repeat:A`)."""
    judge_plan: str | None = None
    """A plan whose controller the scripted judge looks ahead with (what is still to come
    from each segment's end), where the env's own reward says too little of progress; None:
    the judge values segments by their return and success alone."""
    settings: dict[str, Any] = field(default_factory=dict)
    """`CaseStudyConfig` fields this study sets otherwise than the defaults (budgets sized to
    its env); a user's own settings override them."""
    ends_at_goal: bool = False
    """The goal primitives are options that end at their goal (by the default rule), wherever
    they run: in previews, the chains of `after` and a policy over them."""
    after: dict[str, str] = field(default_factory=dict)
    """Primitive -> the primitive it is trained after (a curriculum: from where that one, run
    as its option after its own chain, ends at its goal). Those primitives end at their goal."""
    task_over: tuple[str, ...] = ()
    """The task is a policy over these primitives, trained on the reward learned from the
    demonstrations; empty: a primitive acting in the env, trained in rounds with judged pairs."""

    def __post_init__(self) -> None:
        """A kit's study that names a primitive it does not make is said when the kit loads."""
        names = set(self.primitives)
        wrong = sorted({*self.after, *self.after.values(), *self.task_over} - names)
        if wrong:
            raise PrimerError(
                f"case study {self.name!r} names primitives it does not make: {', '.join(wrong)}"
            )
        if self.after and not self.ends_at_goal:
            raise PrimerError(
                f"case study {self.name!r} trains after options: its primitives must end at their goal"
            )

    @property
    def goals(self) -> tuple[str, ...]:
        return tuple(g for s in self.stages for g in s.goals)

    def preset(self, goal: str) -> str:
        return f"{self.presets}:{goal}"

    @property
    def demo_who(self) -> str:
        return f"scripted:{self.plan}"

    def teacher(self, mistake: float) -> dict[str, Any]:
        """The scripted judge's settings (a preference job's `teacher`), for primer and for the
        baselines that are judged like it."""
        out: dict[str, Any] = {"mistake": mistake}
        if self.judge_plan:
            out["plan"] = self.judge_plan
        return out
