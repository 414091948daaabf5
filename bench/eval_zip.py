"""Landing success of an exported SB3 zip, outside Primer: `PPO.load` + `predict` on unseen seeds.

    python bench/eval_zip.py land.zip [--episodes 100] [--seed 1000000] [--stochastic]

Landing success as DESIGN.md defines it (terminated at rest, not crashed,
between the flags), with a 95% Wilson interval.
"""

import argparse
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
from stable_baselines3 import PPO

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from core.lunar import landed
from core.stats import wilson


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("zip")
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--seed", type=int, default=1_000_000)
    ap.add_argument("--stochastic", action="store_true")
    args = ap.parse_args()
    model = PPO.load(args.zip, device="cpu")
    env = gym.make("LunarLander-v3")
    wins, returns = 0, []
    for i in range(args.episodes):
        obs, _ = env.reset(seed=args.seed + i)
        total, done = 0.0, False
        while not done:
            action, _ = model.predict(obs, deterministic=not args.stochastic)
            obs, r, term, trunc, _ = env.step(int(action))
            total += float(r)
            done = term or trunc
        wins += landed(env, term, obs)
        returns.append(total)
    lo, hi = wilson(wins, args.episodes)
    print(
        f"{args.zip}: landed {wins}/{args.episodes} ({wins / args.episodes:.0%}, 95% [{lo:.0%}, {hi:.0%}]),"
        f" mean return {np.mean(returns):.1f}, {'sampled' if args.stochastic else 'most likely'} actions"
    )


if __name__ == "__main__":
    main()
