"""Pick the best of several PPO candidates by the objective they were trained on.

One PPO run of a few hundred thousand steps is a coin toss for some goals: the
same labels and settings held `left` on 0.68, 0.82 and 0.24 of steps with three
seeds (docs/primitives.md). A person would train a few and keep the one that
does best; so does a job with `candidates > 1`. The score uses only what the
person gave (the goal's discriminator), never the preset predicate: it is the
primitive's own reward per step of the time limit on validation seeds, with the
same absorbing end as in training. A primitive is used both ways, by its most
likely actions (evaluation, and a demonstration's previews with them) and by
sampled ones (SB3's `predict` samples by default; previews sample), and one
candidate can hold its goal 0.88 one way and 0.51 the other (docs/primitives.md):
the score is the worse of the two ways, so the candidate kept is good both ways.
"""

from typing import Any

import numpy as np

from core.common.seeds import VALIDATION_SEED_BASE
from core.envs.env import EnvSource
from core.learn.discriminator import Discriminator
from core.learn.evaluation import EvalConfig, run_episodes


def objective_score(
    ws: EnvSource,
    policy: Any,
    disc: Discriminator,
    with_action: bool,
    absorbing: bool,
    horizon: int,
    episodes: int = 20,
    seed: int = VALIDATION_SEED_BASE,
) -> float:
    """Mean reward per step of the horizon: sum of P(goal) over the episode, plus, if it
    terminated and ends are absorbing, its last reward for every step left; over `horizon`.
    The policy acts as it is set to (most likely or sampled actions)."""
    runs = run_episodes(ws, policy, EvalConfig(episodes=episodes, seed=seed))
    return objective_of(runs, disc, with_action, absorbing, horizon)


def objective_of(
    runs: list[dict[str, Any]], scorer: Any, with_action: bool, absorbing: bool, horizon: int
) -> float:
    """`objective_score` of episodes already run, under any per-step reward (`StepScorer`)."""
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
