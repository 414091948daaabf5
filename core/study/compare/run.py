"""Run a comparison: every method on every seed, primer first (the others take its budget), each
row stored once finished, so a stopped comparison resumes where it stopped."""

import json
from pathlib import Path
from typing import Any

from core.common.errors import PrimerError
from core.common.fileio import MAX_JSON_FILE, read_bounded, write_bytes_atomic
from core.common.jsonl import stored_loads
from core.jobs.settings import command_cluster, command_settings, overridden, seeds_side_by_side
from core.store.workspace import DB_NAME

from .apart import run_seeds_apart
from .methods import Progress
from .one_seed import run_seed
from .report import write
from .spec import COMPARE_SEEDS, CompareConfig


def check_config(root: Path, cfg: CompareConfig) -> None:
    """A folder holds one comparison: its settings are written once and must match on resume."""
    path = root / "config.json"
    mine = json.loads(json.dumps(cfg.to_json()))
    if path.exists():
        try:
            theirs = json.loads(
                json.dumps(CompareConfig.from_json(stored_loads(read_bounded(path, MAX_JSON_FILE))).to_json())
            )
        except (OSError, ValueError, TypeError, KeyError, RecursionError) as exc:  # a FIFO, a folder
            raise PrimerError(f"{path} is not a comparison's settings ({exc})") from None
        except PrimerError as exc:  # read, but not as a comparison's settings are
            raise PrimerError(f"{path} is not a comparison's settings ({exc})") from None
        if {k: v for k, v in theirs.items() if k not in ("seeds", "methods")} != {
            k: v for k, v in mine.items() if k not in ("seeds", "methods")
        }:
            raise PrimerError(f"{root} holds a comparison with other settings; use another folder")
    root.mkdir(parents=True, exist_ok=True)
    write_bytes_atomic(path, json.dumps(mine, indent=2).encode())  # replaces a planted link, not its target


def run_compare(
    root: Path,
    cfg: CompareConfig,
    progress: Progress,
    slots: int | None = 2,
    seeds_at_once: int | None = None,
) -> dict[str, Any]:
    """Every method on every seed; `slots` jobs at a time in each seed's workspaces (None: each
    workspace's setting). `seeds_at_once` seeds run side by side, each in a process of its own
    (None: as many as the backend runs side by side: every seed on Ray, one locally)."""
    if root.is_symlink():  # its workspaces would be made wherever it leads
        raise PrimerError(f"{root} is a symbolic link; give the comparison's own folder")
    if root.exists() and not root.is_dir():
        raise PrimerError(f"{root} is a file; a comparison needs a folder")
    if (root / DB_NAME).exists() or (root / DB_NAME).is_symlink():
        raise PrimerError(
            f"{root} is a workspace (it holds {DB_NAME}); a comparison makes workspaces of its own in"
            " its folder: give another one"
        )
    from core.study.casestudy import find_study

    find_study(cfg.study)
    if seeds_at_once is not None:
        COMPARE_SEEDS.check("seeds at once", seeds_at_once)
    check_config(root, cfg)
    with overridden(slots=slots):
        settings = command_settings()
        if seeds_at_once is None:
            seeds_at_once = seeds_side_by_side(settings, len(cfg.seeds))
        with command_cluster(settings):
            if min(seeds_at_once, len(cfg.seeds)) > 1:
                run_seeds_apart(root, cfg, seeds_at_once, settings, progress)
            rows = [row for seed in cfg.seeds for row in run_seed(root, cfg, seed, progress)]
        return write(root, cfg, rows)
