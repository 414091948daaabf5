"""Evaluate a primitive on unseen seeds with the definitions of docs/method.md.

Episodes run in lockstep so the policy (and the discriminator) see one batch
per step. Seeds start at EVAL_SEED_BASE, a range recording and training never
use. Hold rate is the fraction of steps in [warmup, horizon) at which the
goal's preset predicate holds, averaged per episode.
"""

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from core.discriminator import load_discriminator
from core.envs import make_env
from core.errors import PrimerError
from core.goals import get_goal
from core.lunar import is_lunar_lander, landed
from core.ppo import EVAL_SEED_BASE
from core.presets import load_preset
from core.primitives import load_policy
from core.stats import mean_ci, wilson
from core.workspace import Workspace


@dataclass(frozen=True)
class EvalConfig:
    episodes: int = 50
    """Evaluation episodes (each with its own unseen seed)."""
    seed: int = EVAL_SEED_BASE
    """First reset seed."""
    deterministic: bool = True
    """Take the most likely action instead of sampling."""
    warmup: int = 50
    """First step counted in the hold rate."""
    horizon: int = 200
    """Steps from here on are not counted in the hold rate."""


def run_episodes(ws: Workspace, policy: Any, cfg: EvalConfig) -> list[dict[str, Any]]:
    """Roll out `cfg.episodes` episodes in lockstep; per episode obs, actions, return, landed."""
    envs = [make_env(ws.env_id, ws.env_kwargs) for _ in range(cfg.episodes)]
    obs = [env.reset(seed=cfg.seed + i)[0] for i, env in enumerate(envs)]
    out: list[dict[str, Any]] = [
        {"seed": cfg.seed + i, "obs": [o], "actions": [], "rewards": [], "return": 0.0, "landed": False}
        for i, o in enumerate(obs)
    ]
    active = list(range(len(envs)))
    policy.reset(cfg.seed)
    while active:
        acts = policy.act_batch(np.stack([obs[i] for i in active]))
        still = []
        for i, a in zip(active, acts, strict=True):
            o, r, term, trunc, _ = envs[i].step(int(a))
            ep = out[i]
            ep["actions"].append(int(a))
            ep["obs"].append(o)
            ep["rewards"].append(float(r))
            ep["return"] += float(r)
            obs[i] = o
            if term or trunc:
                ep["landed"] = landed(envs[i], term, o)
                ep["terminated"] = bool(term)
                ep["length"] = len(ep["actions"])
            else:
                still.append(i)
        active = still
    for env in envs:
        env.close()
    return out


def evaluate(ws: Workspace, name: str, cfg: EvalConfig | None = None, reuse: bool = False) -> dict[str, Any]:
    """Evaluate and store the report with the primitive's version; with `reuse`, a report stored
    for this version and these settings is returned instead of running it again."""
    from core.evaluations import store_evaluation, stored_evaluation

    cfg = cfg or EvalConfig()
    if cfg.episodes < 1:
        raise PrimerError("--episodes must be at least 1")
    if reuse and (kept := stored_evaluation(ws, name, cfg)) is not None:
        return kept
    report = _evaluate(ws, name, cfg)
    store_evaluation(ws, name, cfg, report)
    return report


def _evaluate(ws: Workspace, name: str, cfg: EvalConfig) -> dict[str, Any]:
    policy = load_policy(ws, name, deterministic=cfg.deterministic)
    episodes = run_episodes(ws, policy, cfg)
    returns = [e["return"] for e in episodes]
    m, lo, hi = mean_ci(returns)
    report: dict[str, Any] = {
        "primitive": name,
        "episodes": cfg.episodes,
        "seeds": [cfg.seed, cfg.seed + cfg.episodes - 1],
        "return": {"mean": m, "ci95": [lo, hi]},
        "episode_length": float(np.mean([e["length"] for e in episodes])),
    }
    goal_name = policy.info.goal if policy.info else None
    if goal_name:
        goal = get_goal(ws, goal_name)
        report["goal"] = goal_name
        report.update(_goal_scores(ws, goal_name, goal.features, goal.preset, episodes, cfg))
    if is_lunar_lander(ws.env_id):
        k = sum(e["landed"] for e in episodes)
        lo, hi = wilson(k, cfg.episodes)
        report["landing"] = {"rate": k / cfg.episodes, "landed": k, "ci95": [lo, hi]}
    return report


def evaluate_both(ws: Workspace, name: str, cfg: EvalConfig | None = None) -> dict[str, Any]:
    """`evaluate` with the most likely actions, and under "sampled" the same with sampled actions
    (SB3's `predict` samples by default, and a policy can land 99% one way and 54% the other)."""
    cfg = replace(cfg or EvalConfig(), deterministic=True)
    report = evaluate(ws, name, cfg)
    report["sampled"] = evaluate(ws, name, replace(cfg, deterministic=False))
    return report


def cluster_ci(k: np.ndarray, n: np.ndarray, resamples: int = 2000) -> tuple[float, float]:
    """95% bootstrap interval of sum(k)/sum(n), resampling whole episodes (steps correlate)."""
    if len(n) == 0:
        return (float("nan"), float("nan"))
    rng = np.random.default_rng(0)
    idx = rng.integers(0, len(n), size=(resamples, len(n)))
    rates = k[idx].sum(axis=1) / np.maximum(n[idx].sum(axis=1), 1)
    return (float(np.quantile(rates, 0.025)), float(np.quantile(rates, 0.975)))


def hold_window(e: dict[str, Any], cfg: EvalConfig, with_action: bool) -> tuple[np.ndarray, np.ndarray]:
    """Observations and actions of episode `e` at the steps a hold rate counts."""
    last = len(e["actions"]) if with_action else len(e["obs"])
    steps = np.arange(cfg.warmup, min(cfg.horizon, last))
    return np.asarray(e["obs"])[steps], np.asarray(e["actions"] + [0])[steps]


def _goal_scores(
    ws: Workspace,
    goal_name: str,
    features: str,
    preset_name: str | None,
    episodes: list[dict[str, Any]],
    cfg: EvalConfig,
) -> dict[str, Any]:
    out: dict[str, Any] = {}
    with_action = features == "obs+action"
    disc = load_discriminator(ws, goal_name)
    scores = []
    for e in episodes:
        obs = np.asarray(e["obs"][:-1] if with_action else e["obs"])
        scores.append(float(disc.prob(obs, np.asarray(e["actions"]) if with_action else None).mean()))
    m, lo, hi = mean_ci(scores)
    out["discriminator_score"] = {"mean": m, "ci95": [lo, hi]}
    if preset_name:
        preset = load_preset(preset_name)
        held, counted = [], []
        for e in episodes:
            obs, acts = hold_window(e, cfg, with_action)
            if len(obs):
                held.append(int(preset.holds(obs, acts if preset.uses_action else None).sum()))
                counted.append(len(obs))
        k, n = np.asarray(held), np.asarray(counted)
        rate = float(k.sum() / n.sum()) if n.sum() else float("nan")
        out["hold_rate"] = {
            "mean": rate,
            "ci95": list(cluster_ci(k, n)),
            "preset": preset_name,
            "window": [cfg.warmup, cfg.horizon],
            "episodes_counted": len(n),
            "steps_counted": int(n.sum()),
        }
    return out
