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
