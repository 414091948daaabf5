"""The discriminator training job (quick, so it restarts from scratch on resume)."""

from dataclasses import asdict, fields
from typing import TYPE_CHECKING, Any

import numpy as np

from core.discriminator import DiscriminatorConfig, check_trainable, train_discriminator
from core.goals import get_goal
from core.jobs import Job, submit
from core.labels import label_counts
from core.workspace import Workspace

if TYPE_CHECKING:
    from core.jobrunner import JobContext


def submit_discriminator(ws: Workspace, goal: str, ignore: tuple[int, ...] | None = None) -> Job:
    """Queue a discriminator job after the checks its training makes (enough labels of each
    class), so a goal that cannot be trained is an error now, not a failed job later. It
    ignores the observation components the goal ignores, unless `ignore` says otherwise."""
    settings = get_goal(ws, goal)
    if ignore is None:
        ignore = settings.ignore
    c = label_counts(ws, goal)
    check_trainable(np.array([1] * c["positive"] + [0] * c["negative"]), goal, DiscriminatorConfig())
    conf: dict[str, Any] = {"goal": goal}
    if ignore:
        conf["discriminator"] = {"ignore": list(ignore)}
    return submit(ws, "discriminator", goal, conf, total=1)


def config_from(raw: dict[str, Any]) -> DiscriminatorConfig:
    known = {f.name for f in fields(DiscriminatorConfig)}
    values: dict[str, Any] = {
        k: tuple(v) if k in ("hidden", "ignore") else v for k, v in raw.items() if k in known
    }
    return DiscriminatorConfig(**values)


def run_discriminator_job(ctx: "JobContext") -> dict[str, Any]:
    goal = ctx.job.config["goal"]
    cfg = config_from(ctx.job.config.get("discriminator", {}))
    ctx.progress(0, 1, force=True)
    info = train_discriminator(ctx.ws, goal, cfg)
    ctx.progress(1, 1, force=True, **{k: v for k, v in info.metrics.items() if k in ("accuracy", "brier")})
    return {"discriminator": info.to_json(), "config": asdict(cfg)}
