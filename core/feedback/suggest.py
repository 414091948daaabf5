"""Active labelling: which unlabelled frames would teach a goal's discriminator most.

A frame scores high where the discriminator is unsure (probability near 0.5)
and where its ensemble members disagree. Picks are spread out: at most a few
per episode and never two within `min_gap` steps, because neighbouring frames
are nearly the same example. Before a discriminator can be trained (too few
labels, or one class only) suggestions are random frames spread over episodes.
"""

import math
from collections.abc import Iterable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from core.common.errors import PrimerError
from core.envs.env import validate_env
from core.learn.discriminator import (
    DiscriminatorConfig,
    check_fitted,
    check_trainable,
    discriminator_config,
    ensemble_probs,
    fit_ensemble,
    labelled_dataset,
    mask_features,
)
from core.learn.features import goal_features
from core.learn.nets import MLP
from core.store.goals import get_goal, goal_ignore
from core.store.labels import unlabelled_steps
from core.store.workspace import Workspace

QUICK = DiscriminatorConfig(max_epochs=150, patience=20)
"""The quick fit that scores frames for suggestions, where the env kit says nothing of its fit."""


def quick_fit(env_id: str) -> DiscriminatorConfig:
    """The fit that scores frames for suggestions: `QUICK`, with the kit's changes where it
    gives some (a grid's goals stop on a plateau far past `QUICK`'s epochs, and an ensemble
    stopped there scores frames by the phase alone: docs/doorkey.md, attempt 23)."""
    return discriminator_config(env_id, base=QUICK)


def spread_at_random(goal: str, picks: "list[Suggestion]") -> str | None:
    """What to say of `picks` that are random frames (too few labels to score frames by), else
    None: a list of them reads as the frames that would teach most."""
    if not picks or not all(math.isnan(s.probability) for s in picks):
        return None
    return (
        f"frames spread at random: {goal!r} has too few labels to score frames by"
        f" (at least 3 of each class and {QUICK.min_labels} in all)"
    )


@dataclass(frozen=True)
class Suggestion:
    episode: int
    step: int
    probability: float
    disagreement: float
    score: float

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


def unlabelled_frames(
    ws: Workspace, goal_name: str, episodes: Iterable[int] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(episode, step) refs and features of every labelable, unlabelled frame (of `episodes`)."""
    goal = get_goal(ws, goal_name)
    n_actions = validate_env(ws.env_id, ws.env_kwargs).n_actions
    refs, feats = [], []
    for episode, ro, steps in unlabelled_steps(ws, goal, episodes):
        acts = ro.actions[steps] if goal.features == "obs+action" else None
        feats.append(goal_features(goal.features, ro.observations[steps], acts, n_actions))
        refs.append(np.stack([np.full(len(steps), episode), steps], axis=1))
    if not refs:
        return np.zeros((0, 2), np.int64), np.zeros((0, 1), np.float32)
    return np.concatenate(refs), np.concatenate(feats)


def spread_pick(refs: np.ndarray, score: np.ndarray, count: int, min_gap: int = 5) -> list[int]:
    """Indices of the best-scoring rows, spread over episodes and apart within one."""
    n_eps = len(np.unique(refs[:, 0]))
    per_episode = max(1, math.ceil(2 * count / max(n_eps, 1)))
    taken: dict[int, list[int]] = {}
    picks: list[int] = []
    for i in np.argsort(-score, kind="stable"):
        ep, step = int(refs[i, 0]), int(refs[i, 1])
        mine = taken.setdefault(ep, [])
        if len(mine) >= per_episode or any(abs(step - s) < min_gap for s in mine):
            continue
        mine.append(step)
        picks.append(int(i))
        if len(picks) == count:
            break
    return picks


class NothingToLabel(PrimerError):
    """Every frame (of the episodes asked about) already has a label for the goal."""


def suggest(
    ws: Workspace,
    goal_name: str,
    count: int,
    seed: int = 0,
    members: list[MLP] | None = None,
    explore: float = 0.2,
    ignore: tuple[int, ...] | None = None,
    episodes: Iterable[int] | None = None,
) -> list[Suggestion]:
    """`count` frames to label next, best first.

    A share `explore` of them are random unlabelled frames: uncertainty alone only
    refines the boundary the discriminator has already drawn, and never finds goal
    states in a region it confidently calls negative. The ensemble ignores the same
    observation components as the goal's discriminator (the goal's setting, or `ignore`), so
    it is unsure where that discriminator would be. `episodes` limits the frames to those episodes.
    """
    if count < 1:
        raise PrimerError("--count must be at least 1")
    if ignore is None:
        ignore = goal_ignore(ws, goal_name)
    refs, feats = unlabelled_frames(ws, goal_name, episodes)
    if len(refs) == 0:
        raise NothingToLabel(f"every frame is labelled for {goal_name!r}; record more episodes")
    feats = mask_features(feats, ignore)
    if members is None:
        quick = quick_fit(ws.env_id)
        x, y, _ = labelled_dataset(ws, get_goal(ws, goal_name))
        x = mask_features(x, ignore)
        try:
            check_trainable(y, goal_name, quick, held_out=False)
        except PrimerError:
            rng = np.random.default_rng(seed)
            picks = spread_pick(refs, rng.random(len(refs)), count)
            return [
                Suggestion(int(refs[i, 0]), int(refs[i, 1]), float("nan"), float("nan"), 0.0) for i in picks
            ]
        members, _ = fit_ensemble(x, y, quick)
        check_fitted(members)
    probs = ensemble_probs(members, feats)
    p, spread = probs.mean(axis=0), probs.std(axis=0)
    score = (1.0 - np.abs(2.0 * p - 1.0)) + 2.0 * spread
    n_random = round(explore * count)
    if n_random:
        # Random picks rank after every scored one; spread_pick keeps them apart too.
        rng = np.random.default_rng(seed)
        chosen = rng.choice(len(score), size=min(n_random, len(score)), replace=False)
        boosted = score.copy()
        boosted[chosen] = score.max() + 1.0 + rng.random(len(chosen))
        best = spread_pick(refs, score, count - n_random)
        extra = [i for i in spread_pick(refs, boosted, n_random) if i not in best]
        picks = best + extra[:n_random]
    else:
        picks = spread_pick(refs, score, count)
    return [
        Suggestion(int(refs[i, 0]), int(refs[i, 1]), float(p[i]), float(spread[i]), float(score[i]))
        for i in picks
    ]
