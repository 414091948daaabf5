"""One `land` experiment: a reward model from a workspace's comparisons, PPO on it in rounds.

    python bench/exp_land.py --base WS --out DIR [--steps 1000000] [--rounds 5]
        [--judge-pairs 200] [--sources demo,judge] [--true-reward] [--candidates K [--enough F]]
        [--ppo FIELD=VALUE ...]

WS holds demonstrations (e.g. 8 from `primer demo --scripted lunarlander:land`).
Prints each round (reward-model accuracy, validation landing rate) and the kept
policy's landing success on 100 unseen seeds with a 95% interval.
`--true-reward` trains the same PPO on the env's own reward instead: the baseline.
Every attempt and its figure is recorded in docs/land.md.
"""

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench._workspace import copy_demonstrated
from core.common.stats import wilson
from core.common.typed_json import dump
from core.jobs import enqueue, wait_job
from core.jobs.kinds.reward_primitive import RewardPrimitiveSpec, TaskPrimitiveResult
from core.jobs.registry import kind_of
from core.learn.evaluation import EvalConfig, evaluate_both, run_episodes
from core.learn.ppo import PPOConfig, make_vec_env, ppo_kwargs, task_ppo_config
from core.learn.reward_model import RewardConfig, train_reward_model


def main() -> None:
    import torch

    torch.set_num_threads(1)
    ap = argparse.ArgumentParser()
    ap.add_argument("--base", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--steps", type=int, default=1_000_000)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--judge-pairs", type=int, default=200)
    ap.add_argument("--feedback-episodes", type=int, default=20)
    ap.add_argument("--sources", default="demo,judge")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-absorbing", action="store_true")
    ap.add_argument("--true-reward", action="store_true")
    ap.add_argument("--bc-init", action="store_true", help="start PPO from behavioural cloning")
    ap.add_argument("--support-decay", type=float, default=10.0)
    ap.add_argument("--features", default="obs", choices=("obs", "obs+action"))
    ap.add_argument("--demo-starts", type=float, default=0.0, help="fraction of demonstration starts")
    ap.add_argument("--query", default="random", choices=("random", "disagreement"))
    ap.add_argument("--select-by", default="success", choices=("success", "reward"))
    ap.add_argument("--progress", type=int, default=0, help="pairs per demonstration its order implies")
    ap.add_argument("--ppo", action="append", default=[], metavar="FIELD=VALUE", help="a PPO setting")
    ap.add_argument("--candidates", type=int, default=1, help="learners at most, one after another")
    ap.add_argument("--enough", type=float, default=0.9, help="validation success: no further learner")
    args = ap.parse_args()
    ws = copy_demonstrated(args.base, args.out)
    cfg = replace(
        task_ppo_config(ws.env_id),
        seed=args.seed,
        absorbing=not args.no_absorbing,
        demo_starts=args.demo_starts,
    )
    for item in args.ppo:
        key, _, value = item.partition("=")
        if key not in cfg.to_json():
            ap.error(f"--ppo takes one of {', '.join(sorted(cfg.to_json()))}, not {key!r}")
        cfg = PPOConfig.from_json(cfg.to_json() | {key: json.loads(value)})
    t0 = time.monotonic()
    if args.true_reward:
        from stable_baselines3 import PPO

        from core.learn.primitives import PrimitivePolicy

        model = PPO("MlpPolicy", make_vec_env(ws.env_id, ws.env_kwargs, cfg), **ppo_kwargs(cfg))
        model.learn(args.steps)
        runs = run_episodes(ws, PrimitivePolicy(model, "true", deterministic=True), EvalConfig(episodes=100))
        k = sum(bool(e["success"]) for e in runs)
        print(
            json.dumps(
                {
                    "true_reward": True,
                    "steps": args.steps,
                    "landed": k,
                    "ci95": wilson(k, 100),
                    "return": sum(e["return"] for e in runs) / 100,
                    "seconds": round(time.monotonic() - t0),
                }
            )
        )
        return
    if "demo" not in args.sources.split(","):
        # No demonstration comparisons: the first reward model learns from the judge's view of the
        # starting policy (cloned from the demonstrations with --bc-init, else random).
        from core.common.seeds import first_feedback_seed
        from core.feedback.learner_judge import judge, learner_segments, store_judged
        from core.learn.cloning import bc_model, demo_dataset
        from core.learn.primitives import PrimitivePolicy

        obs, actions, _ = demo_dataset(ws)
        start = bc_model(ws, obs, actions, cfg)
        policy = PrimitivePolicy(start, "start", deterministic=False)
        segs, _ = learner_segments(ws, policy, args.feedback_episodes, first_feedback_seed(0), 20)
        import numpy as np

        print("judged first:", store_judged(ws, judge(segs, args.judge_pairs, np.random.default_rng(1))))
    rcfg = RewardConfig(
        sources=tuple(args.sources.split(",")),
        seed=args.seed,
        support_decay=args.support_decay,
        features=args.features,
        progress=args.progress,
    )
    info = train_reward_model(ws, "land", rcfg)
    print("reward model v1:", json.dumps(info.metrics), flush=True)
    spec = RewardPrimitiveSpec(
        primitive="land",
        reward="land",
        reward_version=info.version,
        steps=args.steps,
        rounds=args.rounds,
        judge_pairs=args.judge_pairs if "judge" in rcfg.sources else 0,
        feedback_episodes=args.feedback_episodes,
        bc_init=args.bc_init,
        query=args.query,
        reward_config=rcfg,
        ppo=cfg,
        candidates=args.candidates,
        enough=args.enough,
        select_by=args.select_by,
    )
    job = wait_job(ws, enqueue(ws, spec, "land").id)
    if job.state != "done":
        raise SystemExit(f"job {job.state}: {job.error}")
    result = kind_of(job.kind).result_of(job.result)
    assert isinstance(result, TaskPrimitiveResult)
    for row in result.rounds:
        print(json.dumps(row.to_json()))
    report = evaluate_both(ws, "land", EvalConfig(episodes=100))
    print(
        json.dumps(
            {
                "kept_round": result.kept_round,
                "kept_candidate": result.kept_candidate or 0,
                "success": dump(report.judged),
                "success_sampled": dump(report.both.judged),
                "return": dump(report.ret),
                "episode_length": report.episode_length,
                "seconds": round(time.monotonic() - t0),
            }
        )
    )


if __name__ == "__main__":
    main()
