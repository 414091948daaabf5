"""The discriminator job: a new version of a goal's discriminator from its labels (quick, so a
resumed one starts again from scratch)."""

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from core.common.typed_json import dump
from core.jobs.context import Cancelled
from core.jobs.queue import enqueue
from core.jobs.record import Job
from core.jobs.spec import JobKind, JobSpec
from core.jobs.work import Work, WorkContext
from core.learn.discriminator import (
    DiscriminatorConfig,
    DiscriminatorInfo,
    FitStopped,
    check_trainable,
    discriminator_config,
    fit_discriminator,
    save_discriminator,
    training_data,
)
from core.store.goals import get_goal, goal_ignore
from core.store.labels import label_counts
from core.store.workspace import Workspace

if TYPE_CHECKING:
    from core.jobs.context import JobContext


@dataclass(frozen=True)
class DiscriminatorSpec(JobSpec):
    """Train the next version of a goal's discriminator."""

    kind: ClassVar[str] = "discriminator"
    goal: str
    """The goal whose labels it learns from."""
    discriminator: DiscriminatorConfig = field(default_factory=DiscriminatorConfig)
    """How it is trained (the observation components it ignores among them)."""
    cpus: int = 1

    def total(self) -> int:
        return 1


def discriminator_spec(ws: Workspace, goal: str) -> DiscriminatorSpec:
    """The next discriminator of `goal` as it starts: ignoring the observation components the
    goal ignores and trusting the range the goal says (its labels' unless set), every other
    setting its env kit's (`EnvKit.discriminator_fit`), else the default. Change fields by
    name, then submit."""
    g = get_goal(ws, goal)
    cfg = discriminator_config(ws.env_id, goal_ignore(ws, goal))
    return DiscriminatorSpec(goal=goal, discriminator=replace(cfg, support_of=g.support_of or cfg.support_of))


def submit_discriminator(ws: Workspace, spec: DiscriminatorSpec) -> Job:
    """Queue a discriminator job after the checks its training makes (enough labels of each
    class), so a goal that cannot be trained is an error now, not a failed job later."""
    c = label_counts(ws, spec.goal)
    check_trainable(np.array([1] * c["positive"] + [0] * c["negative"]), spec.goal, spec.discriminator)
    return enqueue(ws, spec, spec.goal)


def fit_unit(w: WorkContext, x: np.ndarray, y: np.ndarray, cfg: DiscriminatorConfig) -> Any:
    w.progress(0, force=True)
    try:
        fitted = fit_discriminator(x, y, cfg, stop=lambda: w.cancel_requested)
    except FitStopped:
        raise Cancelled("cancelled while fitting: nothing stored") from None
    w.progress(1, force=True)
    return fitted


@dataclass(frozen=True)
class DiscriminatorResult:
    """The discriminator the job saved, and the settings it was fitted with."""

    discriminator: DiscriminatorInfo
    config: DiscriminatorConfig

    def to_json(self) -> dict[str, Any]:
        return {"discriminator": self.discriminator.to_json(), "config": dump(self.config)}


def run(ctx: "JobContext", spec: DiscriminatorSpec) -> DiscriminatorResult:
    cfg = spec.discriminator
    ctx.progress(0, 1, force=True)
    goal, x, y = training_data(ctx.ws, spec.goal, cfg)
    (fitted,) = ctx.executor.run(ctx, [Work(fit_unit, (x, y, cfg), "fit", 1, spec.cpus)])
    ctx.check_owned()  # still this runner's job: else nothing is stored
    info = save_discriminator(ctx.ws, goal, cfg, *fitted)
    ctx.progress(1, 1, force=True, **{k: v for k, v in info.metrics.items() if k in ("accuracy", "brier")})
    return DiscriminatorResult(info, cfg)


KIND = JobKind(DiscriminatorSpec, run, DiscriminatorResult)
