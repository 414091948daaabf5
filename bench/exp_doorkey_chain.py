"""How often a chain of options reaches a goal from the env's start, both ways of acting.

    python bench/exp_doorkey_chain.py -w DIR --chain approach,fetch --goal minigrid-doorkey-8x8:key
        [--episodes 50] [--steps 400]

Runs the primitives of `--chain` one after another from the start of unseen evaluation seeds,
each option until it ends at its goal (or its cap), the last until the episode ends or `--steps`
in all (`core.learn.option_chain.ChainPolicy`), and says on how many episodes the preset
`--goal` held at some step, and after how many steps on average: a curriculum's first stages
judged as the task over them would use them. Most likely actions, then sampled ones.
"""

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from core.common.seeds import EVAL_SEED_BASE
from core.common.stats import wilson
from core.envs.env import make_env
from core.learn.option_chain import ChainPolicy, chain_runs
from core.learn.options_env import menu_runs
from core.store.presets import load_preset
from core.store.workspace import Workspace


def reached(
    ws: Workspace, names: list[str], goal: str, episodes: int, steps: int, sampled: bool
) -> dict[str, Any]:
    runs = chain_runs(ws, names) if sampled else menu_runs(ws, names, deterministic=True)
    if not sampled:
        chain_runs(ws, names)  # the same refusal of a primitive that is no option
    policy, preset = ChainPolicy(runs), load_preset(goal)
    env = make_env(ws.env_id, ws.env_kwargs)
    hit, at = 0, []
    for i in range(episodes):
        seed = EVAL_SEED_BASE + i
        obs, _ = env.reset(seed=seed)
        policy.reset(seed)
        for t in range(steps):
            if preset.holds(np.asarray(obs)[None])[0]:
                hit += 1
                at.append(t)
                break
            obs, _, term, trunc, _ = env.step(policy.act(obs))
            if term or trunc:
                break
    lo, hi = wilson(hit, episodes)
    return {"rate": hit / episodes, "ci95": [lo, hi], "mean_steps": float(np.mean(at)) if at else None}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("-w", "--workspace", required=True)
    p.add_argument("--chain", required=True, help="primitives, first to last, comma-separated")
    p.add_argument("--goal", required=True, help="the preset FILE:GOAL to reach")
    p.add_argument("--episodes", type=int, default=50)
    p.add_argument("--steps", type=int, default=400)
    a = p.parse_args()
    names = a.chain.split(",")
    with Workspace.open(Path(a.workspace)) as ws:
        out = {
            "chain": names,
            "goal": a.goal,
            "episodes": a.episodes,
            "steps": a.steps,
            "most_likely": reached(ws, names, a.goal, a.episodes, a.steps, sampled=False),
            "sampled": reached(ws, names, a.goal, a.episodes, a.steps, sampled=True),
        }
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
