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
from core.envkits import kit_for
from core.envs import EnvSource, action_space_of, as_actions, make_env
from core.goals import get_goal
from core.presets import load_preset
from core.primitives import load_policy
from core.replay import env_action
from core.seeds import EVAL_EPISODES, EVAL_SEED_BASE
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

    def __post_init__(self) -> None:
        EVAL_EPISODES.check("--episodes", self.episodes)


def run_episodes(ws: EnvSource, policy: Any, cfg: EvalConfig) -> list[dict[str, Any]]:
    """Roll out `cfg.episodes` episodes in lockstep; per episode obs, actions, return, and
    success (True, False, or None where the env's kit cannot tell)."""
    kit = kit_for(ws.env_id)
    space = action_space_of(ws.env_id, ws.env_kwargs)
    envs = [make_env(ws.env_id, ws.env_kwargs) for _ in range(cfg.episodes)]
    obs = [env.reset(seed=cfg.seed + i)[0] for i, env in enumerate(envs)]
    out: list[dict[str, Any]] = [
        {"seed": cfg.seed + i, "obs": [o], "actions": [], "rewards": [], "return": 0.0, "success": None}
        for i, o in enumerate(obs)
    ]
    active = list(range(len(envs)))
    policy.reset(cfg.seed)
    while active:
        acts = policy.act_batch(np.stack([obs[i] for i in active]))
        still = []
        for i, a in zip(active, acts, strict=True):
            a = env_action(a)
            o, r, term, trunc, info = envs[i].step(a)
            ep = out[i]
            ep["actions"].append(a)
            ep["obs"].append(o)
            ep["rewards"].append(float(r))
            ep["return"] += float(r)
            obs[i] = o
            if term or trunc:
                ep["success"] = kit.success(envs[i], o, float(r), bool(term), info)
                ep["terminated"] = bool(term)
                ep["length"] = len(ep["actions"])
            else:
                still.append(i)
        active = still
    for env in envs:
        env.close()
    for ep in out:
        ep["actions"] = as_actions(ep["actions"], space)
    return out


def evaluate(ws: Workspace, name: str, cfg: EvalConfig | None = None, reuse: bool = False) -> dict[str, Any]:
    """Evaluate and store the report with the primitive's version; with `reuse`, a report stored
    for this version and these settings is returned instead of running it again."""
    from core.evaluations import store_evaluation, stored_evaluation

    cfg = cfg or EvalConfig()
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
    report.update(success_report(ws.env_id, episodes))
    return report


def success_report(env_id: str, episodes: list[dict[str, Any]]) -> dict[str, Any]:
    """`{"success": {rate, count, ci95, name}}` where the env's kit judges success (an episode
    it cannot judge counts as no success), else nothing."""
    if all(e["success"] is None for e in episodes):
        return {}
    k, n = sum(bool(e["success"]) for e in episodes), len(episodes)
    lo, hi = wilson(k, n)
    return {"success": {"rate": k / n, "count": k, "ci95": [lo, hi], "name": kit_for(env_id).success_name}}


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
    acts = np.asarray(e["actions"])
    padded = np.concatenate([acts, np.zeros((1, *acts.shape[1:]), dtype=acts.dtype)])
    return np.asarray(e["obs"])[steps], padded[steps]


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
