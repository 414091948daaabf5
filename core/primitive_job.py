"""The PPO job that turns a goal's discriminator into a behavioral primitive.

Checkpoints every `checkpoint_every` env steps; a resumed job loads the last
checkpoint and trains only the remaining steps, so it ends at the right total.
A cancel (SIGTERM) stops at the next env step and saves a checkpoint first.
With `candidates > 1` the job trains that many seeds one after another (each
with its own checkpoint folder) and keeps the best (`core.selection`).
"""

import json
import time
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback

from core.discriminator import Discriminator, get_discriminator_info
from core.envs import validate_env
from core.errors import PrimerError
from core.fileio import write_bytes_atomic
from core.goals import get_goal
from core.jobs import Job, submit
from core.policy_store import load_ppo, save_policy
from core.ppo import DEFAULT_CANDIDATES, PPOConfig, make_vec_env, ppo_kwargs
from core.primitives import PrimitivePolicy, register_primitive
from core.rewards import DiscriminatorReward
from core.selection import objective_score
from core.workspace import Workspace

if TYPE_CHECKING:
    from core.jobrunner import JobContext


class PPOProgress(BaseCallback):
    """Reports a candidate's steps as `offset + steps` of the job's `grand_total`."""

    def __init__(
        self, ctx: "JobContext", total: int, ckpt: Path, every: int, offset: int = 0, grand_total: int = 0
    ) -> None:
        super().__init__()
        self.ctx, self.total, self.ckpt, self.every = ctx, total, ckpt, every
        self.offset, self.grand_total = offset, grand_total or total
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
        self.ctx.progress(self.offset + self.num_timesteps, self.grand_total, **metrics)
        if self.num_timesteps >= self.next_ckpt:
            save_checkpoint(self.model, self.ckpt)  # type: ignore[arg-type]
            self.next_ckpt += self.every


def save_checkpoint(model: PPO, ckpt: Path) -> None:
    save_policy(model, ckpt, optimizer=True)
    write_bytes_atomic(ckpt / "state.json", json.dumps({"num_timesteps": int(model.num_timesteps)}).encode())


def submit_goal_primitive(
    ws: Workspace,
    name: str,
    goal: str,
    steps: int,
    cfg: PPOConfig | None = None,
    candidates: int = DEFAULT_CANDIDATES,
) -> Job:
    """Start the job that trains primitive `name` on goal `goal`'s latest discriminator, with
    the goal's absorbing end unless `cfg` sets one."""
    if steps < 1 or candidates < 1:
        raise PrimerError("steps and candidates must be at least 1")
    cfg = cfg or PPOConfig()
    if cfg.absorbing is None:
        cfg = replace(cfg, absorbing=get_goal(ws, goal).absorbing)
    conf = {
        "primitive": name,
        "goal": goal,
        "disc_version": get_discriminator_info(ws, goal).version,
        "steps": steps,
        "candidates": candidates,
        "ppo": cfg.to_json(),
    }
    return submit(ws, "ppo", name, conf, total=steps * candidates)


def run_ppo_job(ctx: "JobContext") -> dict[str, Any]:
    """Train `candidates` PPO runs (seeds `seed`, `seed + 1`, ...) of `steps` each; keep the one
    whose own objective is best on validation seeds (`core.selection`)."""
    conf = ctx.job.config
    cfg = PPOConfig.from_json(conf.get("ppo", {}))
    steps = int(conf["steps"])
    n = int(conf.get("candidates", 1))
    info = get_discriminator_info(ctx.ws, conf["goal"], conf.get("disc_version"))
    disc = Discriminator(ctx.ws, info)
    features = get_goal(ctx.ws, conf["goal"]).features
    absorbing = cfg.absorbing_for(features)
    horizon = validate_env(ctx.ws.env_id, ctx.ws.env_kwargs).max_episode_steps or 1000
    t0 = time.monotonic()
    models: list[PPO] = []
    for i in range(n):
        c = replace(cfg, seed=cfg.seed + i)
        venv = DiscriminatorReward(
            make_vec_env(ctx.ws.env_id, ctx.ws.env_kwargs, c),
            disc,
            absorbing=absorbing,
            gamma=c.gamma,
            horizon=horizon,
            log_floor=c.prob_floor if c.reward == "log_prob" else None,
        )
        # Candidate 0 keeps the plain `checkpoint` folder, so a one-candidate job looks as before.
        ckpt = ctx.dir / ("checkpoint" if i == 0 else f"checkpoint-{i}")
        model = _train(ctx, venv, c, steps, ckpt, offset=i * steps, grand_total=n * steps)
        if ctx.cancel_requested:
            return {"steps": i * steps + int(model.num_timesteps)}
        venv.close()
        models.append(model)
    scores: list[float] = []
    if n > 1:
        for i, model in enumerate(models):
            policy = PrimitivePolicy(model, conf["primitive"], deterministic=True)
            scores.append(objective_score(ctx.ws, policy, disc, features == "obs+action", absorbing, horizon))
            ctx.progress(n * steps, n * steps, force=True, candidate=i, seed=cfg.seed + i, score=scores[i])
    best = int(np.argmax(scores)) if scores else 0
    seconds = time.monotonic() - t0 + float(conf.get("seconds_before", 0.0))
    config: dict[str, Any] = {
        "ppo": replace(cfg, seed=cfg.seed + best).to_json(),
        "steps": steps,
        "goal": conf["goal"],
        "discriminator_version": info.version,
    }
    if n > 1:
        config["candidates"] = [{"seed": cfg.seed + i, "score": s} for i, s in enumerate(scores)]
    prim = register_primitive(
        ctx.ws,
        models[best],
        name=conf["primitive"],
        kind="goal",
        goal=conf["goal"],
        disc_id=info.id,
        job_id=ctx.job.id,
        config=config,
        steps=int(models[best].num_timesteps),
        seconds=seconds,
    )
    out: dict[str, Any] = {"primitive": prim.name, "steps": prim.steps, "seconds": round(seconds, 1)}
    if n > 1:
        out["candidates"] = config["candidates"]
        out["chosen_seed"] = cfg.seed + best
    return out


def _train(
    ctx: "JobContext", venv: Any, cfg: PPOConfig, total: int, ckpt: Path, offset: int, grand_total: int
) -> PPO:
    """One PPO run to `total` steps, resuming from `ckpt` if it holds a checkpoint."""
    tb = str(ctx.dir / "tensorboard")
    done = 0
    if (ckpt / "state.json").exists():
        done = int(json.loads((ckpt / "state.json").read_text())["num_timesteps"])
        model = load_ppo(ckpt, env=venv, tensorboard_log=tb)
    else:
        model = PPO("MlpPolicy", venv, tensorboard_log=tb, **ppo_kwargs(cfg))
    ctx.progress(offset + done, grand_total, force=True)
    callback = PPOProgress(ctx, total, ckpt, cfg.checkpoint_every, offset, grand_total)
    if total > done:
        model.learn(
            total_timesteps=total - done,
            callback=callback,
            reset_num_timesteps=done == 0,
            tb_log_name=f"ppo-seed{cfg.seed}",
        )
        save_checkpoint(model, ckpt)  # cancelled or finished: a resumed job picks up from here
    ctx.progress(offset + model.num_timesteps, grand_total, force=True)
    return model
