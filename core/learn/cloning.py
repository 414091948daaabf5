"""Behavioural cloning from demonstrations: the paper's comparison, and a start for PPO.

The data are the demonstrated steps (the chosen previews' observations and
actions, after each demonstration's start). The policy is an SB3 PPO policy
(`MlpPolicy`, the same network as every primitive) trained by cross-entropy on
those actions (the log-likelihood of each: cross-entropy for discrete actions, the
Gaussian's for continuous ones), so it exports, records and evaluates like any primitive, and a
PPO job can start from its weights.
"""

import time
from dataclasses import replace
from typing import Any

import numpy as np
import torch
from stable_baselines3 import PPO

from core.common.errors import PrimerError
from core.envs.env import EnvSource, make_env
from core.learn.ppo import PPOConfig, ppo_kwargs
from core.learn.primitive_config import ClonedConfig, CloningRun
from core.learn.primitives import PrimitiveInfo, check_new_primitive, register_primitive
from core.store.demonstrations import list_demos
from core.store.episodes import load_rollout
from core.store.workspace import Workspace


def demo_dataset(ws: Workspace) -> tuple[np.ndarray, np.ndarray, int]:
    """(observations, actions, demonstrations) of every saved demonstration's own steps."""
    xs, ys, n = [], [], 0
    for d in list_demos(ws):
        if d.episode_id is None or d.choices == 0:
            continue
        ro = load_rollout(ws, d.episode_id)
        xs.append(ro.observations[d.start_step : ro.length])
        ys.append(ro.actions[d.start_step :])
        n += 1
    if not xs:
        raise PrimerError("no demonstrations to clone yet: `primer demo`")
    ys_all = np.concatenate(ys)
    return (
        np.concatenate(xs).astype(np.float32),
        ys_all.astype(np.int64 if ys_all.dtype.kind in "iu" else np.float32),
        n,
    )


def bc_model(ws: EnvSource, obs: np.ndarray, actions: np.ndarray, cfg: PPOConfig, epochs: int = 30) -> PPO:
    env = make_env(ws.env_id, ws.env_kwargs)
    model = PPO("MlpPolicy", env, **ppo_kwargs(cfg))
    policy = model.policy
    opt = torch.optim.Adam(policy.parameters(), lr=1e-3)
    rng = np.random.default_rng(cfg.seed)
    x, y = torch.as_tensor(obs), torch.as_tensor(actions)
    for _ in range(epochs):
        order = rng.permutation(len(x))
        for k in range(0, len(order), 64):
            idx = torch.as_tensor(order[k : k + 64])
            _, log_prob, _ = policy.evaluate_actions(x[idx], y[idx])
            loss = -log_prob.mean()
            opt.zero_grad()
            loss.backward()  # type: ignore[no-untyped-call]
            opt.step()
    env.close()
    return model


def train_bc(ws: Workspace, name: str, epochs: int = 30, seed: int = 0) -> PrimitiveInfo:
    check_new_primitive(ws, name)
    if epochs < 1:
        raise PrimerError("--epochs must be at least 1")
    t0 = time.monotonic()
    obs, actions, demos = demo_dataset(ws)
    cfg = PPOConfig(seed=seed)
    model = bc_model(ws, obs, actions, cfg, epochs)
    with torch.no_grad():
        dist: Any = model.policy.get_distribution(torch.as_tensor(obs)).distribution
        run = CloningRun(epochs=epochs, seed=seed, steps=len(obs), demonstrations=demos)
        if hasattr(dist, "probs"):
            run = replace(run, train_accuracy=float((dist.probs.argmax(dim=1).numpy() == actions).mean()))
        else:  # continuous: how far the most likely action is from the demonstrated one
            run = replace(run, train_mse=float(((dist.mean.numpy() - actions) ** 2).mean()))
    return register_primitive(
        ws,
        model,
        name=name,
        kind="bc",
        goal=None,
        disc_id=None,
        job_id=None,
        config=ClonedConfig(run),
        steps=0,
        seconds=time.monotonic() - t0,
    )
