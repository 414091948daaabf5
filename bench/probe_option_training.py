"""A probe of how a DoorKey goal primitive trains (docs/doorkey.md, attempts 26-28), outside the
job machinery: PPO with rl-zoo's MiniGrid settings on goal GOAL's discriminator in workspace WS,
either on episodes that end where the option would end (`ends`: the goal held at 0.9 for 3
steps, an absorbing end; or 200 steps, a truncation) or on the env's whole episodes (`whole`),
then from the env's start on 50 unseen seeds (10,000,000 on) how often the goal's preset holds within 200 and
400 steps, most likely and sampled (SB3's own sampling, not sharpened).

    python bench/probe_option_training.py WS GOAL ends|whole STEPS [TAG]

The env is the workspace's, through its kit (`PRIMER_ENVKITS` for an experiment's kit). The
model is saved as /tmp/probe-{mode}-{steps}{TAG}.zip.
"""

import json
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from stable_baselines3 import PPO
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

from core.envs.env import make_env
from core.learn.discriminator import load_discriminator
from core.learn.reward_wrapper import LearnedReward
from core.store.option_ends import EndWatch, GoalEnd
from core.store.presets import load_preset
from core.store.workspace import Workspace

PROBE_SEEDS = 10_000_000
"""The first of the 50 evaluation seeds: beyond any seed the probe trains on (12,345 on)."""


def main() -> int:
    torch.set_num_threads(1)
    ws_dir, goal, mode, steps = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
    tag = sys.argv[5] if len(sys.argv) > 5 else ""
    ws = Workspace.open(Path(ws_dir))
    disc = load_discriminator(ws, goal)
    end = GoalEnd()

    class EndsAtGoal(gym.Wrapper[Any, Any, Any, Any]):
        """One env's episode ended where the option would end (a per-env probe of the rule)."""

        def reset(self, **kw: Any) -> Any:
            self.watch = EndWatch(end)
            return self.env.reset(**kw)

        def step(self, a: Any) -> Any:
            obs, r, te, tr, info = self.env.step(a)
            if self.watch.step(float(disc.prob(np.asarray(obs)[None])[0])) and not (te or tr):
                if self.watch.at_goal:
                    te = True
                else:
                    tr = True
                    info["TimeLimit.truncated"] = True
            return obs, r, te, tr, info

    def one() -> Monitor:
        e: Any = make_env(ws.env_id, ws.env_kwargs)
        return Monitor(EndsAtGoal(e) if mode == "ends" else e)

    venv = DummyVecEnv([one] * 8)
    venv.seed(12345)
    wrapped = LearnedReward(venv, disc, absorbing=mode == "ends", gamma=0.99, horizon=640)
    model = PPO(
        "MlpPolicy",
        wrapped,
        n_steps=128,
        batch_size=64,
        n_epochs=10,
        gamma=0.99,
        gae_lambda=0.95,
        ent_coef=0.0,
        learning_rate=2.5e-4,
        clip_range=0.2,
        policy_kwargs={"net_arch": [64, 64]},
        seed=0,
        device="cpu",
        verbose=0,
    )
    t0 = time.time()
    model.learn(steps)
    out: dict[str, Any] = {"mode": mode, "steps": steps, "seconds": round(time.time() - t0)}
    preset = load_preset("minigrid-doorkey-8x8:" + goal)
    env = make_env(ws.env_id, ws.env_kwargs)
    for det in (True, False):
        at = []
        for i in range(50):
            obs, _ = env.reset(seed=PROBE_SEEDS + i)
            for t in range(400):
                if preset.holds(np.asarray(obs)[None])[0]:
                    at.append(t)
                    break
                a, _ = model.predict(obs, deterministic=det)
                obs, _, te, tr, _ = env.step(int(a))
                if te or tr:
                    break
        out["most_likely" if det else "sampled"] = {
            "within_200": sum(t <= 200 for t in at) / 50,
            "within_400": len(at) / 50,
            "mean_steps": float(np.mean(at)) if at else None,
        }
    model.save(f"/tmp/probe-{mode}-{steps}{tag}.zip")
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
