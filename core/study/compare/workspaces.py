"""Workspaces of a comparison: fresh ones, and copies of a case study as it stood after its
demonstrations (its primitives and demonstrations, nothing learned from them)."""

import shutil
import sqlite3
from pathlib import Path

from core.store.workspace import DB_NAME, Workspace


def fresh(root: Path, env_id: str) -> Workspace:
    """The workspace at `root`, created if it does not exist yet."""
    return Workspace.open(root) if Workspace.exists(root) else Workspace.create(root, env_id)


def copy_demonstrated(base: str | Path, out: str | Path, task: str = "land") -> Workspace:
    """`out` (replaced) as a copy of `base` as it stood after its demonstrations: without the
    task primitive and `bc`, reward models, judged and rule comparisons, or jobs; opened."""
    shutil.rmtree(out, ignore_errors=True)
    shutil.copytree(base, out, ignore=shutil.ignore_patterns("jobs", "primer.sqlite*"))
    # SQLite's own backup: a consistent copy even while another process writes to `base`.
    src = sqlite3.connect(Path(base) / DB_NAME)
    dst = sqlite3.connect(Path(out) / DB_NAME)
    try:
        src.backup(dst)
    finally:
        dst.close()
        src.close()
    ws = Workspace.open(Path(out))
    with ws.transaction() as db:
        db.execute("DELETE FROM primitives WHERE name IN (?, 'bc')", (task,))
        db.execute("DELETE FROM reward_models")
        db.execute("DELETE FROM comparisons WHERE source != 'demo'")
        db.execute("UPDATE primitives SET job_id = NULL")  # the jobs and their folders stay behind
        db.execute("DELETE FROM jobs")
    # Their folders go with their rows: the copy is this comparison's own.
    for rel in (f"models/primitives/{task}", "models/primitives/bc", "models/rewards"):
        shutil.rmtree(ws.path(rel), ignore_errors=True)
    return ws
