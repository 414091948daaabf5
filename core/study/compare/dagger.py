"""DAgger (Ross et al. 2011) with the scripted demonstrator as the expert.

A decision is what a demonstration asks of a person: at a state, the previews of every
menu primitive, and the expert's choice among them; the chosen preview's steps are its
answer, so the learner clones that primitive's actions from that state on. The first round
asks at the states of the expert's own episodes (a decision at each chosen preview's end,
as in a demonstration), the later rounds at states the current learner visits (sampled
uniformly from its episodes, reached by exact replay). After each round the learner is
cloned afresh on every answer so far, validated, and the best round is kept.
"""

import time
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from core.common.seeds import VALIDATION_SEED_BASE, dagger_seed
from core.feedback.learner_judge import success_rate
from core.feedback.previews import PreviewRunner, parse_menu, rng_seed_for
from core.feedback.scripted_demonstrator import ScriptedDemonstrator, load_plan
from core.learn.cloning import bc_model
from core.learn.evaluation import EvalConfig, run_episodes
from core.learn.ppo import PPOConfig
from core.learn.primitive_config import DaggerConfig, DaggerRun, Round
from core.learn.primitives import PrimitiveInfo, PrimitivePolicy, list_primitives, register_primitive
from core.store.comparisons import Segment
from core.store.workspace import Workspace

"""Reset seeds of the episodes DAgger asks its expert about (apart from every other range)."""


def split(total: int, parts: int) -> list[int]:
    """`total` decisions over `parts` rounds, the first rounds taking the remainder."""
    base, extra = divmod(total, parts)
    return [base + (1 if r < extra else 0) for r in range(parts)]


class Expert:
    """The scripted demonstrator answering one decision at a time."""

    def __init__(
        self,
        ws: Workspace,
        plan: str,
        seed: int,
        depth: int | None = None,
        mistake: float = 0.0,
        segment: int = 20,
        repeats: tuple[int, ...] = (),
    ) -> None:
        goal_primitives = [p.name for p in list_primitives(ws) if p.kind == "goal"]
        menu = parse_menu(ws, [*goal_primitives, *(f"repeat:{a}" for a in repeats)])
        self.runner = PreviewRunner(ws, menu)
        self.chooser = ScriptedDemonstrator(self.runner, load_plan(plan), depth, seed=seed, mistake=mistake)
        self.seed, self.asked, self.segment = seed, 0, segment

    def decide(self, env_seed: int, prefix: np.ndarray) -> Segment:
        seeds = [rng_seed_for(self.seed, self.asked, i, 0) for i in range(len(self.runner.menu))]
        self.asked += 1
        previews = self.runner.run(env_seed, prefix, self.segment, seeds)
        return previews[self.chooser.choose(previews)]

    def close(self) -> None:
        self.runner.close()


def expert_answers(expert: Expert, count: int, first_seed: int) -> list[Segment]:
    """`count` decisions along the expert's own episodes from consecutive reset seeds."""
    out: list[Segment] = []
    env_seed = first_seed
    prefix = np.zeros(0, dtype=np.int64)
    while len(out) < count:
        seg = expert.decide(env_seed, prefix)
        out.append(seg)
        if seg.ended:
            env_seed, prefix = env_seed + 1, np.zeros(0, dtype=np.int64)
        else:
            prefix = seg.end_prefix
    return out


def learner_answers(
    ws: Workspace, expert: Expert, policy: PrimitivePolicy, count: int, first_seed: int, episodes: int
) -> list[Segment]:
    """`count` decisions at states the learner visits in `episodes` sampled episodes."""
    policy.reset(first_seed)
    runs = run_episodes(ws, policy, EvalConfig(episodes=episodes, seed=first_seed))
    visited = [
        (e["seed"], np.asarray(e["actions"], np.int64), t) for e in runs for t in range(len(e["actions"]))
    ]
    rng = np.random.default_rng(first_seed)
    picks = rng.choice(len(visited), size=min(count, len(visited)), replace=False)
    return [expert.decide(int(visited[k][0]), visited[k][1][: visited[k][2]]) for k in sorted(picks)]


def train_dagger(
    ws: Workspace,
    name: str,
    decisions: int,
    rounds: int,
    seed: int,
    cfg: PPOConfig,
    validation_episodes: int,
    progress: Callable[[int, int], None],
    depth: int | None = None,
    mistake: float = 0.0,
    plan: str = "",
    segment: int = 20,
    repeats: tuple[int, ...] = (),
) -> PrimitiveInfo:
    """DAgger with the scripted demonstrator of `plan` (the case study's) as the expert."""
    t0 = time.monotonic()
    expert = Expert(ws, plan, seed, depth, mistake, segment, repeats)
    answers: list[Segment] = []
    history: list[Round] = []
    best: tuple[float, float, int] | None = None
    kept = None
    policy: PrimitivePolicy | None = None
    try:
        for r, count in enumerate(split(decisions, rounds)):
            first = dagger_seed(seed, r)
            if policy is None:
                answers += expert_answers(expert, count, first)
            else:
                answers += learner_answers(ws, expert, policy, count, first, episodes=5)
            obs = np.concatenate([s.observations[:-1] for s in answers]).astype(np.float32)
            acts = np.concatenate([s.actions for s in answers])
            model = bc_model(ws, obs, acts, replace(cfg, seed=seed * 100 + r))
            policy = PrimitivePolicy(model, name, deterministic=False)
            val = run_episodes(
                ws,
                PrimitivePolicy(model, name, deterministic=True),
                EvalConfig(episodes=validation_episodes, seed=VALIDATION_SEED_BASE),
            )
            won = success_rate(val)
            ret = float(np.mean([e["return"] for e in val]))
            history.append(Round(round=r + 1, steps=0, decisions=len(answers), success=won, mean_return=ret))
            if best is None or (won, ret) > best[:2]:
                best, kept = (won, ret, r + 1), model
            progress(len(answers), decisions)
    finally:
        expert.close()
    assert kept is not None and best is not None
    return register_primitive(
        ws,
        kept,
        name=name,
        kind="dagger",
        goal=None,
        disc_id=None,
        job_id=None,
        config=DaggerConfig(
            DaggerRun(decisions=len(answers), rounds=rounds, seed=seed, steps=len(acts)),
            rounds=tuple(history),
            kept_round=best[2],
        ),
        steps=0,
        seconds=time.monotonic() - t0,
    )
