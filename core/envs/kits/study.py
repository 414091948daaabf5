"""A case study as an env kit declares it: stages of goals, the primitives made from them, the
scripted demonstrator's plan and the task. Plain data: `core.study.casestudy` runs it, with the
settings `CaseStudyConfig` holds (`study_config`).
"""

from dataclasses import dataclass, field
from typing import Any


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
