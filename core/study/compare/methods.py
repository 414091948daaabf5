"""Each method of a comparison on one seed, from its workspace to its row.

Every method is judged as the case study judges its task primitive: rounds, a validation
success rate after each, the best round kept (the validation episodes count as feedback), then
success on the unseen evaluation seeds with most likely and with sampled actions.
"""

import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from core.common.errors import PrimerError
from core.common.stats import wilson
from core.common.text import path_text
from core.envs.kits.study import Study
from core.learn.evaluation import EvalConfig, evaluate_both
from core.learn.ppo import PPOConfig
from core.learn.primitive_config import DaggerConfig, OverConfig, TaskConfig
from core.learn.primitives import PrimitiveInfo, get_primitive, list_primitives
from core.store.workspace import Workspace
from core.study.casestudy import CaseStudyConfig, ensure_job, run_casestudy, wait_done

from .spec import SECONDS_EACH, Feedback, Row, seed_dir
from .workspaces import copy_demonstrated, fresh

Progress = Callable[[str, int, int], None]


@dataclass(frozen=True)
class Unit:
    """One method on one seed: where it runs and what it may use."""

    root: Path
    seed: int
    casestudy: CaseStudyConfig
    study: Study
    progress: Progress
    primer: Row | None = None
    """primer's row on this seed (the budget of the baselines that match it)."""
    dagger_rounds: int = 5
    expert_depth: int | None = None

    def workspace(self, method: str) -> Path:
        path = seed_dir(self.root, self.seed) / method
        if path.is_symlink():
            raise PrimerError(
                f"{path_text(path)} is a symbolic link; a comparison writes only into its own folders"
            )
        return path

    def ppo(self, **changes: Any) -> PPOConfig:
        from core.learn.ppo import task_ppo_config

        base = replace(task_ppo_config(self.study.env_id), seed=self.seed, **changes).to_json()
        return PPOConfig.from_json(base | self.casestudy.ppo)


def success_row(
    ws: Workspace,
    unit: Unit,
    method: str,
    name: str,
    feedback: Feedback,
    ppo_steps: int,
    t0: float,
    **extra: Any,
) -> Row:
    """Evaluate primitive `name` both ways on the unseen seeds and make its row."""
    n = unit.casestudy.eval_episodes
    unit.progress(f"seed {unit.seed} {method}: evaluate", 0, 2)
    det = evaluate_both(ws, name, EvalConfig(episodes=n))
    unit.progress(f"seed {unit.seed} {method}: evaluate", 2, 2)
    k, ks = det.judged.count, det.both.judged.count
    return Row(
        method=method,
        seed=unit.seed,
        success=k / n,
        success_ci95=wilson(k, n),
        success_sampled=ks / n,
        success_sampled_ci95=wilson(ks, n),
        mean_return=float(det.ret.mean),
        episodes=n,
        feedback=feedback,
        ppo_steps=ppo_steps,
        wall_seconds=round(time.monotonic() - t0, 1),
        **extra,
    )


def primitive_steps(ws: Workspace, skip: tuple[str, ...] = ()) -> int:
    """PPO steps of the workspace's goal primitives, every candidate seed counted."""
    total = 0
    for p in list_primitives(ws):
        if p.kind == "goal" and p.name not in skip:
            total += p.steps * p.candidates
    return total


def rounds_curve(prim: PrimitiveInfo, offset: int = 0) -> tuple[tuple[int, float], ...]:
    config = prim.config
    if not isinstance(config, TaskConfig | DaggerConfig):
        return ()
    # A later learner's steps count from its own start, after every earlier learner's.
    per_learner = config.planned_steps if isinstance(config, TaskConfig) else 0
    return tuple((offset + r.learner * per_learner + r.steps, r.success) for r in config.rounds)


def made_in_rounds(prim: PrimitiveInfo) -> TaskConfig:
    return prim.config_as(TaskConfig)


# -- the methods ---------------------------------------------------------------------


def run_primer(unit: Unit) -> Row:
    t0 = time.monotonic()
    cfg = replace(unit.casestudy, seed=unit.seed)
    with fresh(unit.workspace("primer"), unit.study.env_id) as ws:
        report = run_casestudy(
            ws, cfg, lambda p, d, n: unit.progress(f"seed {unit.seed} primer: {p}", d, n), unit.study
        )
        land = get_primitive(ws, unit.study.task)
        offset = primitive_steps(ws)
        over = land.config if isinstance(land.config, OverConfig) else None
        # A policy over primitives is one run, kept as it ends: no rounds, none watched to pick one.
        watched = 0 if over else len(made_in_rounds(land).rounds) * cfg.validation_episodes
        feedback = Feedback(
            labels=report.feedback.labels,
            demonstration_choices=report.feedback.demonstration_choices,
            demonstration_comparisons=report.comparisons["demo"],
            judged_pairs=report.comparisons["judge"],
            validation_episodes=watched,
        )
        # Its env steps are every step of every decision's run.
        steps = (over.env_steps or 0) if over else made_in_rounds(land).steps
        curve = () if over else rounds_curve(land, offset)
        return success_row(ws, unit, "primer", unit.study.task, feedback, offset + steps, t0, curve=curve)


def run_bc(unit: Unit) -> Row:
    t0 = time.monotonic()
    assert unit.primer is not None
    with Workspace.open(unit.workspace("primer")) as ws:
        fb = unit.primer.feedback
        feedback = Feedback(
            labels=fb.labels,
            demonstration_choices=fb.demonstration_choices,
            demonstration_comparisons=fb.demonstration_comparisons,
        )
        return success_row(
            ws, unit, "bc", "bc", feedback, primitive_steps(ws), t0, notes="primer's demonstrations"
        )


def run_ppo_true(unit: Unit, matched: bool = False) -> Row:
    """PPO from scratch on the env's own reward: with the task's budget and round rule, or
    (`matched`) with every PPO step primer spent on that seed, goal primitives' included, in one
    learner, so both have spent the same steps when they are evaluated."""
    from core.jobs.kinds.reward_primitive import (
        RewardPrimitiveSpec,
        submit_reward_primitive,
        true_reward_primitive_spec,
    )

    t0 = time.monotonic()
    cs = unit.casestudy
    method = "ppo-true-steps" if matched else "ppo-true"
    if matched:
        assert unit.primer is not None
        steps, candidates = unit.primer.ppo_steps, 1
    else:
        steps, candidates = cs.task_steps, cs.task_candidates
    with fresh(unit.workspace(method), unit.study.env_id) as ws:
        if method not in {p.name for p in list_primitives(ws)}:
            job = ensure_job(
                ws,
                method,
                RewardPrimitiveSpec.kind,
                lambda: submit_reward_primitive(
                    ws,
                    replace(
                        true_reward_primitive_spec(ws, method, steps),
                        rounds=cs.task_rounds,
                        ppo=unit.ppo(demo_starts=0.0),
                        validation_episodes=cs.validation_episodes,
                        candidates=candidates,
                        enough=cs.enough,
                    ),
                ),
            )
            wait_done(ws, job, f"seed {unit.seed} {method}", unit.progress)
        prim = get_primitive(ws, method)
        feedback = Feedback(validation_episodes=len(made_in_rounds(prim).rounds) * cs.validation_episodes)
        return success_row(
            ws,
            unit,
            method,
            method,
            feedback,
            made_in_rounds(prim).steps,
            t0,
            curve=rounds_curve(prim),
        )


def drlhp_budget(primer: Row, by_time: bool = False) -> int:
    """All the comparisons primer learned from on that seed, its demonstrations' and the judge's;
    `by_time`: as many judged pairs as primer's person-time buys."""
    if by_time:
        return int(primer.feedback.person_seconds() // SECONDS_EACH["judged_pairs"])
    return primer.feedback.demonstration_comparisons + primer.feedback.judged_pairs


def dagger_budget(primer: Row, multiple: int = 1, by_time: bool = False) -> int:
    """Expert decisions: as many as primer's demonstration choices (times `multiple`); `by_time`:
    as many as primer's person-time buys beside the labels (DAgger's expert chooses among
    primer's primitives, so their labels are spent on both sides)."""
    fb = primer.feedback
    if by_time:
        rest = fb.person_seconds() - fb.labels * SECONDS_EACH["labels"]
        return int(rest // SECONDS_EACH["expert_decisions"])
    return multiple * fb.demonstration_choices


def run_drlhp(unit: Unit, query: str, by_time: bool = False) -> Row:
    from core.common.seeds import first_feedback_seed
    from core.envs.env import make_env
    from core.feedback.learner_judge import judge, learner_segments, make_teacher, store_judged
    from core.jobs.kinds.reward_primitive import (
        RewardPrimitiveSpec,
        reward_primitive_spec,
        submit_reward_primitive,
    )
    from core.learn.reward_model import RewardConfig, list_reward_models, train_reward_model
    from core.store.episodes import RandomPolicy

    t0 = time.monotonic()
    assert unit.primer is not None
    method = "drlhp-time" if by_time else "drlhp" if query == "random" else "drlhp-active"
    cs = unit.casestudy
    budget = drlhp_budget(unit.primer, by_time)
    per_round = budget // cs.task_rounds
    first = budget - per_round * (cs.task_rounds - 1)
    with fresh(unit.workspace(method), unit.study.env_id) as ws:
        if "drlhp" not in {m.name for m in list_reward_models(ws)}:
            # The first answers are about the random policy PPO starts from.
            unit.progress(f"seed {unit.seed} {method}: first judged pairs", 0, 1)
            segs, _ = learner_segments(
                ws,
                RandomPolicy(make_env(ws.env_id, ws.env_kwargs).action_space),
                cs.feedback_episodes,
                first_feedback_seed(unit.seed),
                unit.study.segment,
            )
            teacher = make_teacher(ws, unit.study.teacher(unit.casestudy.mistake))
            store_judged(ws, judge(segs, first, np.random.default_rng(unit.seed + 5), teacher=teacher))
            train_reward_model(ws, "drlhp", RewardConfig(sources=("judge",), seed=unit.seed))
        if method not in {p.name for p in list_primitives(ws)}:
            job = ensure_job(
                ws,
                method,
                RewardPrimitiveSpec.kind,
                lambda: submit_reward_primitive(
                    ws,
                    replace(
                        reward_primitive_spec(ws, method, "drlhp", cs.task_steps),
                        rounds=cs.task_rounds,
                        judge_pairs=per_round,
                        bc_init=False,
                        ppo=unit.ppo(demo_starts=0.0),
                        feedback_episodes=cs.feedback_episodes,
                        validation_episodes=cs.validation_episodes,
                        query=query,
                        teacher=unit.study.teacher(unit.casestudy.mistake),
                        segment=unit.study.segment,
                        candidates=cs.task_candidates,
                        enough=cs.enough,
                    ),
                ),
            )
            wait_done(ws, job, f"seed {unit.seed} {method}", unit.progress)
        prim = get_primitive(ws, method)
        judged = int(ws.query("SELECT COUNT(*) AS n FROM comparisons WHERE source = 'judge'")[0]["n"])
        feedback = Feedback(
            judged_pairs=judged, validation_episodes=len(made_in_rounds(prim).rounds) * cs.validation_episodes
        )
        return success_row(
            ws, unit, method, method, feedback, made_in_rounds(prim).steps, t0, curve=rounds_curve(prim)
        )


def run_dagger(unit: Unit, multiple: int, by_time: bool = False) -> Row:
    from .dagger import train_dagger

    t0 = time.monotonic()
    assert unit.primer is not None
    method = "dagger-time" if by_time else "dagger" if multiple == 1 else f"dagger-{multiple}x"
    decisions = dagger_budget(unit.primer, multiple, by_time)
    path = unit.workspace(method)
    if not (path / "done").exists():
        copy_demonstrated(unit.workspace("primer"), path, unit.study.task).close()
    with Workspace.open(path) as ws:
        if method not in {p.name for p in list_primitives(ws)}:
            train_dagger(
                ws,
                method,
                decisions,
                unit.dagger_rounds,
                unit.seed,
                unit.ppo(),
                unit.casestudy.validation_episodes,
                lambda d, n: unit.progress(f"seed {unit.seed} {method}", d, n),
                depth=unit.expert_depth,
                mistake=unit.casestudy.mistake,
                plan=unit.study.plan,
                segment=unit.study.segment,
                repeats=unit.study.repeats,
            )
            (path / "done").touch()
        prim = get_primitive(ws, method)
        feedback = Feedback(
            labels=unit.primer.feedback.labels,  # the expert's menu: primer's goal primitives
            expert_decisions=prim.config_as(DaggerConfig).dagger.decisions,
            validation_episodes=len(prim.config_as(DaggerConfig).rounds) * unit.casestudy.validation_episodes,
        )
        return success_row(
            ws,
            unit,
            method,
            method,
            feedback,
            primitive_steps(ws),
            t0,
            notes="expert: the scripted demonstrator",
        )


RUNNERS: dict[str, Callable[[Unit], Row]] = {
    "primer": run_primer,
    "drlhp": lambda u: run_drlhp(u, "random"),
    "drlhp-active": lambda u: run_drlhp(u, "disagreement"),
    "dagger": lambda u: run_dagger(u, 1),
    "dagger-4x": lambda u: run_dagger(u, 4),
    "drlhp-time": lambda u: run_drlhp(u, "random", by_time=True),
    "dagger-time": lambda u: run_dagger(u, 1, by_time=True),
    "bc": run_bc,
    "ppo-true": run_ppo_true,
    "ppo-true-steps": lambda u: run_ppo_true(u, matched=True),
}
