"""Evaluations kept with the primitive version they measured.

An evaluation is deterministic given the primitive, the seeds and the settings,
so it is stored (one JSON file per primitive id and settings, written atomically)
and shown again after a restart instead of being run again. A primitive's id is
its version: names are never reused, and a new training is a new row.
"""

import json
import os
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING, Any

from core.primitives import get_primitive
from core.workspace import Workspace

if TYPE_CHECKING:
    from core.evaluate import EvalConfig

FOLDER = "models/evaluations"


def _key(cfg: "EvalConfig") -> str:
    kind = "likely" if cfg.deterministic else "sampled"
    return f"{cfg.seed}-{cfg.episodes}-{kind}-{cfg.warmup}-{cfg.horizon}"


def _folder(ws: Workspace, primitive_id: int) -> Path:
    return ws.path(f"{FOLDER}/{primitive_id}")


def store_evaluation(ws: Workspace, name: str, cfg: "EvalConfig", report: dict[str, Any]) -> None:
    prim = get_primitive(ws, name)
    folder = _folder(ws, prim.id)
    folder.mkdir(parents=True, exist_ok=True)
    record = {**report, "primitive_id": prim.id, "config": asdict(cfg)}
    path = folder / f"{_key(cfg)}.json"
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(record), encoding="utf-8")
    os.replace(tmp, path)


def stored_evaluation(ws: Workspace, name: str, cfg: "EvalConfig") -> dict[str, Any] | None:
    """The stored report of this primitive version with these settings, if there is one."""
    prim = get_primitive(ws, name)
    return _read(_folder(ws, prim.id) / f"{_key(cfg)}.json", prim.id)


def latest_evaluation(ws: Workspace, name: str) -> dict[str, Any] | None:
    """The most recently stored report of this primitive version (any settings)."""
    prim = get_primitive(ws, name)
    files = sorted(_folder(ws, prim.id).glob("*.json"), key=lambda p: p.stat().st_mtime)
    return _read(files[-1], prim.id) if files else None


def _read(path: Path, primitive_id: int) -> dict[str, Any] | None:
    try:
        record: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None  # absent, or cut short: evaluate again
    if record.get("primitive_id") != primitive_id:
        return None
    return upgraded(record)


def upgraded(report: dict[str, Any]) -> dict[str, Any]:
    """A report stored before success had its own name (LunarLander's `landing`) in today's shape."""
    old = report.pop("landing", None)
    if isinstance(old, dict) and "success" not in report:
        report["success"] = {
            "rate": old.get("rate"),
            "count": old.get("landed"),
            "ci95": old.get("ci95"),
            "name": "landing",
        }
    if isinstance(report.get("sampled"), dict):
        upgraded(report["sampled"])
    return report
