"""Experiment workspaces: a copy of a base workspace without its training results."""

import shutil
from pathlib import Path

from core.workspace import Workspace


def copy_without_training(base: str | Path, out: str | Path) -> Workspace:
    """`out` (replaced) as a copy of `base` without its jobs and primitives, opened."""
    shutil.rmtree(out, ignore_errors=True)
    shutil.copytree(base, out, ignore=shutil.ignore_patterns("jobs", "primitives"))
    ws = Workspace.open(Path(out))
    with ws.transaction() as db:
        db.execute("DELETE FROM primitives")
        db.execute("DELETE FROM jobs")
    return ws


def copy_demonstrated(base: str | Path, out: str | Path) -> Workspace:
    """`out` (replaced) as a copy of `base` as it stood after its demonstrations: without `land`
    and `bc`, reward models, judged and rule comparisons, or jobs; opened."""
    shutil.rmtree(out, ignore_errors=True)
    shutil.copytree(base, out, ignore=shutil.ignore_patterns("jobs"))
    ws = Workspace.open(Path(out))
    with ws.transaction() as db:
        db.execute("DELETE FROM primitives WHERE name IN ('land', 'bc')")
        db.execute("DELETE FROM reward_models")
        db.execute("DELETE FROM comparisons WHERE source != 'demo'")
        db.execute("DELETE FROM jobs")
    return ws
