"""Pick the best of several PPO candidates by the objective they were trained on.

One PPO run of a few hundred thousand steps is a coin toss for some goals: the
same labels and settings held `left` on 0.68, 0.82 and 0.24 of steps with three
seeds (docs/primitives.md). A person would train a few and keep the one that
does best; so does a job with `candidates > 1`. The score uses only what the
person gave (the goal's discriminator), never the preset predicate, and it is
read as the hold rate is defined: the discriminator's mean probability over the
steps of the hold window (from the warm-up to its end) that the episodes have,
pooled, on validation seeds. (A score per step of the whole time limit was blind
to a goal done well and fast: a lander flying off the side ends its episode
early and scored 0.06-0.17 while it held its goal 0.82-0.90 of the window.) A
primitive is used both ways, by its most likely actions (evaluation, and a
demonstration's previews with them) and by sampled ones (SB3's `predict`
samples by default; previews sample), and one candidate can hold its goal 0.88
one way and 0.51 the other (docs/primitives.md): the score is the worse of the
two ways, so the candidate kept is good both ways.
"""

from typing import Any

import numpy as np

from core.common.seeds import VALIDATION_SEED_BASE
from core.envs.env import EnvSource
from core.learn.discriminator import Discriminator
from core.learn.evaluation import EvalConfig, hold_window, run_episodes


def hold_score(
    ws: EnvSource, policy: Any, disc: Discriminator, episodes: int = 20, seed: int = VALIDATION_SEED_BASE
) -> float:
    """A candidate's score: `hold_score_of` its episodes on validation seeds, acting as it is
    set to (most likely or sampled actions)."""
    cfg = EvalConfig(episodes=episodes, seed=seed)
    # No step past the window counts: episodes stop there (the steps before are the same).
    return hold_score_of(run_episodes(ws, policy, cfg, max_steps=cfg.horizon), disc, cfg)


def hold_score_of(runs: list[dict[str, Any]], disc: Discriminator, cfg: EvalConfig) -> float:
    """The discriminator's calibrated probability (not the tempered reward PPO was paid) over
    the steps a hold rate counts (`cfg.warmup` up to `cfg.horizon`, those the episodes have),
    pooled over episodes as the hold rate is; 0 if no episode reaches the window."""
    with_action = disc.features == "obs+action"
    total, steps = 0.0, 0
    for e in runs:
        obs, acts = hold_window(e, cfg, with_action)
        if len(obs):
            total += float(np.sum(disc.prob(obs, acts if with_action else None)))
            steps += len(obs)
    return total / steps if steps else 0.0


def objective_of(
    runs: list[dict[str, Any]], scorer: Any, with_action: bool, absorbing: bool, horizon: int
) -> float:
    """Mean reward per step of the horizon, of episodes already run under any per-step reward
    (`StepScorer`): its sum over each episode, plus, if it terminated and ends are absorbing,
    its last reward for every step left; over `horizon`. A task's score (a `landed` goal's
    discriminator judging a learner's rounds), where ending early and well is paid to the end."""
    scores = []
    for e in runs:
        obs = np.asarray(e["obs"])
        p = scorer.score(obs[:-1], np.asarray(e["actions"])) if with_action else scorer.score(obs[1:])
        total = float(p.sum())
        if absorbing and e["terminated"] and len(p):
            total += float(p[-1]) * max(horizon - len(p), 0)
        scores.append(total / horizon)
    return float(np.mean(scores))


def both_ways(score: Any, model: Any) -> dict[str, float]:
    """`score(policy)` with `model`'s most likely actions and with sampled ones, and the worse
    of the two as the candidate's score."""
    from core.learn.primitives import PrimitivePolicy

    ways = {
        "most_likely": score(PrimitivePolicy(model, "candidate", deterministic=True)),
        "sampled": score(PrimitivePolicy(model, "candidate", deterministic=False)),
    }
    return {"score": min(ways.values()), **ways}
