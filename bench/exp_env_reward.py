"""PPO on an env's own reward: success on unseen seeds against PPO steps, to choose a case study
whose own reward is hard to learn from (a sparse reward PPO rarely meets by chance).

    python bench/exp_env_reward.py --env MiniGrid-DoorKey-8x8-v0 --steps 300000 --seeds 0,1,2 \
        [--set FIELD=VALUE ...]

Trains PPO with Primer's task settings (`task_ppo_config`; `--set n_steps=128` changes a
`PPOConfig` field) on the env's reward in a new workspace per seed and prints, after each fifth
of the budget, the success rate (the env kit's judgement) of its most likely actions on 50
unseen seeds; then the median over seeds.
"""

import argparse
import json
import statistics
import sys
import tempfile
import time
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from core.feedback.learner_judge import success_rate
from core.learn.evaluation import EvalConfig, run_episodes
from core.learn.ppo import PPOConfig, make_vec_env, ppo_kwargs, task_ppo_config
from core.learn.primitives import PrimitivePolicy
from core.store.workspace import Workspace


def parse_settings(ap: argparse.ArgumentParser, items: list[str]) -> dict[str, Any]:
    """`FIELD=VALUE` pairs as changes to `PPOConfig` (numbers, true/false, null)."""
    known = {f.name for f in fields(PPOConfig)}
    changes: dict[str, Any] = {}
    for item in items:
        key, _, raw = item.partition("=")
        if key not in known or not raw:
            ap.error(f"--set takes FIELD=VALUE with FIELD one of {', '.join(sorted(known))}, not {item!r}")
        try:
            changes[key] = json.loads(raw)
        except json.JSONDecodeError:
            ap.error(f"--set {key}: {raw!r} is not a number, true, false or null")
    return changes


def main() -> None:
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    ap = argparse.ArgumentParser()
    ap.add_argument("--env", required=True)
    ap.add_argument("--steps", type=int, default=300_000)
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE")
    args = ap.parse_args()
    changes = parse_settings(ap, args.set)
    finals = []
    for seed in [int(s) for s in args.seeds.split(",")]:
        root = Path(tempfile.mkdtemp(prefix="primer-envreward-")) / "ws"
        ws = Workspace.create(root, args.env)
        cfg = replace(task_ppo_config(args.env), seed=seed, demo_starts=0.0, **changes)
        model = PPO("MlpPolicy", make_vec_env(ws.env_id, ws.env_kwargs, cfg), **ppo_kwargs(cfg))
        t0, rate = time.monotonic(), 0.0
        for k in range(1, 6):
            todo = args.steps * k // 5 - model.num_timesteps
            if todo <= 0:
                continue  # the last rollout already went past this point
            model.learn(total_timesteps=todo, reset_num_timesteps=False)
            policy = PrimitivePolicy(model, "ppo", deterministic=True)
            runs = run_episodes(ws, policy, EvalConfig(episodes=args.episodes))
            rate = success_rate(runs)
            length = statistics.mean(len(e["actions"]) for e in runs)
            print(
                f"{args.env} seed {seed}: {model.num_timesteps:>8,} steps  success {rate:.2f}"
                f"  episode length {length:.0f}  {time.monotonic() - t0:.0f}s",
                flush=True,
            )
        finals.append(rate)
        ws.close()
    print(
        f"{args.env}: success after {args.steps:,} steps, median {statistics.median(finals):.2f} "
        f"[{min(finals):.2f}, {max(finals):.2f}] over {len(finals)} seeds"
    )


if __name__ == "__main__":
    main()
