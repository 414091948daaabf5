"""The discriminator training job (quick, so it restarts from scratch on resume)."""

from dataclasses import asdict, fields
from typing import TYPE_CHECKING, Any

from core.discriminator import DiscriminatorConfig, train_discriminator

if TYPE_CHECKING:
    from core.jobrunner import JobContext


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
