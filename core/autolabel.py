"""The scripted labeller: a stand-in for a person that labels by a preset predicate.

It chooses unlabelled frames at random (seeded), balanced between classes where
the data allows, so that headless runs and tests exercise the same labelling path
as a person in the TUI. Its labels carry the preset as their source, so they are
never counted as human effort.
"""

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from core.episodes import list_episodes, load_rollout
from core.errors import PrimerError
from core.goals import get_goal, labelable_steps, set_preset
from core.labels import set_labels
from core.presets import Preset, load_preset
from core.workspace import Workspace


@dataclass(frozen=True)
class Candidates:
    """Unlabelled frames of a goal with the predicate's verdict on each."""

    episodes: np.ndarray
    steps: np.ndarray
    truth: np.ndarray


def candidates(
    ws: Workspace, goal_name: str, preset: Preset, episodes: Iterable[int] | None = None
) -> Candidates:
    goal = get_goal(ws, goal_name)
    labelled = {
        (int(r["episode_id"]), int(r["step"]))
        for r in ws.query("SELECT episode_id, step FROM labels WHERE goal_id = ?", (goal.id,))
    }
    eps, steps, truth = [], [], []
    allowed = None if episodes is None else set(episodes)
    for info in list_episodes(ws):
        if allowed is not None and info.id not in allowed:
            continue
        ro = load_rollout(ws, info.id)
        idx = np.fromiter(labelable_steps(goal, ro.length), dtype=np.int64)
        acts = ro.actions[idx] if preset.uses_action else None
        verdict = preset.holds(ro.observations[idx], acts)
        keep = np.array([(info.id, int(s)) not in labelled for s in idx], dtype=bool)
        eps.append(np.full(int(keep.sum()), info.id))
        steps.append(idx[keep])
        truth.append(verdict[keep])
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
) -> dict[str, int]:
    """Label `count` unlabelled frames of `goal_name` (from `episodes`, default all) by a preset."""
    if count < 1:
        raise PrimerError("--count must be at least 1")
    preset = load_preset(preset_name)
    goal = get_goal(ws, goal_name)
    if preset.env_id and preset.env_id != ws.env_id:
        raise PrimerError(f"preset {preset_name} is for {preset.env_id}, this workspace is {ws.env_id}")
    if preset.uses_action and goal.features != "obs+action":
        raise PrimerError(
            f"preset {preset_name} judges actions, but goal {goal.name!r} has features "
            f"{goal.features!r}; create the goal with --features obs+action"
        )
    cand = candidates(ws, goal_name, preset, episodes)
    if len(cand.steps) == 0:
        raise PrimerError(f"no unlabelled frames left for goal {goal_name!r}; record more episodes")
    rng = np.random.default_rng(seed)
    pos = np.flatnonzero(cand.truth)
    neg = np.flatnonzero(~cand.truth)
    n_pos = min(len(pos), count // 2 + count % 2)
    n_neg = min(len(neg), count - n_pos)
    n_pos = min(len(pos), count - n_neg)  # top up from positives when negatives ran short
    chosen = np.concatenate([rng.choice(pos, n_pos, replace=False), rng.choice(neg, n_neg, replace=False)])
    source = f"preset:{preset_name}"
    for episode in np.unique(cand.episodes[chosen]):
        mine = chosen[cand.episodes[chosen] == episode]
        for value in (True, False):
            steps = [int(s) for s in cand.steps[mine][cand.truth[mine] == value]]
            if steps:
                set_labels(ws, goal_name, int(episode), steps, value, source=source)
    if goal.preset is None:
        set_preset(ws, goal, preset_name)
    return {"positive": int(n_pos), "negative": int(n_neg), "total": int(n_pos + n_neg)}
