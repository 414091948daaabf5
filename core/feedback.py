"""Feedback on the learner's own behaviour: its segments, and a scripted judge comparing them.

A reward model learned only from comparisons near the demonstrations says
little about the states PPO visits on its way (docs/method.md); each round of a
preference job therefore rolls out the learner, cuts its episodes into
segments, and asks a judge which of two segments is better. The scripted judge
stands in for a person watching both clips: the one with the higher env return
wins, a landing between the flags counts `landing_bonus` more (as the scripted
demonstrator values it). Its comparisons have source `judge` and count as
human effort.
"""

from typing import Any

import numpy as np

from core.comparisons import store_comparisons
from core.previews import Segment
from core.workspace import Workspace

JUDGE = "scripted:judge"
FEEDBACK_SEED_BASE = 600_000
"""Reset seeds of the learner rollouts shown to the judge (apart from training, validation, evaluation)."""


def learner_segments(
    ws: Workspace, policy: Any, episodes: int, seed: int, length: int
) -> tuple[list[Segment], list[dict[str, Any]]]:
    """Roll out `policy` (a batched `Policy`) and cut each episode into segments of `length`."""
    from core.evaluate import EvalConfig, run_episodes

    runs = run_episodes(ws, policy, EvalConfig(episodes=episodes, seed=seed))
    segs: list[Segment] = []
    for e in runs:
        acts = np.asarray(e["actions"], dtype=np.int64)
        obs = np.asarray(e["obs"], dtype=np.float32)
        rewards = np.asarray(e["rewards"], dtype=np.float64)
        for start in range(0, len(acts), length):
            end = min(start + length, len(acts))
            last = end == len(acts)
            segs.append(
                Segment(
                    env_id=ws.env_id,
                    seed=int(e["seed"]),
                    prefix=acts[:start],
                    actions=acts[start:end],
                    observations=obs[start : end + 1],
                    rewards=rewards[start:end],
                    terminated=last and bool(e["terminated"]),
                    truncated=last and not bool(e["terminated"]),
                    label="learner",
                    landed=last and bool(e["landed"]),
                )
            )
    return segs, runs


def judge_value(seg: Segment, landing_bonus: float) -> float:
    return seg.ret + (landing_bonus if seg.landed else 0.0)


def judge(
    segments: list[Segment],
    pairs: int,
    rng: np.random.Generator,
    landing_bonus: float = 200.0,
    choose: Any = None,
) -> list[tuple[Segment, Segment]]:
    """`pairs` judged (better, worse) pairs; `choose(candidates)` picks which pairs to show
    (default: at random); ties are not judged."""
    candidates = [(int(i), int(j)) for i, j in rng.integers(0, len(segments), size=(pairs * 4, 2)) if i != j]
    shown = choose(candidates) if choose is not None else candidates
    out = []
    for i, j in shown:
        a, b = segments[i], segments[j]
        va, vb = judge_value(a, landing_bonus), judge_value(b, landing_bonus)
        if va != vb:
            out.append((a, b) if va > vb else (b, a))
        if len(out) >= pairs:
            break
    return out


def store_judged(ws: Workspace, judged: list[tuple[Segment, Segment]], who: str = JUDGE) -> int:
    """Store judged pairs as `judge` comparisons; returns how many."""
    return store_pairs(ws, judged, "judge", who)


def landing_rate(runs: list[dict[str, Any]]) -> float:
    return float(np.mean([e["landed"] for e in runs])) if runs else 0.0


RULE = "rule:demonstration-over-learner"


def demonstrated_segments(ws: Workspace) -> list[Segment]:
    """Every chosen preview of every demonstration (the segments a person picked)."""
    from core.comparisons import load_segment

    rows = ws.query("SELECT DISTINCT better_id FROM comparisons WHERE source = 'demo' ORDER BY better_id")
    return [load_segment(ws, int(r["better_id"])) for r in rows]


def rule_pairs(
    demonstrated: list[Segment], learner: list[Segment], pairs: int, rng: np.random.Generator
) -> list[tuple[Segment, Segment]]:
    """The rule of Ibarz et al. 2018, applied with no person: a demonstrated segment is better
    than one of the learner's. It keeps ranking the learner below the demonstrations even once
    the learner is as good (docs/land.md), so it is off unless asked for."""
    if not demonstrated or not learner:
        return []
    d = rng.integers(0, len(demonstrated), pairs)
    k = rng.integers(0, len(learner), pairs)
    return [(demonstrated[i], learner[j]) for i, j in zip(d, k, strict=True)]


def store_pairs(ws: Workspace, pairs: list[tuple[Segment, Segment]], source: str, who: str) -> int:
    """Store (better, worse) pairs as comparisons of `source`; returns how many."""
    return store_comparisons(ws, [(b, w, source, who, None) for b, w in pairs], source)
