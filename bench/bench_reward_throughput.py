"""PPO steps/s on a discriminator reward against PPO on the env reward, same settings, same run.

Three runs of the same PPO (rl-zoo LunarLander settings, one torch thread):
the env's own reward; the discriminator through `DiscriminatorReward` (one batched
forward pass per vector step); and a naive per-env `gymnasium.RewardWrapper` that
calls the discriminator once per env step. Goal: batched/env >= 0.9.
One run of each is noisy on a shared machine (0.82 and 1.16 in two runs of the
same code), so they run interleaved `--repeats` times and the median of the
per-round ratios is reported. Usage: python bench/bench_reward_throughput.py [--repeats 3]
"""

import argparse
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv

from core.envs.env import make_env
from core.feedback.autolabel import label_auto
from core.learn.discriminator import Discriminator, DiscriminatorConfig, train_discriminator
from core.learn.ppo import PPOConfig, make_vec_env, ppo_kwargs
from core.learn.reward_wrapper import DiscriminatorReward
from core.store.episodes import record
from core.store.goals import add_goal
from core.store.workspace import Workspace

STEPS = 65_536


class NaiveReward(gym.Wrapper[Any, Any, Any, Any]):
    def __init__(self, env: gym.Env[Any, Any], disc: Discriminator) -> None:
        super().__init__(env)
        self.disc = disc

    def step(self, action: Any) -> Any:
        obs, _, term, trunc, info = self.env.step(action)
        return obs, float(self.disc.prob(np.asarray(obs)[None])[0]), term, trunc, info


def steps_per_s(venv: VecEnv, cfg: PPOConfig) -> float:
    model = PPO("MlpPolicy", venv, **ppo_kwargs(cfg))
    t0 = time.perf_counter()
    model.learn(STEPS)
    return model.num_timesteps / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    torch.set_num_threads(1)
    cfg = PPOConfig()
    with tempfile.TemporaryDirectory() as tmp:
        ws = Workspace.create(Path(tmp) / "ws", "LunarLander-v3")
        record(ws, 30, seed=0)
        add_goal(ws, "stable")
        label_auto(ws, "stable", "lunarlander:stable", 300)
        info = train_discriminator(ws, "stable", DiscriminatorConfig(max_epochs=50))
        disc = Discriminator(ws, info)
        rates: dict[str, list[float]] = {"env": [], "batched": [], "naive": []}
        for r in range(args.repeats):
            rates["env"].append(steps_per_s(make_vec_env(ws.env_id, {}, cfg), cfg))
            rates["batched"].append(
                steps_per_s(DiscriminatorReward(make_vec_env(ws.env_id, {}, cfg), disc), cfg)
            )
            naive_env = DummyVecEnv(
                [lambda: Monitor(NaiveReward(make_env(ws.env_id), disc)) for _ in range(cfg.n_envs)]
            )
            rates["naive"].append(steps_per_s(naive_env, cfg))
            print(
                f"round {r + 1}: env {rates['env'][-1]:.0f}, batched {rates['batched'][-1]:.0f}, "
                f"naive {rates['naive'][-1]:.0f} steps/s",
                flush=True,
            )
    env = np.asarray(rates["env"])
    batched, naive = np.asarray(rates["batched"]), np.asarray(rates["naive"])
    print(f"PPO, {STEPS} env steps, {cfg.n_envs} envs, one torch thread; medians of {args.repeats} rounds")
    print(f"env reward                      {np.median(env):8.0f} steps/s")
    print(
        f"discriminator, batched wrapper  {np.median(batched):8.0f} steps/s"
        f"   ratio {np.median(batched / env):.2f} (rounds {', '.join(f'{x:.2f}' for x in batched / env)})"
    )
    print(
        f"discriminator, naive per env    {np.median(naive):8.0f} steps/s"
        f"   ratio {np.median(naive / env):.2f} (rounds {', '.join(f'{x:.2f}' for x in naive / env)})"
    )
    print("goal: batched ratio >= 0.9")


if __name__ == "__main__":
    main()
