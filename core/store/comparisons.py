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
import math
import time
import uuid
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces

from core.common.errors import PrimerError
from core.common.fileio import atomic_writer, check_output
from core.common.jsonl import count_lines, read_jsonl
from core.common.lists import comma_list
from core.common.numbers import is_finite, is_int, is_number
from core.common.text import quoted, shown
from core.envs.checked import MAX_EPISODE_STEPS
from core.envs.env import action_space_of, as_actions, as_float32, join_actions
from core.store.goals import check_text
from core.store.replay import env_action
from core.store.workspace import DB_NAME, Workspace, read_npz, typed_row, write_npz_atomic


@dataclass
class Segment:
    """Steps from a state (N, or an option's run to its end): `observations` has one more row
    than `actions` (the start)."""

    env_id: str
    seed: int
    prefix: np.ndarray
    actions: np.ndarray
    observations: np.ndarray
    rewards: np.ndarray
    terminated: bool
    truncated: bool
    label: str
    rng_seed: int | None = None
    success: bool = False
    """Whether the segment ends its episode with a success (the env kit's judgement)."""
    frames: np.ndarray | None = field(default=None, repr=False)
    at_goal: bool | None = None
    """For a preview of a primitive that ends at its goal: whether it did (False: it ran to its
    cap, or the episode ended); None for a fixed-length preview. Not stored: the primitive's rule
    recomputes it."""

    @property
    def ended(self) -> bool:
        return self.terminated or self.truncated

    @property
    def ret(self) -> float:
        return float(self.rewards.sum())

    @property
    def end_prefix(self) -> np.ndarray:
        return join_actions(self.prefix, self.actions)


SOURCES = ("demo", "judge", "rule")
HUMAN_SOURCES = ("demo", "judge")


def parse_sources(text: str, flag: str) -> tuple[str, ...]:
    """Comparison sources typed as `demo,judge`: each known, each once ("" is a mistake, not
    every source)."""
    takes = f"{flag} takes sources among {', '.join(SOURCES)}, e.g. demo,judge"
    if not text.strip():
        raise PrimerError(takes)
    chosen = comma_list(text, flag)
    if not chosen or any(s not in SOURCES for s in chosen):
        raise PrimerError(takes)
    if len(set(chosen)) < len(chosen):
        raise PrimerError(f"{flag} names each source once, not {shown(repr(text), 60)}")
    return chosen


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
    arrays = {
        f"{key}prefix": np.asarray(
            seg.prefix, dtype=np.float32 if seg.actions.dtype.kind == "f" else np.int64
        ),
        f"{key}actions": np.asarray(seg.actions),
        f"{key}observations": np.asarray(seg.observations, dtype=np.float32),
        f"{key}rewards": np.asarray(seg.rewards, dtype=np.float64),
    }
    if seg.at_goal is not None:  # an option's run: the reward model compares where it got
        arrays[f"{key}at_goal"] = np.asarray(int(seg.at_goal), dtype=np.int8)
    return arrays


def stored_at_goal(arrays: Any, name: str, where: str) -> bool | None:
    """A stored option's `at_goal` (None: not an option's segment), checked."""
    if name not in arrays:
        return None
    a = arrays[name]
    if a.shape != () or a.dtype != np.int8 or int(a) not in (0, 1):
        raise PrimerError(f"{where}: {quoted(name, 80)} must be one int8 of 0 or 1")
    return bool(int(a))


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


_FILES: dict[tuple[Path, int, int, int], dict[str, np.ndarray]] = {}
"""Segment files read lately, by path and what the file is now (inode, size, time): one written
again since (by another program, or a repair) is read again, never answered from memory."""


def load_segment(ws: Workspace, segment_id: int) -> Segment:
    rows = ws.query("SELECT * FROM segments WHERE id = ?", (segment_id,))
    if not rows:
        raise PrimerError(f"no segment {segment_id}")
    r = typed_row(rows[0], lambda row: _checked_segment_row(ws, row), f"segment {segment_id}")
    path = ws.path(r["path"])
    try:
        st = path.stat()
        key = (path, st.st_ino, st.st_size, st.st_mtime_ns)
    except OSError:  # gone: read_npz says so in its words
        key = (path, -1, -1, -1)
    arrays = _FILES.get(key)
    if arrays is None:
        arrays = read_npz(path)
        if len(_FILES) > 64:
            _FILES.clear()
        _FILES[key] = arrays
    k = r["key"]
    names = [f"{k}{part}" for part in ("prefix", "actions", "observations", "rewards")]
    missing = [n for n in names if n not in arrays]
    if missing:  # a row changed outside Primer, or the wrong file
        raise PrimerError(
            f"segment {segment_id}: {shown(r['path'], 80)} lacks {quoted(missing[0], 80)};"
            " run `primer doctor`"
        )
    prefix, actions, observations, rewards = (arrays[n] for n in names)
    try:
        at_goal = stored_at_goal(arrays, f"{k}at_goal", f"segment {segment_id}")
    except PrimerError as exc:
        raise PrimerError(f"{exc}; run `primer doctor`") from None
    n = int(r["length"])
    if not (
        len(prefix) == int(r["start_step"])
        and len(actions) == n
        and len(observations) == n + 1
        and rewards.shape == (n,)
    ):
        raise PrimerError(
            f"segment {segment_id}: its arrays in {shown(r['path'], 80)} do not match its row;"
            " run `primer doctor`"
        )
    numbers = (observations, rewards, *((prefix, actions) if prefix.dtype.kind == "f" else ()))
    if not all(np.issubdtype(a.dtype, np.number) and np.isfinite(a).all() for a in numbers):
        raise PrimerError(
            f"segment {segment_id}: its arrays in {shown(r['path'], 80)} hold NaN, infinite or"
            " non-numeric values; run `primer doctor`"
        )
    # A row pointed at other arrays of the right lengths (another option's, another file's):
    # its return, stored when it was made, is not theirs.
    total = float(np.sum(rewards))
    if not (is_finite(r["return"]) and math.isclose(float(r["return"]), total, rel_tol=1e-9, abs_tol=1e-9)):
        raise PrimerError(
            f"segment {segment_id}'s return in {DB_NAME} is {shown(repr(r['return']), 40)}, its rewards"
            f" in {shown(r['path'], 80)} sum to {total!r} (the row or the file was changed outside"
            " Primer); run `primer doctor`"
        )
    return Segment(
        env_id=r["env_id"],
        seed=int(r["seed"]),
        prefix=prefix,
        actions=actions,
        observations=observations,
        rewards=rewards,
        terminated=bool(r["terminated"]),
        truncated=bool(r["truncated"]),
        label=r["label"],
        rng_seed=r["rng_seed"],
        at_goal=at_goal,
    )


MAX_SEGMENT_STEPS = 10 * MAX_EPISODE_STEPS
"""The most steps a segment row may claim, in its prefix or its own (as an episode row)."""


def _checked_segment_row(ws: Workspace, r: Any) -> Any:
    """`r`, a segment row as Primer writes it, or a `PrimerError` naming what is not: a segment
    of another env, or a seed no reset takes, replays into something else."""
    where = f"segment {r['id']}"
    if r["env_id"] != ws.env_id:
        raise PrimerError(
            f"{where} is of {shown(r['env_id'], 80)}, not of the workspace's env {shown(ws.env_id, 80)};"
            " run `primer doctor`"
        )
    seeds_ok = 0 <= int(r["seed"]) < 2**32 and (r["rng_seed"] is None or 0 <= int(r["rng_seed"]) < 2**32)
    counts_ok = 0 <= int(r["start_step"]) <= MAX_SEGMENT_STEPS and 0 <= int(r["length"]) <= MAX_SEGMENT_STEPS
    flags_ok = r["terminated"] in (0, 1) and r["truncated"] in (0, 1)
    if not (seeds_ok and counts_ok and flags_ok):
        raise PrimerError(
            f"{where}: its seed, steps or end flags in primer.sqlite are not what Primer writes;"
            " run `primer doctor`"
        )
    return r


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
    } | ({} if seg.at_goal is None else {"at_goal": seg.at_goal})


def export_comparisons(
    ws: Workspace, out: Path | str, sources: tuple[str, ...] | None = None, force: bool = False
) -> tuple[int, int]:
    """One JSON object per line: source, who, seconds, and both whole segments; the lines
    written and the pairs left out. A pair of one segment twice (two menu items that took the
    same steps, stored before demonstrations left them out) teaches nothing and is left out: an
    import refuses it."""
    out = check_output(out, force, ws.root)
    comps = list_comparisons(ws, sources)
    written = left_out = 0
    with atomic_writer(out) as fh:
        for c in comps:
            better, worse = load_segment(ws, c.better), load_segment(ws, c.worse)
            if _key(better) == _key(worse):
                left_out += 1
                continue
            row = {
                "source": c.source,
                "who": c.who,
                "seconds": c.seconds,
                "better": _segment_json(better),
                "worse": _segment_json(worse),
            }
            fh.write((json.dumps(row) + "\n").encode())
            written += 1
        if not written:  # an import refuses an empty file: it is not written (nor replaced)
            which = f" from {', '.join(sources)}" if sources else ""
            kept = f" ({left_out:,} of one segment twice, which teach nothing)" if left_out else ""
            raise PrimerError(f"no comparisons{which} to export{kept}: nothing was written")
    return written, left_out


def import_comparisons(ws: Workspace, path: Path, verify: bool = True, notes: list[str] | None = None) -> int:
    """Read a JSONL file of comparisons; every line is checked (and, with `verify`, every
    field of each segment must be what a replay from its seed and prefix gives, bit for
    bit: observations, rewards, and how it ended) before any is stored. `notes` gets what the
    person should know of what was stored (comparisons that say the opposite of one held)."""
    path = Path(path)
    too_many = PrimerError(f"{path}: more than {MAX_IMPORTED:,} comparisons in one file; split it")
    if verify and count_lines(path, MAX_IMPORTED + 1) > MAX_IMPORTED:  # before minutes of replays
        raise too_many
    rows: list[tuple[str, str, float | None, Segment, Segment]] = []
    replays: dict[tuple[int, bytes, bytes], Segment] = {}
    for lineno, raw in read_jsonl(path, bad="not JSON"):
        where = f"{path}:{lineno}"
        if len(rows) == MAX_IMPORTED:  # the file grew since it was counted
            raise too_many
        if not isinstance(raw, dict):
            raise PrimerError(f"{where}: expected an object")
        if extra := sorted(set(raw) - LINE_KEYS):
            raise PrimerError(
                f"{where}: unknown field {quoted(extra[0], 40)} (a line has {', '.join(sorted(LINE_KEYS))})"
            )
        source = raw.get("source")
        if source not in SOURCES:
            raise PrimerError(f"{where}: source must be one of {', '.join(SOURCES)}")
        who, seconds = raw.get("who", "person"), raw.get("seconds")
        if not isinstance(who, str) or not who:
            raise PrimerError(f"{where}: 'who' must be non-empty text")
        try:
            check_text(who, "'who'", 200)
        except PrimerError as exc:
            raise PrimerError(f"{where}: {exc}") from None
        if seconds is not None and (
            isinstance(seconds, bool)
            or not isinstance(seconds, int | float)
            or not math.isfinite(seconds)
            or not 0 <= seconds <= MAX_SECONDS
        ):
            raise PrimerError(f"{where}: 'seconds' must be a number from 0 to {MAX_SECONDS} (or null)")
        segs = []
        for side in ("better", "worse"):
            seg = _parse_segment(ws, raw.get(side), f"{where}: {side}")
            if verify:
                k = (seg.seed, seg.prefix.tobytes(), seg.actions.tobytes())
                if k not in replays:
                    replays[k] = _replay(ws, seg, f"{where}: {side}")
                _same(seg, replays[k], f"{where}: {side}")
            segs.append(seg)
        if _key(segs[0]) == _key(segs[1]):
            raise PrimerError(f"{where}: better and worse are the same segment, which teaches nothing")
        rows.append((source, who, None if seconds is None else float(seconds), segs[0], segs[1]))
    if not rows:
        raise PrimerError(f"{path}: no comparisons in the file")
    # A comparison already stored (the file imported twice, or a line twice) is not counted again:
    # it would weigh that one judgement double in every reward model.
    # The same pair saying otherwise of how an option's run ended is not the same judgement: which
    # one is right cannot be told from the file, so it is refused, not silently dropped.
    seen: dict[tuple[str, tuple[Any, ...], tuple[Any, ...]], tuple[bool | None, bool | None]] = {}
    new = []
    opposed = differ = 0
    for n, (src, who, sec, b, w) in enumerate(rows, 1):
        pair, ends = (src, _key(b), _key(w)), (b.at_goal, w.at_goal)
        stored = None if pair in seen else _stored_pair(ws, src, b, w)  # read once, for both uses
        held = seen.get(pair) or (None if stored is None else (stored[0].at_goal, stored[1].at_goal))
        if held is not None and held != ends:
            raise PrimerError(
                f"{path}: comparison {n:,} is one the {'file' if pair in seen else 'workspace'} holds"
                f" already with another end of an option's run (at_goal {held}, here {ends})"
            )
        if stored is not None:
            # Segments are told apart by their seed and actions; what a replay of them gives is
            # one thing, so a stored copy that holds another was stored unchecked, or changed.
            differ += not (_same_data(stored[0], b) and _same_data(stored[1], w))
        if held is None:
            new.append((b, w, src, who, sec))
            # The opposite judgement held too is kept (a person may change their mind, and the
            # reward model reads answers as noisy), but said: it may be a file's mistake.
            if (src, _key(w), _key(b)) in seen or _stored(ws, src, w, b) is not None:
                opposed += 1
        seen[pair] = ends
    if opposed and notes is not None:
        notes.append(
            f"{opposed:,} of the comparisons imported say the opposite of one the file or the workspace"
            " holds (the same two segments, the other way round); both are kept, and the reward"
            " model reads them as answers that disagree"
        )
    if differ and notes is not None:
        notes.append(
            f"{differ:,} of the comparisons the workspace holds already (the same segments, by their"
            " seeds and actions) hold other states, rewards or ends there than in this file, so the"
            " file's were not imported: `primer doctor` replays the stored ones"
        )
    # Checked again inside the write: two imports of one file at once each found none stored.
    return store_comparisons(ws, new, "import", unique=True)


MAX_IMPORTED = 100_000
"""Comparisons one file may hold: each is checked, and held, before any is stored (a person
makes some hundreds in an hour)."""
LINE_KEYS = frozenset({"source", "who", "seconds", "better", "worse"})
"""The fields of a line of a comparisons file (what `export` writes)."""


def _key(seg: Segment) -> tuple[Any, ...]:
    return (seg.env_id, seg.seed, seg.prefix.tobytes(), seg.actions.tobytes())


def _stored(
    ws: Workspace, source: str, better: Segment, worse: Segment
) -> tuple[bool | None, bool | None] | None:
    """How the workspace holds this comparison from this source (its segments' `at_goal`), or
    None where it does not."""
    held = _stored_pair(ws, source, better, worse)
    return None if held is None else (held[0].at_goal, held[1].at_goal)


def _same_data(a: Segment, b: Segment) -> bool:
    """Whether two segments of the same actions hold the same states, rewards and end."""
    return (
        np.array_equal(a.observations, b.observations)
        and np.array_equal(a.rewards, b.rewards)
        and (a.terminated, a.truncated) == (b.terminated, b.truncated)
    )


def _stored_pair(
    ws: Workspace, source: str, better: Segment, worse: Segment
) -> tuple[Segment, Segment] | None:
    """The stored segments of this comparison from this source, or None where it is not held."""
    rows = ws.query(
        "SELECT b.id AS b, w.id AS w FROM comparisons c JOIN segments b ON b.id = c.better_id"
        " JOIN segments w ON w.id = c.worse_id WHERE c.source = ? AND b.seed = ? AND b.start_step = ?"
        " AND b.length = ? AND w.seed = ? AND w.start_step = ? AND w.length = ?",
        (
            source,
            better.seed,
            len(better.prefix),
            len(better.actions),
            worse.seed,
            len(worse.prefix),
            len(worse.actions),
        ),
    )
    for r in rows:
        b, w = load_segment(ws, int(r["b"])), load_segment(ws, int(r["w"]))
        if _key(b) == _key(better) and _key(w) == _key(worse):
            return b, w
    return None


def store_comparisons(
    ws: Workspace,
    rows: list[tuple[Segment, Segment, str, str, float | None]],
    kind: str,
    unique: bool = False,
) -> int:
    """Store (better, worse, source, who, seconds) rows: their segments in one new file named
    after `kind`, then every row in one transaction. With `unique`, a row the workspace holds
    already from the same source is left out, checked in that transaction (so two writers at
    once store it once). Returns how many were stored."""
    return len(store_comparison_rows(ws, rows, kind, unique))


def store_comparison_rows(
    ws: Workspace,
    rows: list[tuple[Segment, Segment, str, str, float | None]],
    kind: str,
    unique: bool = False,
) -> list[int]:
    """`store_comparisons`, returning the new comparisons' ids."""
    if not rows:
        return []
    rel = f"segments/{kind}-{uuid.uuid4().hex}.npz"
    arrays: dict[str, np.ndarray] = {}
    for i, (better, worse, *_) in enumerate(rows):
        arrays |= segment_arrays(f"c{i}b_", better) | segment_arrays(f"c{i}w_", worse)
    write_npz_atomic(ws.path(rel), arrays)
    ids = []
    with ws.removed_on_failure(rel), ws.transaction() as db:
        for i, (better, worse, source, who, seconds) in enumerate(rows):
            if unique and _stored(ws, source, better, worse):  # this connection: inside the write
                continue
            b = insert_segment(db, better, rel, f"c{i}b_")
            w = insert_segment(db, worse, rel, f"c{i}w_")
            ids.append(insert_comparison(db, b, w, source, who, seconds))
    if not ids:  # every row was stored meanwhile by another writer: the file is no row's
        ws.path(rel).unlink(missing_ok=True)
    return ids


MAX_SECONDS = 86400.0
MAX_STEPS = 100_000


SEGMENT_FIELDS = {
    "env_id",
    "seed",
    "prefix",
    "actions",
    "observations",
    "rewards",
    "terminated",
    "truncated",
    "label",
    "rng_seed",
    "at_goal",
}
"""What `_segment_json` writes: a segment with any other field is not one Primer exported."""


def _parse_segment(ws: Workspace, raw: Any, where: str) -> Segment:
    if not isinstance(raw, dict):
        raise PrimerError(f"{where}: expected a segment object")
    unknown = set(raw) - SEGMENT_FIELDS
    if unknown:
        raise PrimerError(f"{where}: unknown field {quoted(sorted(unknown)[0], 40)} in a segment")
    if raw.get("env_id") != ws.env_id:
        raise PrimerError(f"{where}: env {raw.get('env_id')!r} is not this workspace's {ws.env_id!r}")
    seed, rng_seed = raw.get("seed"), raw.get("rng_seed")
    if not is_int(seed) or not 0 <= seed < 2**32:
        raise PrimerError(f"{where}: 'seed' must be an integer from 0 to 2**32-1")
    if rng_seed is not None and (not is_int(rng_seed) or not 0 <= rng_seed < 2**63):
        raise PrimerError(f"{where}: 'rng_seed' must be an integer from 0 to 2**63-1, or null")
    for key in ("terminated", "truncated"):
        if not isinstance(raw.get(key, False), bool):
            raise PrimerError(f"{where}: {key!r} must be true or false")
    at_goal = raw.get("at_goal")
    if at_goal is not None and not isinstance(at_goal, bool):
        raise PrimerError(f"{where}: 'at_goal' must be true, false or absent (an option's segment)")
    label = raw.get("label", "imported")
    try:
        check_text(label, "'label'", 200)
        space = action_space_of(ws.env_id, ws.env_kwargs)
        prefix = _actions(raw.get("prefix"), "prefix", space)
        actions = _actions(raw.get("actions"), "actions", space)
        for key in ("observations", "rewards"):
            if key not in raw:
                raise PrimerError(f"the segment has no {key!r}")
        obs = as_float32(raw["observations"], "observations")
        listed = raw["rewards"]
        if not isinstance(listed, list) or not all(is_number(r) for r in listed):
            raise PrimerError("'rewards' must be a list of numbers, one a step")
        rewards = np.asarray(listed, dtype=np.float64)
    except PrimerError as exc:
        raise PrimerError(f"{where}: {exc}") from None
    except (KeyError, TypeError, ValueError) as exc:
        raise PrimerError(f"{where}: missing or malformed field ({exc})") from None
    if len(prefix) + len(actions) > MAX_STEPS:
        raise PrimerError(f"{where}: longer than {MAX_STEPS} steps")
    if obs.ndim != 2 or len(obs) != len(actions) + 1:
        raise PrimerError(f"{where}: observations must be one row more than actions")
    if len(rewards) != len(actions) or len(actions) == 0:
        raise PrimerError(f"{where}: rewards must match actions, and a segment needs at least one step")
    if not (np.isfinite(obs).all() and np.isfinite(rewards).all()):
        raise PrimerError(f"{where}: observations and rewards must be finite numbers")
    return Segment(
        env_id=ws.env_id,
        seed=int(seed),
        prefix=prefix,
        actions=actions,
        observations=obs,
        rewards=rewards,
        terminated=bool(raw.get("terminated", False)),
        truncated=bool(raw.get("truncated", False)),
        label=label,
        rng_seed=None if rng_seed is None else int(rng_seed),
        at_goal=at_goal,
    )


def _actions(raw: Any, key: str, space: Any) -> np.ndarray:
    """A JSON list of actions: integers for a discrete env, rows of finite numbers of the
    action space's shape for a continuous one (the values are checked on replay)."""
    if not isinstance(space, spaces.Discrete):
        if not isinstance(raw, list):
            raise PrimerError(f"{key!r} must be a list of actions")
        try:
            arr = np.asarray(raw, dtype=np.float64)
        except (TypeError, ValueError):
            raise PrimerError(f"{key!r} must be a list of actions of shape {space.shape}") from None
        if len(raw) == 0:  # no actions (a segment from the episode's start): np.asarray gives (0,)
            arr = np.zeros((0, *space.shape), dtype=np.float64)
        if arr.shape[1:] != space.shape or not np.isfinite(arr).all():
            raise PrimerError(f"{key!r} must be a list of finite actions of shape {space.shape}")
        return as_actions(arr, space)
    if not isinstance(raw, list) or not all(is_int(a) and -(2**62) < a < 2**62 for a in raw):
        raise PrimerError(f"{key!r} must be a list of integer actions")
    lo, hi = int(space.start), int(space.start + space.n)
    for t, a in enumerate(raw):  # checked with or without a replay: the file says it alone
        if not lo <= a < hi:
            raise PrimerError(f"{key!r}: action {a} at step {t} is not in {space}")
    return np.asarray(raw, dtype=np.int64).reshape(-1)


def _allowed(space: Any, a: np.ndarray) -> bool:
    return bool(space.contains(env_action(np.asarray(a, dtype=space.dtype))))


def _replay(ws: Workspace, seg: Segment, where: str) -> Segment:
    """What the env gives for `seg`'s seed, prefix and actions."""
    from core.envs.env import make_env

    env = make_env(ws.env_id, ws.env_kwargs)
    try:
        obs, _ = env.reset(seed=seg.seed)
        for t, a in enumerate(seg.prefix):
            if not _allowed(env.action_space, a):
                raise PrimerError(f"{where}: prefix action {a} at step {t} is not in {env.action_space}")
            obs, _, term, trunc, _ = env.step(env_action(a))
            if term or trunc:
                raise PrimerError(f"{where}: the episode ends at step {t} of the prefix")
        observations, rewards = [np.asarray(obs, dtype=np.float32)], []
        term = trunc = False
        for t, a in enumerate(seg.actions):
            if term or trunc:
                raise PrimerError(f"{where}: the episode ends before step {t} of the segment")
            if not _allowed(env.action_space, a):
                raise PrimerError(f"{where}: action {a} at step {t} is not in {env.action_space}")
            obs, r, term, trunc, _ = env.step(env_action(a))
            observations.append(np.asarray(obs, dtype=np.float32))
            rewards.append(float(r))
    finally:
        env.close()
    return replace(
        seg,
        observations=np.asarray(observations, dtype=np.float32),
        rewards=np.asarray(rewards, dtype=np.float64),
        terminated=bool(term),
        truncated=bool(trunc),
    )


def replay_problem(ws: Workspace, seg: Segment, where: str) -> str | None:
    """How stored `seg` differs from what the env gives for its seed, prefix and actions (every
    field, as an import is checked), or None if it is exactly that."""
    try:
        _same(seg, _replay(ws, seg, where), where)
    except PrimerError as exc:
        return str(exc)
    return None


def _same(seg: Segment, replayed: Segment, where: str) -> None:
    """Every field of `seg` equals the replay's."""
    if not np.array_equal(seg.observations[0], replayed.observations[0]):
        raise PrimerError(f"{where}: the start state does not replay from its seed and prefix")
    for t in range(len(seg.actions)):
        if not np.array_equal(seg.observations[t + 1], replayed.observations[t + 1]):
            raise PrimerError(f"{where}: step {t} does not replay to its stored observation")
    if not np.array_equal(seg.rewards, replayed.rewards):
        t = int(np.flatnonzero(seg.rewards != replayed.rewards)[0])
        raise PrimerError(f"{where}: the reward at step {t} is not what the replay gives")
    if (seg.terminated, seg.truncated) != (replayed.terminated, replayed.truncated):
        raise PrimerError(
            f"{where}: terminated={seg.terminated}, truncated={seg.truncated}, but the replay gives "
            f"terminated={replayed.terminated}, truncated={replayed.truncated}"
        )
