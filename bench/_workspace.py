"""Experiment workspaces: a copy of a base workspace without its training results."""

import shutil
from pathlib import Path

from core.compare.workspaces import copy_demonstrated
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


__all__ = ["copy_demonstrated", "copy_without_training"]
