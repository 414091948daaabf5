"""Workspaces of a comparison: fresh ones, and copies of a case study as it stood after its
demonstrations (its primitives and demonstrations, nothing learned from them)."""

import shutil
import sqlite3
from pathlib import Path

from core.common.errors import PrimerError
from core.common.fileio import links_under
from core.common.text import path_text
from core.store.workspace import DB_NAME, Workspace


def fresh(root: Path, env_id: str) -> Workspace:
    """The workspace at `root`, created if it does not exist yet."""
    return Workspace.open(root) if Workspace.exists(root) else Workspace.create(root, env_id)


def copy_demonstrated(base: str | Path, out: str | Path, task: str = "land") -> Workspace:
    """`out` (replaced) as a copy of `base` as it stood after its demonstrations: without the
    task primitive and `bc`, reward models, judged and rule comparisons, or jobs; opened."""
    for path, what in ((Path(base), "the workspace copied"), (Path(out), "the copy's folder")):
        if path.is_symlink():
            raise PrimerError(f"{path_text(path)} ({what}) is a symbolic link; remove it and run again")
    copied = [p for p in links_under(Path(base)) if p.relative_to(base).parts[0] != "jobs"]
    if links := [p for p in copied if not p.name.startswith(DB_NAME)]:
        # A copy follows links: a link planted in a seed's workspace would copy what it leads to.
        raise PrimerError(
            f"{path_text(links[0])} is a symbolic link, which Primer does not follow inside a workspace;"
            " run `primer doctor` on it"
        )
    shutil.rmtree(out, ignore_errors=True)
    shutil.copytree(base, out, symlinks=True, ignore=shutil.ignore_patterns("jobs", "primer.sqlite*"))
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
