"""Feedback on the learner's own behaviour: its segments, and a scripted judge comparing them.

A reward model learned only from comparisons near the demonstrations says
little about the states PPO visits on its way (docs/method.md); each round of a
preference job therefore rolls out the learner, cuts its episodes into
segments, and asks a judge which of two segments is better. The scripted judge
stands in for a person watching both clips: the one with the higher env return
wins, and a segment that ends its episode in a success (the env kit's judgement)
counts `success_bonus` more (as the scripted demonstrator values it). Its
comparisons have source `judge` and count as human effort.
"""

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from core.common.errors import PrimerError
from core.store.comparisons import Segment, store_comparisons
from core.store.workspace import Workspace

JUDGE = "scripted:judge"


def learner_segments(
    ws: Workspace, policy: Any, episodes: int, seed: int, length: int
) -> tuple[list[Segment], list[dict[str, Any]]]:
    """Roll out `policy` (a batched `Policy`) and cut each episode into segments of `length`."""
    from core.learn.evaluation import EvalConfig, run_episodes

    runs = run_episodes(ws, policy, EvalConfig(episodes=episodes, seed=seed))
    segs: list[Segment] = []
    for e in runs:
        acts = np.asarray(e["actions"])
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
                    success=last and bool(e["success"]),
                )
            )
    return segs, runs


@dataclass(frozen=True)
class Teacher:
    """How the scripted judge answers, after B-Pref's simulated teachers (Lee et al. 2021)."""

    success_bonus: float = 200.0
    """Value of a segment that ends its episode in a success, on top of its return."""
    mistake: float = 0.0
    """Chance of giving the wrong answer (1 inverts every answer)."""
    discount: float = 1.0
    """Myopia: a step `k` steps before the segment's end counts `discount**k` (1: all alike)."""
    skip: float = 0.0
    """No answer when the two values differ by at most this much (0: only exact ties)."""
    to_go: Callable[[Segment], float] | None = field(default=None, compare=False)
    """What is still to come from a segment's end that has not ended its episode (`LookAhead`),
    added to its value: a person sees progress the env's reward does not pay for yet."""

    def __post_init__(self) -> None:
        if not (0.0 <= self.mistake <= 1.0 and 0.0 < self.discount <= 1.0 and self.skip >= 0.0):
            raise PrimerError("a judge's mistake rate is in [0, 1], its discount in (0, 1], its skip >= 0")

    def value(self, seg: Segment) -> float:
        r = np.asarray(seg.rewards, dtype=np.float64)
        weights = self.discount ** np.arange(len(r) - 1, -1, -1)
        value = float((weights * r).sum()) + (self.success_bonus if seg.success else 0.0)
        if self.to_go is not None and not seg.ended:
            value += self.to_go(seg)
        return value


class LookAhead:
    """A plan's controller flown from a segment's end to its episode's end: its return, plus the
    plan's bonus if that end is a success (the scripted demonstrator's depth-1 estimate); or,
    where the plan looks ahead by steps, the bonus over one plus the steps it took to succeed."""

    def __init__(self, ws: Workspace, plan_name: str) -> None:
        from core.envs.kits import kit_for
        from core.feedback.previews import EnvPool
        from core.feedback.scripted_demonstrator import load_plan

        plan = load_plan(plan_name)
        if plan.env_id and plan.env_id != ws.env_id:
            raise PrimerError(f"plan {plan_name!r} is for {plan.env_id}, this workspace is {ws.env_id}")
        if plan.controller is None:
            raise PrimerError(f"plan {plan_name!r} has no controller to look ahead with")
        self.kit = kit_for(ws.env_id)
        self.controller = self.kit.controllers()[plan.controller]
        self.bonus = plan.success_bonus
        self.by_steps = plan.look_ahead == "steps"
        self.pool = EnvPool(ws.env_id, ws.env_kwargs)

    def __call__(self, seg: Segment) -> float:
        from core.feedback.scripted_demonstrator import fly

        env, obs = self.pool.take(seg.seed, seg.end_prefix)
        try:
            total, steps, success = fly(env, obs, self.controller, self.kit)
            if not self.by_steps:
                return total + (self.bonus if success else 0.0)
            # Fewer steps to go is worth more, always less than the bonus a success is paid.
            return self.bonus / (1 + steps) if success else 0.0
        finally:
            env.close()


def make_teacher(ws: Workspace, conf: dict[str, Any]) -> Teacher:
    """The judge a job's `teacher` settings describe (`plan`: look ahead with its controller)."""
    settings = dict(conf)
    plan = settings.pop("plan", None)
    try:
        return Teacher(**settings, to_go=LookAhead(ws, str(plan)) if plan else None)
    except TypeError as exc:
        raise PrimerError(f"the judge's settings are mistake, discount, skip and plan ({exc})") from None


def judge_value(seg: Segment, success_bonus: float) -> float:
    return Teacher(success_bonus).value(seg)


def judge(
    segments: list[Segment],
    pairs: int,
    rng: np.random.Generator,
    success_bonus: float = 200.0,
    choose: Any = None,
    teacher: Teacher | None = None,
) -> list[tuple[Segment, Segment]]:
    """`pairs` judged (better, worse) pairs; `choose(candidates)` orders the pairs to show
    (default: at random); pairs the teacher skips are not answered. Mistakes draw from a
    generator of their own, so a mistake rate changes answers, never which pairs are shown."""
    teacher = teacher or Teacher(success_bonus)
    candidates = [(int(i), int(j)) for i, j in rng.integers(0, len(segments), size=(pairs * 4, 2)) if i != j]
    # Drawn after the candidates, and only when needed: a perfect judge's stream stays as it was.
    mistakes = np.random.default_rng(int(rng.integers(2**62))) if teacher.mistake > 0 else None
    shown = choose(candidates) if choose is not None else candidates
    out = []
    for i, j in shown:
        a, b = segments[i], segments[j]
        va, vb = teacher.value(a), teacher.value(b)
        if abs(va - vb) <= teacher.skip or va == vb:
            continue
        better_first = va > vb
        if mistakes is not None and mistakes.random() < teacher.mistake:
            better_first = not better_first
        out.append((a, b) if better_first else (b, a))
        if len(out) >= pairs:
            break
    return out


def store_judged(ws: Workspace, judged: list[tuple[Segment, Segment]], who: str = JUDGE) -> int:
    """Store judged pairs as `judge` comparisons; returns how many."""
    return store_pairs(ws, judged, "judge", who)


def success_rate(runs: list[dict[str, Any]]) -> float:
    """The fraction of `runs` that ended in a success (0 where the env's kit cannot tell)."""
    return float(np.mean([bool(e["success"]) for e in runs])) if runs else 0.0


RULE = "rule:demonstration-over-learner"


def demonstrated_segments(ws: Workspace) -> list[Segment]:
    """Every chosen preview of every demonstration (the segments a person picked)."""
    from core.store.comparisons import load_segment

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


QUERIES = ("random", "disagreement")
"""How the pairs shown to the judge are chosen: at random, or where the reward ensemble's members
disagree most about which segment is better (Christiano et al. 2017)."""


def by_disagreement(model: Any, segments: list[Segment]) -> Any:
    """A `choose` for `judge`: the candidate pairs ordered by the variance, over the reward model's
    members, of the predicted probability that the first segment is better."""
    from core.learn.reward_model import pack

    x, w = pack(segments, max(len(s.actions) for s in segments), True, model.features, model.n_actions)
    per_step = model.members_reward(x.reshape(-1, x.shape[2])).reshape(len(model.members), *w.shape)
    values = (per_step * w[None]).sum(axis=2)  # [members, segments]

    def choose(candidates: list[tuple[int, int]]) -> list[tuple[int, int]]:
        i = np.array([c[0] for c in candidates])
        j = np.array([c[1] for c in candidates])
        p = 1.0 / (1.0 + np.exp(-np.clip(values[:, i] - values[:, j], -50, 50)))
        order = np.argsort(-p.var(axis=0), kind="stable")
        return [candidates[k] for k in order]

    return choose
