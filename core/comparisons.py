"""Segments and the comparisons between them ("better ≻ worse"), for preference learning.

A segment is self-contained: its start state `(seed, action prefix)`, the
actions taken from there, the observations (one more than the actions, the
first being the start) and rewards, and whether it ended the episode. Its
arrays live in an .npz file shared by the segments written together (one per
demonstration decision, or one per import), its metadata in a row.

A comparison has a source: `demo` (a demonstration choice), `judge` (a person
or scripted person comparing two segments) or `rule` (a rule applied without a
person). Only the first two are human effort. JSONL export/import carries
whole segments, and an import is verified by replay and applied all or nothing.
"""

import json
import time
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from core.errors import PrimerError
from core.previews import Segment
from core.replay import env_action
from core.workspace import Workspace, read_npz, write_npz_atomic

SOURCES = ("demo", "judge", "rule")
HUMAN_SOURCES = ("demo", "judge")


@dataclass(frozen=True)
class Comparison:
    id: int
    better: int
    worse: int
    source: str
    who: str
    seconds: float | None
    demo_id: int | None
    decision: int | None
    better_label: str
    worse_label: str
    created_at: float

    def to_json(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "better": self.better,
            "worse": self.worse,
            "better_label": self.better_label,
            "worse_label": self.worse_label,
            "source": self.source,
            "who": self.who,
            "seconds": self.seconds,
            "demo": self.demo_id,
            "decision": self.decision,
            "created_at": self.created_at,
        }


def segment_arrays(key: str, seg: Segment) -> dict[str, np.ndarray]:
    return {
        f"{key}prefix": np.asarray(seg.prefix, dtype=np.int64),
        f"{key}actions": np.asarray(seg.actions),
        f"{key}observations": np.asarray(seg.observations, dtype=np.float32),
        f"{key}rewards": np.asarray(seg.rewards, dtype=np.float64),
    }


def insert_segment(
    db: Any,
    seg: Segment,
    path: str,
    key: str,
    demo_id: int | None = None,
    decision: int | None = None,
    option: int | None = None,
) -> int:
    """Insert a segment row inside an open transaction; its arrays must already be in `path`."""
    cur = db.execute(
        "INSERT INTO segments (env_id, seed, start_step, length, terminated, truncated, return, label,"
        " rng_seed, demo_id, decision, option, path, key, created_at) VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)",
        (
            seg.env_id,
            seg.seed,
            len(seg.prefix),
            len(seg.actions),
            int(seg.terminated),
            int(seg.truncated),
            seg.ret,
            seg.label,
            seg.rng_seed,
            demo_id,
            decision,
            option,
            path,
            key,
            time.time(),
        ),
    )
    return int(cur.lastrowid or 0)


def insert_comparison(
    db: Any,
    better: int,
    worse: int,
    source: str,
    who: str,
    seconds: float | None = None,
    demo_id: int | None = None,
    decision: int | None = None,
) -> int:
    if source not in SOURCES:
        raise PrimerError(f"comparison source must be one of {', '.join(SOURCES)}, not {source!r}")
    cur = db.execute(
        "INSERT INTO comparisons (better_id, worse_id, source, who, seconds, demo_id, decision, created_at)"
        " VALUES (?,?,?,?,?,?,?,?)",
        (better, worse, source, who, seconds, demo_id, decision, time.time()),
    )
    return int(cur.lastrowid or 0)


_FILES: dict[Path, dict[str, np.ndarray]] = {}


def load_segment(ws: Workspace, segment_id: int) -> Segment:
    rows = ws.query("SELECT * FROM segments WHERE id = ?", (segment_id,))
    if not rows:
        raise PrimerError(f"no segment {segment_id}")
    r = rows[0]
    path = ws.path(r["path"])
    arrays = _FILES.get(path)
    if arrays is None:
        arrays = read_npz(path)
        if len(_FILES) > 64:
            _FILES.clear()
        _FILES[path] = arrays
    k = r["key"]
    return Segment(
        env_id=r["env_id"],
        seed=int(r["seed"]),
        prefix=arrays[f"{k}prefix"],
        actions=arrays[f"{k}actions"],
        observations=arrays[f"{k}observations"],
        rewards=arrays[f"{k}rewards"],
        terminated=bool(r["terminated"]),
        truncated=bool(r["truncated"]),
        label=r["label"],
        rng_seed=r["rng_seed"],
    )


def list_comparisons(
    ws: Workspace, sources: tuple[str, ...] | None = None, demo_id: int | None = None
) -> list[Comparison]:
    sql = (
        "SELECT c.*, b.label AS better_label, w.label AS worse_label FROM comparisons c"
        " JOIN segments b ON b.id = c.better_id JOIN segments w ON w.id = c.worse_id WHERE 1=1"
    )
    args: list[Any] = []
    if sources is not None:
        sql += f" AND c.source IN ({','.join('?' * len(sources))})"
        args += list(sources)
    if demo_id is not None:
        sql += " AND c.demo_id = ?"
        args.append(demo_id)
    return [
        Comparison(
            id=r["id"],
            better=r["better_id"],
            worse=r["worse_id"],
            source=r["source"],
            who=r["who"],
            seconds=r["seconds"],
            demo_id=r["demo_id"],
            decision=r["decision"],
            better_label=r["better_label"],
            worse_label=r["worse_label"],
            created_at=r["created_at"],
        )
        for r in ws.query(sql + " ORDER BY c.id", tuple(args))
    ]


def comparison_counts(ws: Workspace) -> dict[str, int]:
    return {
        r["source"]: int(r["n"])
        for r in ws.query("SELECT source, COUNT(*) AS n FROM comparisons GROUP BY source")
    }


# -- JSONL ---------------------------------------------------------------------


def _segment_json(seg: Segment) -> dict[str, Any]:
    return {
        "env_id": seg.env_id,
        "seed": seg.seed,
        "prefix": seg.prefix.tolist(),
        "actions": seg.actions.tolist(),
        "observations": seg.observations.tolist(),
        "rewards": seg.rewards.tolist(),
        "terminated": seg.terminated,
        "truncated": seg.truncated,
        "label": seg.label,
        "rng_seed": seg.rng_seed,
    }


def export_comparisons(ws: Workspace, out: Path, sources: tuple[str, ...] | None = None) -> int:
    """One JSON object per line: source, who, seconds, and both whole segments."""
    comps = list_comparisons(ws, sources)
    tmp = Path(out).with_name(Path(out).name + ".tmp")
    with open(tmp, "w", encoding="utf-8") as fh:
        for c in comps:
            row = {
                "source": c.source,
                "who": c.who,
                "seconds": c.seconds,
                "better": _segment_json(load_segment(ws, c.better)),
                "worse": _segment_json(load_segment(ws, c.worse)),
            }
            fh.write(json.dumps(row) + "\n")
    tmp.replace(out)
    return len(comps)


def import_comparisons(ws: Workspace, path: Path, verify: bool = True) -> int:
    """Read a JSONL file of comparisons; every line is checked (and, with `verify`, each
    segment is replayed and must reproduce its observations bit for bit) before any is stored."""
    path = Path(path)
    if not path.exists():
        raise PrimerError(f"no such file: {path}")
    rows: list[tuple[str, str, float | None, Segment, Segment]] = []
    replayed: dict[tuple[int, bytes, bytes], None] = {}
    with open(path, encoding="utf-8") as fh:
        for lineno, line in enumerate(fh, 1):
            if not line.strip():
                continue
            where = f"{path}:{lineno}"
            try:
                raw = json.loads(line)
            except json.JSONDecodeError as exc:
                raise PrimerError(f"{where}: not JSON ({exc.msg})") from None
            if not isinstance(raw, dict):
                raise PrimerError(f"{where}: expected an object")
            source = raw.get("source")
            if source not in SOURCES:
                raise PrimerError(f"{where}: source must be one of {', '.join(SOURCES)}")
            who = raw.get("who", "person")
            seconds = raw.get("seconds")
            if not isinstance(who, str) or (seconds is not None and not isinstance(seconds, int | float)):
                raise PrimerError(f"{where}: 'who' must be text and 'seconds' a number")
            segs = []
            for side in ("better", "worse"):
                seg = _parse_segment(ws, raw.get(side), f"{where}: {side}")
                k = (seg.seed, seg.prefix.tobytes(), seg.actions.tobytes())
                if verify and k not in replayed:
                    _verify(ws, seg, f"{where}: {side}")
                    replayed[k] = None
                segs.append(seg)
            rows.append((source, who, seconds, segs[0], segs[1]))
    if not rows:
        raise PrimerError(f"{path}: no comparisons in the file")
    return store_comparisons(ws, [(b, w, src, who, sec) for src, who, sec, b, w in rows], "import")


def store_comparisons(
    ws: Workspace, rows: list[tuple[Segment, Segment, str, str, float | None]], kind: str
) -> int:
    """Store (better, worse, source, who, seconds) rows: their segments in one new file named
    after `kind`, then every row in one transaction. Returns how many."""
    if not rows:
        return 0
    rel = f"segments/{kind}-{uuid.uuid4().hex}.npz"
    arrays: dict[str, np.ndarray] = {}
    for i, (better, worse, *_) in enumerate(rows):
        arrays |= segment_arrays(f"c{i}b_", better) | segment_arrays(f"c{i}w_", worse)
    write_npz_atomic(ws.path(rel), arrays)
    with ws.transaction() as db:
        for i, (better, worse, source, who, seconds) in enumerate(rows):
            b = insert_segment(db, better, rel, f"c{i}b_")
            w = insert_segment(db, worse, rel, f"c{i}w_")
            insert_comparison(db, b, w, source, who, seconds)
    return len(rows)


def _parse_segment(ws: Workspace, raw: Any, where: str) -> Segment:
    if not isinstance(raw, dict):
        raise PrimerError(f"{where}: expected a segment object")
    if raw.get("env_id") != ws.env_id:
        raise PrimerError(f"{where}: env {raw.get('env_id')!r} is not this workspace's {ws.env_id!r}")
    try:
        seed = int(raw["seed"])
        prefix = np.asarray(raw["prefix"], dtype=np.int64).reshape(-1)
        actions = np.asarray(raw["actions"], dtype=np.int64).reshape(-1)
        obs = np.asarray(raw["observations"], dtype=np.float32)
        rewards = np.asarray(raw["rewards"], dtype=np.float64).reshape(-1)
    except (KeyError, TypeError, ValueError) as exc:
        raise PrimerError(f"{where}: missing or malformed field ({exc})") from None
    if obs.ndim != 2 or len(obs) != len(actions) + 1:
        raise PrimerError(f"{where}: observations must be one row more than actions")
    if len(rewards) != len(actions) or len(actions) == 0:
        raise PrimerError(f"{where}: rewards must match actions, and a segment needs at least one step")
    return Segment(
        env_id=ws.env_id,
        seed=seed,
        prefix=prefix,
        actions=actions,
        observations=obs,
        rewards=rewards,
        terminated=bool(raw.get("terminated", False)),
        truncated=bool(raw.get("truncated", False)),
        label=str(raw.get("label", "imported")),
        rng_seed=raw.get("rng_seed"),
    )


def _verify(ws: Workspace, seg: Segment, where: str) -> None:
    from core.envs import make_env

    env = make_env(ws.env_id, ws.env_kwargs)
    try:
        obs, _ = env.reset(seed=seg.seed)
        for a in seg.prefix:
            obs, *_ = env.step(env_action(a))
        if not np.array_equal(np.asarray(obs, dtype=np.float32), seg.observations[0]):
            raise PrimerError(f"{where}: the start state does not replay from its seed and prefix")
        for t, a in enumerate(seg.actions):
            if not env.action_space.contains(int(a)):
                raise PrimerError(f"{where}: action {int(a)} at step {t} is not in {env.action_space}")
            obs, *_ = env.step(int(a))
            if not np.array_equal(np.asarray(obs, dtype=np.float32), seg.observations[t + 1]):
                raise PrimerError(f"{where}: step {t} does not replay to its stored observation")
    finally:
        env.close()
