"""Uniformly random actions from the env's start, on `exp_doorkey_chain.py`'s unseen seeds: the
baseline a chain of DoorKey options is read against.

    python bench/exp_doorkey_random.py [--env MiniGrid-DoorKey-8x8-v0] [--goals key,door,open]
        [--episodes 50] [--steps 400]

For each goal of the preset file `--presets`, on how many episodes it held at
some step within 200 and within `--steps` steps, and after how many steps on average. Each
episode's actions are drawn from its own seed, so the figures are the same on every run.
"""

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from core.common.seeds import EVAL_SEED_BASE
from core.envs.env import make_env
from core.store.presets import load_preset


def reached(env_id: str, goal: str, episodes: int, steps: int) -> dict[str, Any]:
    env = make_env(env_id, {})
    preset = load_preset(goal)
    n = int(env.action_space.n)  # type: ignore[attr-defined]
    at: list[int] = []
    for i in range(episodes):
        seed = EVAL_SEED_BASE + i
        rng = np.random.default_rng(seed)
        obs, _ = env.reset(seed=seed)
        for t in range(steps):
            if preset.holds(np.asarray(obs)[None])[0]:
                at.append(t)
                break
            obs, _, term, trunc, _ = env.step(int(rng.integers(0, n)))
            if term or trunc:
                break
    return {
        "within_200": sum(t <= 200 for t in at) / episodes,
        f"within_{steps}": len(at) / episodes,
        "mean_steps": float(np.mean(at)) if at else None,
    }


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--env", default="MiniGrid-DoorKey-8x8-v0")
    p.add_argument("--presets", default="minigrid-doorkey-8x8", help="the preset file of the goals")
    p.add_argument("--goals", default="key,door,open")
    p.add_argument("--episodes", type=int, default=50)
    p.add_argument("--steps", type=int, default=400)
    a = p.parse_args()
    out = {goal: reached(a.env, f"{a.presets}:{goal}", a.episodes, a.steps) for goal in a.goals.split(",")}
    print(json.dumps({"env": a.env, "episodes": a.episodes, "random": out}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
