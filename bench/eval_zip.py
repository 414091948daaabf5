"""Landing success of an exported SB3 zip, as SB3 would act it: `predict` on unseen seeds.

The zip is read without unpickling (`core.learn.policy_store.read_sb3_zip`), so a zip
from anywhere can be scored safely; the policy is the one `PPO.load` would give.

    python bench/eval_zip.py land.zip [--episodes 100] [--seed 1000000] [--stochastic]
        [--preset lunarlander:stable]

Landing success as docs/method.md defines it (terminated at rest, not crashed,
between the flags), with a 95% Wilson interval; with `--preset`, also the
preset's hold rate over steps 50-200 (as `primer eval`, 95% interval by
resampling episodes).
"""

import argparse
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from core.common.stats import wilson
from core.envs.kits.lunarlander import landed
from core.learn.evaluation import EvalConfig, cluster_ci, hold_window
from core.learn.policy_store import read_sb3_zip
from core.store.presets import load_preset


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("zip")
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--seed", type=int, default=1_000_000)
    ap.add_argument("--stochastic", action="store_true")
    ap.add_argument("--preset", help="also the hold rate of this preset predicate, e.g. lunarlander:stable")
    args = ap.parse_args()
    preset = load_preset(args.preset) if args.preset else None
    held, counted = [], []
    env = gym.make("LunarLander-v3")
    model = read_sb3_zip(Path(args.zip), (env.observation_space, env.action_space))
    wins, returns = 0, []
    for i in range(args.episodes):
        obs, _ = env.reset(seed=args.seed + i)
        total, done = 0.0, False
        seen, acts = [obs], []
        while not done:
            action, _ = model.predict(obs, deterministic=not args.stochastic)
            obs, r, term, trunc, _ = env.step(int(action))
            seen.append(obs)
            acts.append(int(action))
            total += float(r)
            done = term or trunc
        if preset is not None:
            o, a = hold_window({"obs": seen, "actions": acts}, EvalConfig(), preset.uses_action)
            if len(o):
                held.append(int(preset.holds(o, a if preset.uses_action else None).sum()))
                counted.append(len(o))
        wins += landed(env, term, obs)
        returns.append(total)
    lo, hi = wilson(wins, args.episodes)
    print(
        f"{args.zip}: landed {wins}/{args.episodes} ({wins / args.episodes:.0%}, 95% [{lo:.0%}, {hi:.0%}]),"
        f" mean return {np.mean(returns):.1f}, {'sampled' if args.stochastic else 'most likely'} actions"
    )
    if preset is not None:
        k, n = np.asarray(held), np.asarray(counted)
        lo, hi = cluster_ci(k, n)
        window = EvalConfig()
        print(
            f"{args.preset} held on {k.sum() / n.sum():.3f} of steps {window.warmup}-{window.horizon}"
            f" (95% [{lo:.3f}, {hi:.3f}])"
        )


if __name__ == "__main__":
    main()
