"""How a LunarLander policy's episodes end, and what a reward model pays for them.

    python bench/exp_land_endings.py -w WS --policy NAME_OR_FOLDER [--episodes 50]
        [--reward NAME --versions 1,5]

For each way of acting (most likely and sampled actions) on unseen seeds: how many episodes
landed, came to rest off the pad, crashed (or left the screen), sat on the ground or hovered to
the time limit, their mean length and how often an engine fired; and, with `--reward`, each
reward model version's learned return of them as PPO sees it (discounted at 0.999, a terminated
episode's last reward held to the 1,000-step limit). `--policy` is a primitive's name or a saved
policy's folder (a reward job's `round-K`). Every figure is recorded in docs/land.md.
"""

import argparse
import json
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from core.common.seeds import EVAL_SEED_BASE
from core.envs.env import make_env
from core.learn.policy_store import load_ppo
from core.learn.primitives import PrimitivePolicy, get_primitive, load_model
from core.learn.reward_model import load_reward_model
from core.store.replay import env_action
from core.store.workspace import Workspace

GAMMA, HORIZON = 0.999, 1000


def ending(env: Any, obs: np.ndarray, terminated: bool) -> str:
    base = env.unwrapped
    if terminated and not base.lander.awake and not base.game_over:
        return "landed" if abs(float(obs[0])) <= 0.2 else "rest-off-pad"
    if terminated:
        return "crash-or-off"
    return "limit-sitting" if obs[6] > 0 and obs[7] > 0 else "limit-hover"


def learned_return(model: Any, obs: np.ndarray, terminated: bool) -> float:
    r = model.score(obs[1:]).astype(np.float64)
    g = float((GAMMA ** np.arange(len(r)) * r).sum())
    if terminated:
        left = max(0, HORIZON - len(r))
        g += float(r[-1]) * GAMMA ** len(r) * (1 - GAMMA**left) / (1 - GAMMA)
    return g


def main() -> None:
    import torch

    torch.set_num_threads(1)
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("-w", "--workspace", required=True)
    ap.add_argument("--policy", required=True)
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--reward", default=None)
    ap.add_argument("--versions", default="")
    a = ap.parse_args()
    ws = Workspace.open(Path(a.workspace))
    folder = Path(a.policy)
    model = load_ppo(folder) if folder.is_dir() else load_model(ws, get_primitive(ws, a.policy))
    rewards = (
        {int(v): load_reward_model(ws, a.reward, int(v)) for v in a.versions.split(",") if v}
        if a.reward
        else {}
    )
    for det in (True, False):
        policy = PrimitivePolicy(model, "policy", deterministic=det)
        policy.reset(EVAL_SEED_BASE)
        rows: dict[str, list[dict[str, float]]] = defaultdict(list)
        for i in range(a.episodes):
            env = make_env(ws.env_id, ws.env_kwargs)
            obs, _ = env.reset(seed=EVAL_SEED_BASE + i)
            seen, fired = [obs], 0
            while True:
                act = env_action(policy.act_batch(obs[None])[0])
                fired += int(act != 0)
                obs, _, term, trunc, _ = env.step(act)
                seen.append(obs)
                if term or trunc:
                    break
            kind = ending(env, obs, term)
            track = np.asarray(seen, dtype=np.float32)
            row = {"length": len(seen) - 1, "fired": fired / (len(seen) - 1)}
            row |= {f"G_v{v}": learned_return(m, track, term) for v, m in rewards.items()}
            rows[kind].append(row)
            env.close()
        summary = {
            kind: {"n": len(rs), **{k: round(float(np.mean([r[k] for r in rs])), 2) for k in rs[0]}}
            for kind, rs in sorted(rows.items())
        }
        print(json.dumps({"actions": "most likely" if det else "sampled", "endings": summary}), flush=True)


if __name__ == "__main__":
    main()
