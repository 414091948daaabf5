"""The scripted labeller: a stand-in for a person that labels by a preset predicate.

It chooses unlabelled frames at random (seeded), balanced between classes where
the data allows, or, like a person following `primer suggest`, the frames the
tool suggests round by round, so that headless runs and tests exercise the same
labelling path as a person in the TUI. Its labels carry the preset as their
source, so they are never counted as human effort.
"""

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from core.common.errors import PrimerError
from core.store.episodes import load_rollout
from core.store.goals import get_goal, set_preset
from core.store.labels import list_labels, set_labels, unlabelled_steps
from core.store.presets import Preset, load_preset
from core.store.workspace import Workspace


@dataclass(frozen=True)
class Candidates:
    """Unlabelled frames of a goal with the predicate's verdict on each."""

    episodes: np.ndarray
    steps: np.ndarray
    truth: np.ndarray


def candidates(
    ws: Workspace, goal_name: str, preset: Preset, episodes: Iterable[int] | None = None
) -> Candidates:
    eps, steps, truth = [], [], []
    for episode, ro, idx in unlabelled_steps(ws, get_goal(ws, goal_name), episodes):
        acts = ro.actions[idx] if preset.uses_action else None
        eps.append(np.full(len(idx), episode))
        steps.append(idx)
        truth.append(preset.holds(ro.observations[idx], acts))
    if not eps:
        return Candidates(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0, bool))
    return Candidates(np.concatenate(eps), np.concatenate(steps), np.concatenate(truth))


def label_auto(
    ws: Workspace,
    goal_name: str,
    preset_name: str,
    count: int,
    seed: int = 0,
    episodes: Iterable[int] | None = None,
    noise: float = 0.0,
    balanced: bool = True,
) -> dict[str, int]:
    """Label `count` unlabelled frames of `goal_name` (from `episodes`, default all) by a preset;
    each label is wrong with probability `noise` (a labeller's slips). `balanced`: as many of
    each class as the frames allow; else frames as they come, drawn alike from all (what a
    person labelling a random sample sees: where a primitive exploits its reward, mostly the
    exploit, which suggestions skip when the discriminator is sure of it)."""
    if count < 1:
        raise PrimerError("--count must be at least 1")
    _check_noise(noise)
    preset = _checked_preset(ws, goal_name, preset_name)
    cand = candidates(ws, goal_name, preset, episodes)
    if len(cand.steps) == 0:
        raise PrimerError(f"no unlabelled frames left for goal {goal_name!r}; record more episodes")
    rng = np.random.default_rng(seed)
    if not balanced:
        chosen = rng.choice(len(cand.steps), min(count, len(cand.steps)), replace=False)
        return _stored_counts(ws, goal_name, preset, cand, chosen, noise, seed)
    pos = np.flatnonzero(cand.truth)
    neg = np.flatnonzero(~cand.truth)
    n_pos = min(len(pos), count // 2 + count % 2)
    n_neg = min(len(neg), count - n_pos)
    n_pos = min(len(pos), count - n_neg)  # top up from positives when negatives ran short
    chosen = np.concatenate([rng.choice(pos, n_pos, replace=False), rng.choice(neg, n_neg, replace=False)])
    return _stored_counts(ws, goal_name, preset, cand, chosen, noise, seed)


def _stored_counts(
    ws: Workspace,
    goal_name: str,
    preset: Preset,
    cand: Candidates,
    chosen: np.ndarray,
    noise: float,
    seed: int,
) -> dict[str, int]:
    """Label the `chosen` frames (with the labeller's slips) and count what was labelled."""
    judged = _slips(cand, chosen, noise, seed)
    new = _store(ws, goal_name, preset, judged, chosen)
    positive = int(judged.truth[chosen].sum())
    return {"positive": positive, "negative": len(chosen) - positive, "total": len(chosen), "new": new}


def _check_noise(noise: float) -> None:
    if not 0.0 <= noise <= 1.0:
        raise PrimerError(f"a label-noise rate is in [0, 1], not {noise}")


def _slips(cand: Candidates, chosen: np.ndarray, noise: float, seed: int) -> Candidates:
    """`cand` with the verdict on each `chosen` frame flipped with probability `noise` (drawn from
    a generator of its own, so the frames chosen do not depend on it)."""
    if noise <= 0:
        return cand
    truth = cand.truth.copy()
    flip = chosen[np.random.default_rng([seed, 104729]).random(len(chosen)) < noise]
    truth[flip] = ~truth[flip]
    return Candidates(cand.episodes, cand.steps, truth)


def _checked_preset(ws: Workspace, goal_name: str, preset_name: str) -> Preset:
    """The preset, if it can label this goal in this workspace."""
    preset = load_preset(preset_name)
    goal = get_goal(ws, goal_name)
    if preset.env_id and preset.env_id != ws.env_id:
        raise PrimerError(f"preset {preset_name} is for {preset.env_id}, this workspace is {ws.env_id}")
    if preset.uses_action and goal.features != "obs+action":
        raise PrimerError(
            f"preset {preset_name} judges actions, but goal {goal.name!r} has features "
            f"{goal.features!r}; create the goal with --features obs+action"
        )
    return preset


def _store(ws: Workspace, goal_name: str, preset: Preset, cand: Candidates, chosen: np.ndarray) -> int:
    """Label the `chosen` frames of `cand` by the preset's verdict, one call per episode and value;
    returns how many had no label before (another labeller may have got there first)."""
    new = 0
    for episode in np.unique(cand.episodes[chosen]):
        mine = chosen[cand.episodes[chosen] == episode]
        for value in (True, False):
            steps = [int(s) for s in cand.steps[mine][cand.truth[mine] == value]]
            if steps:
                change = set_labels(ws, goal_name, int(episode), steps, value, source=f"preset:{preset.name}")
                new += sum(old is None for old in change.before.values())
    goal = get_goal(ws, goal_name)
    if goal.preset is None:
        set_preset(ws, goal, preset.name)
    return new


def _judged(ws: Workspace, preset: Preset, refs: list[tuple[int, int]]) -> Candidates:
    """The preset's verdict on (episode, step) frames, reading each episode once."""
    eps = np.array([e for e, _ in refs], np.int64)
    steps = np.array([t for _, t in refs], np.int64)
    truth = np.zeros(len(refs), bool)
    for episode in np.unique(eps):
        at = np.flatnonzero(eps == episode)
        ro = load_rollout(ws, int(episode))
        acts = ro.actions[steps[at]] if preset.uses_action else None
        truth[at] = preset.holds(ro.observations[steps[at]], acts)
    return Candidates(eps, steps, truth)


SUGGEST_START = SUGGEST_ROUND = 40
"""Suggested labelling's random frames first (nothing to be unsure about before), and its
frames per round."""


def label_suggested(
    ws: Workspace,
    goal_name: str,
    preset_name: str,
    count: int,
    seed: int = 0,
    start: int = SUGGEST_START,
    per_round: int = SUGGEST_ROUND,
    ignore: tuple[int, ...] | None = None,
    episodes: Iterable[int] | None = None,
    noise: float = 0.0,
) -> dict[str, int]:
    """Label `count` frames (of `episodes`, default all) as a person following the tool's
    suggestions would: balanced random frames until the goal has `start` labels (there is
    nothing to be unsure about before), then rounds of `per_round` frames from `suggest`
    (its ensemble blind to `ignore`, default the goal's latest discriminator's), each
    labelled by the preset.

    Random frames of random episodes are mostly far from the goal's boundary; suggestions
    are the close calls (for `stable`, climbing just too fast), which a discriminator needs
    to draw the boundary where the goal has it (docs/primitives.md, S6). Each label is wrong
    with probability `noise`."""
    from core.feedback.suggest import (  # suggest imports the discriminator, which is heavy
        NothingToLabel,
        suggest,
    )

    if count < 1 or per_round < 1:
        raise PrimerError("--count and --per-round must be at least 1")
    _check_noise(noise)
    preset = _checked_preset(ws, goal_name, preset_name)
    first = min(count, start - len(list_labels(ws, goal_name)))
    counts = {"positive": 0, "negative": 0, "total": 0, "new": 0}
    if first > 0:
        counts = label_auto(ws, goal_name, preset_name, first, seed=seed, episodes=episodes, noise=noise)
    n, rounds = counts["total"], 0
    while n < count:
        try:
            picks = suggest(
                ws, goal_name, min(per_round, count - n), seed=seed + n, ignore=ignore, episodes=episodes
            )
        except NothingToLabel:
            break  # what was labelled so far is stored, and the count says how many
        if not picks:
            break
        chosen = np.arange(len(picks))
        cand = _slips(_judged(ws, preset, [(p.episode, p.step) for p in picks]), chosen, noise, seed + n)
        counts["new"] += _store(ws, goal_name, preset, cand, chosen)
        positive = int(cand.truth.sum())
        counts["positive"] += positive
        counts["negative"] += len(picks) - positive
        n += len(picks)
        rounds += 1
    counts["total"] = n
    counts["rounds"] = rounds
    return counts
