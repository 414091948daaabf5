"""Tiny PPO budgets and waiting helpers shared by the job tests."""

import time
from collections.abc import Callable

from core.jobs import Job, enqueue
from core.jobs.kinds.goal_primitive import GoalPrimitiveSpec
from core.jobs.spec import JobSpec
from core.learn.discriminator import get_discriminator_info
from core.learn.ppo import PPOConfig
from core.store.workspace import Workspace

TINY = PPOConfig(n_envs=2, n_steps=256, batch_size=64, n_epochs=1, checkpoint_every=1024)


def ppo_spec(ws: Workspace, name: str, steps: int, candidates: int = 1) -> GoalPrimitiveSpec:
    """A goal primitive's spec on goal `stable` with tiny PPO settings (checks not made)."""
    v = get_discriminator_info(ws, "stable").version
    return GoalPrimitiveSpec(
        primitive=name, goal="stable", disc_version=v, steps=steps, candidates=candidates, ppo=TINY
    )


def start(ws: Workspace, spec: JobSpec) -> Job:
    """Queue `spec` as it is (tests of the runner, past the submit checks)."""
    return enqueue(ws, spec, getattr(spec, "primitive", "job"))


def wait_until(pred: Callable[[], bool], timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout
    while not pred():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.1)
