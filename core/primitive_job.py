"""The PPO job that turns a goal's discriminator into a behavioral primitive.

Checkpoints every `checkpoint_every` env steps; a resumed job loads the last
checkpoint and trains only the remaining steps, so it ends at the right total.
A cancel (SIGTERM) stops at the next env step and saves a checkpoint first.
"""

import json
import os
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback

from core.discriminator import Discriminator, get_discriminator_info
from core.envs import validate_env
from core.goals import get_goal
from core.ppo import PPOConfig, make_vec_env, ppo_kwargs
from core.primitives import register_primitive
from core.rewards import DiscriminatorReward

if TYPE_CHECKING:
    from core.jobrunner import JobContext


class _Progress(BaseCallback):
    def __init__(self, ctx: "JobContext", total: int, ckpt: Path, every: int) -> None:
        super().__init__()
        self.ctx, self.total, self.ckpt, self.every = ctx, total, ckpt, every
        self.rewards: list[float] = []
        self.next_ckpt = 0

    def _on_training_start(self) -> None:
        self.next_ckpt = (self.num_timesteps // self.every + 1) * self.every

    def _on_step(self) -> bool:
        self.rewards.append(float(np.mean(self.locals["rewards"])))
        return not self.ctx.cancel_requested

    def _on_rollout_end(self) -> None:
        buf: list[dict[str, float]] = list(self.model.ep_info_buffer or [])
        metrics: dict[str, Any] = {
            "learned_reward_per_step": float(np.mean(self.rewards)) if self.rewards else 0.0,
            "env_return": float(np.mean([e["r"] for e in buf])) if buf else None,
            "episode_length": float(np.mean([e["l"] for e in buf])) if buf else None,
        }
        self.rewards = []
        self.ctx.progress(self.num_timesteps, self.total, **metrics)
        if self.num_timesteps >= self.next_ckpt:
            save_checkpoint(self.model, self.ckpt)  # type: ignore[arg-type]
            self.next_ckpt += self.every


def save_checkpoint(model: PPO, ckpt: Path) -> None:
    ckpt.mkdir(parents=True, exist_ok=True)
    model.save(ckpt / "model.tmp.zip")
    os.replace(ckpt / "model.tmp.zip", ckpt / "model.zip")
    (ckpt / "state.json").write_text(json.dumps({"num_timesteps": int(model.num_timesteps)}))


def run_ppo_job(ctx: "JobContext") -> dict[str, Any]:
    conf = ctx.job.config
    cfg = PPOConfig.from_json(conf.get("ppo", {}))
    total = int(conf["steps"])
    info = get_discriminator_info(ctx.ws, conf["goal"], conf.get("disc_version"))
    horizon = validate_env(ctx.ws.env_id, ctx.ws.env_kwargs).max_episode_steps or 1000
    venv = DiscriminatorReward(
        make_vec_env(ctx.ws.env_id, ctx.ws.env_kwargs, cfg),
        Discriminator(ctx.ws, info),
        absorbing=cfg.absorbing_for(get_goal(ctx.ws, conf["goal"]).features),
        gamma=cfg.gamma,
        horizon=horizon,
        log_floor=cfg.prob_floor if cfg.reward == "log_prob" else None,
    )
    ckpt = ctx.dir / "checkpoint"
    tb = str(ctx.dir / "tensorboard")
    done = 0
    if (ckpt / "state.json").exists():
        done = int(json.loads((ckpt / "state.json").read_text())["num_timesteps"])
        model = PPO.load(ckpt / "model.zip", env=venv, device="cpu", tensorboard_log=tb)
    else:
        model = PPO("MlpPolicy", venv, tensorboard_log=tb, **ppo_kwargs(cfg))
    t0 = time.monotonic()
    ctx.progress(done, total, force=True)
    callback = _Progress(ctx, total, ckpt, cfg.checkpoint_every)
    if total > done:
        model.learn(
            total_timesteps=total - done, callback=callback, reset_num_timesteps=done == 0, tb_log_name="ppo"
        )
    ctx.progress(model.num_timesteps, total, force=True)
    if ctx.cancel_requested:
        save_checkpoint(model, ckpt)
        return {"steps": int(model.num_timesteps)}
    seconds = time.monotonic() - t0 + float(conf.get("seconds_before", 0.0))
    prim = register_primitive(
        ctx.ws,
        model,
        name=conf["primitive"],
        kind="goal",
        goal=conf["goal"],
        disc_id=info.id,
        job_id=ctx.job.id,
        config={
            "ppo": cfg.to_json(),
            "steps": total,
            "goal": conf["goal"],
            "discriminator_version": info.version,
        },
        steps=int(model.num_timesteps),
        seconds=seconds,
    )
    venv.close()
    return {"primitive": prim.name, "steps": prim.steps, "seconds": round(seconds, 1)}
