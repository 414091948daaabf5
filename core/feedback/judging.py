"""A person judging pairs of a learner's segments: "which of these two clips is better?".

Preference learning from pairs (Christiano et al. 2017) asks a person to compare two
short clips of the learner's own behaviour. The judge screen shows two segments of a
primitive side by side; the person picks the better one or skips a pair too close to
call (which stores nothing). Each answer is a `judge` comparison by `person`, with the
seconds it took, the same kind of feedback the scripted judge gives, so
`train-reward --comparisons demo,judge` learns from it and `primer effort` counts it.
"""

from dataclasses import dataclass

import numpy as np

from core.common.errors import PrimerError
from core.common.seeds import DAGGER_SEED_BASE, JUDGE_SEED_BASE, judge_seed
from core.envs.kits import kit_for
from core.envs.thumbs import thumbnailer_for
from core.feedback.learner_judge import learner_segments
from core.store.comparisons import Segment, store_comparison_rows
from core.store.labels import PERSON
from core.store.replay import ReplayEnv, age_decorations, env_action
from core.store.workspace import Workspace

EPISODES_PER_DRAW = 8


@dataclass(frozen=True)
class Judgement:
    comparison: int
    better: Segment
    worse: Segment
    seconds: float


def judging_pairs(
    ws: Workspace, primitive: str, pairs: int = 10, draw: int = 0, length: int = 20
) -> list[tuple[Segment, Segment]]:
    """`pairs` random pairs of `length`-step segments of `primitive`'s own episodes (sampled
    actions, as it explores), the two of a pair from different episodes where there are two.
    `draw` picks the rollouts' reset seeds, so every draw shows new episodes."""
    from core.learn.primitives import load_policy

    if pairs < 1 or length < 1:
        raise PrimerError("pairs and segment length must be at least 1")
    policy = load_policy(ws, primitive, deterministic=False)
    seed = judge_seed(draw, EPISODES_PER_DRAW)
    segs, _ = learner_segments(ws, policy, EPISODES_PER_DRAW, seed, length)
    kit = kit_for(ws.env_id)
    # A clip that mostly does not show what is judged (the lander above the sky) tells a person
    # nothing: it is not offered.
    segs = [s for s in segs if 2 * sum(kit.in_view(o) for o in s.observations) > len(s.observations)]
    if len(segs) < 2:
        raise PrimerError(
            f"{primitive}'s episodes are too short or too far out of view to cut into two segments"
        )
    rng = np.random.default_rng(seed)
    out: list[tuple[Segment, Segment]] = []
    for _ in range(pairs * 20):
        i, j = (int(k) for k in rng.choice(len(segs), 2, replace=False))
        if segs[i].seed == segs[j].seed and len({s.seed for s in segs}) > 1:
            continue
        out.append((segs[i], segs[j]))
        if len(out) == pairs:
            break
    return out


def segment_frames(ws: Workspace, seg: Segment, width: int) -> list[np.ndarray]:
    """The segment's pictures, its start state first, by exact replay from its reset seed."""
    thumbs = thumbnailer_for(ws.env_id, width)
    replay = ReplayEnv(ws.env_id, ws.env_kwargs, render=thumbs.needs_render_mode)
    try:
        replay.goto(None, seg.seed, np.asarray(seg.prefix), len(seg.prefix))
        env = replay.env
        frames = [thumbs.draw(env, None)]
        for a in seg.actions:
            if thumbs.needs_render_mode:
                age_decorations(env)
            env.step(env_action(np.asarray(a)))
            frames.append(thumbs.draw(env, a))
        return frames
    finally:
        replay.close()


def next_draw(ws: Workspace) -> int:
    """The first draw of rollouts no person has judged a pair of: a judge screen opened again
    goes on to new pairs instead of asking the answered ones again."""
    rows = ws.query(
        "SELECT MAX(s.seed) FROM comparisons c JOIN segments s ON s.id = c.better_id"
        " WHERE c.source = 'judge' AND c.who = ? AND s.seed >= ? AND s.seed < ?",
        (PERSON, JUDGE_SEED_BASE, DAGGER_SEED_BASE),
    )
    top = rows[0][0]
    return 0 if top is None else (int(top) - JUDGE_SEED_BASE) // EPISODES_PER_DRAW + 1


def store_judgement(ws: Workspace, better: Segment, worse: Segment, seconds: float) -> Judgement:
    """A person's answer, stored at once as a `judge` comparison with its seconds."""
    seconds = float(min(max(seconds, 0.0), 86400.0))
    [made] = store_comparison_rows(ws, [(better, worse, "judge", PERSON, seconds)], "judge")
    return Judgement(made, better, worse, seconds)


class JudgementGone(PrimerError):
    """The judgement to undo was removed already."""


def undo_judgement(ws: Workspace, judgement: Judgement) -> None:
    """Remove a judgement a person made (its comparison, its two segments and their file)."""
    rows = ws.query(
        "SELECT c.better_id, c.worse_id, s.path FROM comparisons c JOIN segments s ON s.id = c.better_id"
        " WHERE c.id = ? AND c.source = 'judge' AND c.who = ?",
        (judgement.comparison, PERSON),
    )
    if not rows:
        if not ws.query("SELECT 1 FROM comparisons WHERE id = ?", (judgement.comparison,)):
            raise JudgementGone(
                f"comparison {judgement.comparison} is gone (removed by another command): nothing to undo"
            )
        raise PrimerError(f"comparison {judgement.comparison} is not a person's judgement")
    better, worse, path = rows[0]["better_id"], rows[0]["worse_id"], rows[0]["path"]
    with ws.transaction() as db:
        db.execute("DELETE FROM comparisons WHERE id = ?", (judgement.comparison,))
        db.execute("DELETE FROM segments WHERE id IN (?, ?)", (better, worse))
        shared = db.execute("SELECT COUNT(*) FROM segments WHERE path = ?", (path,)).fetchone()[0]
    if not shared:
        ws.path(path).unlink(missing_ok=True)
