"""Evaluations kept with the primitive version they measured.

An evaluation is deterministic given the primitive, the seeds and the settings,
so it is stored (one JSON file per primitive id and settings, written atomically)
and shown again after a restart instead of being run again. A primitive's id is
its version: names are never reused, and a new training is a new row.
"""

import json
import math
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING, Any

from core.fileio import MAX_JSON_FILE, read_bounded, write_bytes_atomic
from core.jsonl import stored_loads
from core.numbers import is_finite, is_int, is_number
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
    write_bytes_atomic(folder / f"{_key(cfg)}.json", json.dumps(record).encode("utf-8"))


def stored_evaluation(ws: Workspace, name: str, cfg: "EvalConfig") -> dict[str, Any] | None:
    """The stored report of this primitive version with these settings, if there is one."""
    prim = get_primitive(ws, name)
    report = _read(_folder(ws, prim.id) / f"{_key(cfg)}.json", prim.id)
    if report is None:
        return None
    # The settings the file's name encodes must be the ones stored inside it.
    stored, asked = report.get("config", {}), asdict(cfg)
    keyed = ("seed", "episodes", "deterministic", "warmup", "horizon")
    return report if all(stored.get(k) == asked[k] for k in keyed) else None


def latest_evaluation(ws: Workspace, name: str) -> dict[str, Any] | None:
    """The most recently stored report of this primitive version (any settings)."""
    prim = get_primitive(ws, name)
    files = sorted(_folder(ws, prim.id).glob("*.json"), key=lambda p: p.stat().st_mtime)
    return _read(files[-1], prim.id) if files else None


def _read(path: Path, primitive_id: int) -> dict[str, Any] | None:
    """The report in `path`, or None (evaluate again) if it is absent, cut short, of another
    primitive, or not in the shape the screens and commands read."""
    try:
        record = stored_loads(read_bounded(path, MAX_JSON_FILE).decode("utf-8"))
    except (OSError, ValueError, RecursionError):
        return None
    if not isinstance(record, dict) or record.get("primitive_id") != primitive_id:
        return None
    report = upgraded(record)
    return report if _sound(report) else None


def _sound(report: dict[str, Any], depth: int = 0) -> bool:
    """Each figure a reader takes by key is there and is a number in its range, with a 95%
    interval of two numbers (a mean may be NaN: no step was counted)."""
    if not isinstance(report.get("config", {}), dict):
        return False
    if depth == 0:
        episodes, seeds = report.get("episodes"), report.get("seeds")
        if not (is_int(episodes) and 1 <= episodes <= 10**6):
            return False
        if not (isinstance(seeds, list) and len(seeds) == 2):
            return False
        if not all(is_int(x) and 0 <= x < 2**32 for x in seeds):
            return False
    length = report.get("episode_length", 0)
    if not (is_finite(length) and 0 <= length <= 10**7):
        return False
    count = report.get("success", {}).get("count", 0) if isinstance(report.get("success"), dict) else 0
    if not (is_int(count) and count >= 0):
        return False
    for key, value in (("return", "mean"), ("hold_rate", "mean"), ("success", "rate")):
        if key not in report:
            continue
        part = report[key]
        if not isinstance(part, dict) or not is_number(part.get(value)):
            return False
        ci = part.get("ci95")
        if not (isinstance(ci, list) and len(ci) == 2 and all(is_number(x) for x in ci)):
            return False
        if key != "return" and not (math.isnan(part[value]) or 0 <= part[value] <= 1):
            return False
    sampled = report.get("sampled")
    return sampled is None or (depth == 0 and isinstance(sampled, dict) and _sound(sampled, 1))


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
