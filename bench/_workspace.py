"""Experiment workspaces: a copy of a base workspace without its training results."""

import shutil
from pathlib import Path

from core.store.workspace import Workspace
from core.study.compare.workspaces import copy_demonstrated


def copy_without_training(base: str | Path, out: str | Path) -> Workspace:
    """`out` (replaced) as a copy of `base` without its jobs and primitives, opened."""
    shutil.rmtree(out, ignore_errors=True)
    shutil.copytree(base, out, ignore=shutil.ignore_patterns("jobs", "primitives"))
    ws = Workspace.open(Path(out))
    with ws.transaction() as db:
        db.execute("DELETE FROM primitives")
        db.execute("DELETE FROM jobs")
    return ws


__all__ = ["copy_demonstrated", "copy_without_training"]


def copy_with_primitives(base: str | Path, out: str | Path) -> Workspace:
    """`out` (replaced) as a copy of a case study's workspace as it stood before its
    demonstrations: its episodes, labels, discriminators and goal primitives; no
    demonstrations, segments, comparisons, reward models, `land`, `bc` or jobs."""
    ws = copy_demonstrated(base, out)
    demo_files = [r["path"] for r in ws.query("SELECT path FROM episodes WHERE source = 'demo'")]
    segment_files = {r["path"] for r in ws.query("SELECT DISTINCT path FROM segments")}
    with ws.transaction() as db:
        db.execute("DELETE FROM comparisons")
        db.execute("DELETE FROM segments")
        db.execute("DELETE FROM demonstrations")
        db.execute("DELETE FROM effort WHERE context IN ('demo', 'judge')")
        db.execute("DELETE FROM episodes WHERE source = 'demo'")
    for rel in [*demo_files, *segment_files]:
        ws.path(rel).unlink(missing_ok=True)
    shutil.rmtree(ws.path("demos"), ignore_errors=True)
    return ws


__all__ += ["copy_with_primitives"]


def untrained_primitives(root: Path, env_id: str) -> Workspace:
    """A workspace of `env_id` with four primitives as PPO makes them (untrained)."""
    from stable_baselines3 import PPO

    from core.envs.env import make_env
    from core.learn.ppo import PPOConfig, ppo_kwargs
    from core.learn.primitive_config import ClonedConfig, CloningRun
    from core.learn.primitives import register_primitive

    ws = Workspace.create(root, env_id)
    for i in range(1, 5):
        model = PPO("MlpPolicy", make_env(env_id), **ppo_kwargs(PPOConfig(seed=i)))
        register_primitive(
            ws,
            model,
            name=f"u{i}",
            kind="bc",
            goal=None,
            disc_id=None,
            job_id=None,
            config=ClonedConfig(CloningRun(epochs=0, seed=i, steps=0, demonstrations=0)),
            steps=0,
            seconds=0,
        )
    return ws


__all__ += ["untrained_primitives"]
