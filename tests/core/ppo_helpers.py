"""Tiny PPO budgets and waiting helpers shared by the job tests."""

import time
from collections.abc import Callable

from core.discriminator import get_discriminator_info
from core.ppo import PPOConfig
from core.workspace import Workspace

TINY = PPOConfig(n_envs=2, n_steps=256, batch_size=64, n_epochs=1, checkpoint_every=1024)


def ppo_config(ws: Workspace, name: str, steps: int) -> dict[str, object]:
    v = get_discriminator_info(ws, "stable").version
    return {"primitive": name, "goal": "stable", "disc_version": v, "steps": steps, "ppo": TINY.to_json()}


def wait_until(pred: Callable[[], bool], timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout
    while not pred():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.1)
