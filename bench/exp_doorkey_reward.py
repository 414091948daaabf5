"""What a DoorKey workspace's learned reward pays for: its mean per step along the kit's planner,
along random actions and turning in place, and along the planner by phase (fetching the key,
opening the door, going to the goal), on unseen seeds, for the first and the last version.

    python bench/exp_doorkey_reward.py -w WS [--reward reach] [--seeds 20] [--steps 60]

A reward PPO can climb pays more as the planner gets closer to the next thing within a phase,
not only when a phase is done; this shows which it is (docs/doorkey.md, attempt 10).
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from core.envs.env import make_env
from core.envs.kits.minigrid import LEFT, planner
from core.learn.reward_model import list_reward_models, load_reward_model
from core.store.workspace import Workspace

SEED_BASE = 2_000_000
"""Reset seeds used by no training, validation or evaluation."""


def phase(env: object) -> int:
    """0 while the door is locked and the key not held, 1 until the door is open, then 2."""
    u = env.unwrapped  # type: ignore[attr-defined]
    doors = [c for c in u.grid.grid if c is not None and c.type == "door"]
    if u.carrying is None and any(d.is_locked for d in doors):
        return 0
    return 1 if any(not d.is_open for d in doors) else 2


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("-w", "--workspace", required=True)
    p.add_argument("--reward", default="reach")
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--steps", type=int, default=60)
    a = p.parse_args()
    rng = np.random.default_rng(0)
    out: dict[str, dict[str, float | None]] = {}
    with Workspace.open(Path(a.workspace)) as ws:
        versions = sorted(m.version for m in list_reward_models(ws) if m.name == a.reward)
        if not versions:
            p.error(f"no reward model {a.reward!r} in {a.workspace}")
        for v in sorted({versions[0], versions[-1]}):
            model = load_reward_model(ws, a.reward, v)
            per: dict[str, list[float]] = {"planner": [], "random": [], "turning": []}
            by_phase: dict[int, list[float]] = {0: [], 1: [], 2: []}
            for seed in range(SEED_BASE, SEED_BASE + a.seeds):
                for kind in per:
                    env = make_env(ws.env_id, ws.env_kwargs)
                    obs, _ = env.reset(seed=seed)
                    observations, actions, phases = [], [], []
                    for _ in range(a.steps):
                        act = planner(env, obs) if kind == "planner" else LEFT
                        if kind == "random":
                            act = int(rng.integers(7))  # MiniGrid's seven actions
                        observations.append(obs)
                        actions.append(act)
                        phases.append(phase(env))
                        obs, _, term, trunc, _ = env.step(act)
                        if term or trunc:
                            break
                    env.close()
                    scores = model.score(np.asarray(observations), np.asarray(actions))
                    per[kind].append(float(np.mean(scores)))
                    if kind == "planner":
                        for ph, x in zip(phases, scores, strict=True):
                            by_phase[ph].append(float(x))
            figures: dict[str, float | None] = {k: round(float(np.mean(x)), 3) for k, x in per.items()}
            out[f"v{v}"] = figures | {
                f"planner {name}": round(float(np.mean(by_phase[i])), 3) if by_phase[i] else None
                for i, name in enumerate(("fetching the key", "opening the door", "to the goal"))
            }
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
