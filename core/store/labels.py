"""Frame labels: positive or negative examples of a goal, one per (goal, episode, step).

Setting a label replaces any earlier one for that frame. Every label records its
source ("person", or the preset that produced it) so human effort can be
counted. Imports are validated in full before anything is written.
"""

import json
import time
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from core.common.errors import PrimerError
from core.common.fileio import atomic_writer, check_output
from core.common.jsonl import read_jsonl
from core.common.numbers import whole_number
from core.common.text import quoted, shown
from core.store.episodes import Rollout, get_episode, list_episodes, load_rollout
from core.store.goals import Goal, check_text, get_goal, labelable_steps
from core.store.workspace import MAX_TIME, Workspace, checked_rows, typed_row

PERSON = "person"


@dataclass(frozen=True)
class Label:
    goal: str
    episode: int
    step: int
    positive: bool
    source: str
    created_at: float

    def to_json(self) -> dict[str, Any]:
        return {
            "goal": self.goal,
            "episode": self.episode,
            "step": self.step,
            "positive": self.positive,
            "source": self.source,
            "created_at": self.created_at,
        }


# What a frame held before a change (positive, source, when it was written); None means
# "unlabelled". Undo puts these back as they were, so undoing several changes in turn works.
Previous = dict[int, tuple[bool, str, float] | None]


@dataclass(frozen=True)
class Change:
    """What `set_labels` did: what the frames held before, and what it wrote there (None:
    removed), by which source and when; `restore_labels` undoes it where it still stands."""

    before: Previous
    positive: bool | None
    source: str
    at: float
    episode_uid: str = ""
    """The episode labelled: undo puts nothing back on another episode recorded under its id."""


def parse_steps(text: str, what: str = "step") -> tuple[int, int]:
    """`N` or `FIRST:LAST` (inclusive) into a (first, last) pair; `what` the range is of
    (steps, or episode ids) names it in the message."""
    try:
        if ":" in text:
            a, b = text.split(":", 1)
            start, end = whole_number(a), whole_number(b)
        else:
            start = end = whole_number(text)
    except ValueError:
        raise PrimerError(
            f"{what}s must be one {what} or FIRST:LAST, in whole numbers, not {text[:40]!r}"
        ) from None
    if start < 0 or end < start or end >= 2**31:
        raise PrimerError(f"bad {what} range {text[:40]!r}: need 0 <= FIRST <= LAST < 2**31")
    return start, end


def _check_steps(ws: Workspace, goal: Goal, episode: int, steps: Sequence[int]) -> None:
    info = get_episode(ws, episode)
    if info.is_evaluation:
        raise PrimerError(
            f"episode {episode} is an evaluation episode (seed {info.seed}); nothing is labelled on it"
        )
    ok = labelable_steps(goal, info.length)
    bad = [s for s in steps if s not in ok]
    if bad:
        what = "actions" if goal.features == "obs+action" else "frames"
        raise PrimerError(
            f"episode {episode} has {what} at steps {ok.start}..{ok.stop - 1}; "
            f"step {bad[0]} cannot be labelled for {goal.name!r}"
        )


def _held(db: Any, goal_id: int, episode: int, step: int) -> tuple[bool, str, float] | None:
    """What a frame's label row holds (positive, source, when written); None: no label."""
    row = db.execute(
        "SELECT positive, source, created_at FROM labels WHERE goal_id=? AND episode_id=? AND step=?",
        (goal_id, episode, step),
    ).fetchone()
    return None if row is None else (bool(row["positive"]), row["source"], row["created_at"])


def _put(db: Any, goal_id: int, episode: int, step: int, held: tuple[bool, str, float] | None) -> None:
    """Make a frame's label row hold `held` (None: no label)."""
    if held is None:
        db.execute("DELETE FROM labels WHERE goal_id=? AND episode_id=? AND step=?", (goal_id, episode, step))
    else:
        db.execute(
            "INSERT OR REPLACE INTO labels VALUES (?,?,?,?,?,?)",
            (goal_id, episode, step, int(held[0]), held[1], held[2]),
        )


def set_labels(
    ws: Workspace,
    goal_name: str,
    episode: int,
    steps: Sequence[int],
    positive: bool | None,
    source: str = PERSON,
    uid: str | None = None,
) -> Change:
    """Label (or with `positive=None`, unlabel) frames; returns what they held before. With
    `uid`, only if episode `episode` is still the one of that uid (the one a screen shows)."""
    goal = get_goal(ws, goal_name)
    _check_steps(ws, goal, episode, steps)
    now = time.time()
    wrote = None if positive is None else (positive, source, now)
    prev: Previous = {}
    with ws.transaction() as db:
        held = _check_uid(db, episode, uid)
        for step in steps:
            prev[step] = _held(db, goal.id, episode, step)
            _put(db, goal.id, episode, step, wrote)
    return Change(prev, positive, source, now, held)


def _check_uid(db: Any, episode: int, uid: str | None, seen: str = "shown", outcome: str = "labelled") -> str:
    """The uid of episode `episode`, which must be `uid` when given: an episode removed by
    another program frees its id, and the next one recorded takes it (a label or an undo meant
    for the one shown would land on frames nobody saw)."""
    row = db.execute("SELECT uid FROM episodes WHERE id=?", (episode,)).fetchone()
    held = "" if row is None else str(row["uid"])
    if uid is not None and held != uid:
        raise PrimerError(
            f"episode {episode} is no longer the episode {seen}: another program removed it"
            + (" and recorded another under its id" if held else "")
            + f"; nothing is {outcome}"
        )
    return held


def restore_labels(ws: Workspace, goal_name: str, episode: int, change: Change) -> Previous:
    """Put frames back to what they held before `change` (undo), where they still hold what it
    wrote: a frame another labeller (`primer label` in another shell) has labelled since keeps
    that label. Returns what the frames put back now hold again; the rest were left."""
    goal = get_goal(ws, goal_name)
    wrote = None if change.positive is None else (change.positive, change.source, change.at)
    restored: Previous = {}
    with ws.transaction() as db:
        _check_uid(db, episode, change.episode_uid or None, "labelled", "undone")
        for step, old in change.before.items():
            if _held(db, goal.id, episode, step) != wrote:
                continue  # changed since: another labeller's, not this change's to undo
            restored[step] = old
            _put(db, goal.id, episode, step, old)
    return restored


SOUND_LABEL = (
    "typeof(l.positive) = 'integer' AND l.positive IN (0, 1) AND typeof(l.step) = 'integer'"
    " AND l.step BETWEEN 0 AND e.length AND e.env_id = ?"
)
"""A label row as Primer writes it, joined to its episode `e` (the parameter: the workspace's
env): the rows every count counts; `list_labels` names the others."""


def list_labels(
    ws: Workspace, goal_name: str, episode: int | None = None, problems: list[str] | None = None
) -> list[Label]:
    """The goal's labels (of one episode), in order. A row Primer could not have written
    (changed outside it) is an error, or with `problems` left out and said there."""
    goal = get_goal(ws, goal_name)
    # With its episode: a step past the end, or an episode gone or of another env, is no label.
    sql = (
        "SELECT l.*, e.length, e.env_id AS episode_env FROM labels l LEFT JOIN episodes e"
        " ON e.id = l.episode_id WHERE l.goal_id = ?"
    )
    params: tuple[Any, ...] = (goal.id,)
    if episode is not None:
        sql += " AND l.episode_id = ?"
        params += (episode,)
    rows = ws.query(sql + " ORDER BY l.episode_id, l.step", params)
    read = partial(_label_of, goal.name, ws.env_id)
    return checked_rows(rows, lambda r: typed_row(r, read, partial(_label_what, goal.name, r)), problems)


def _label_what(goal: str, row: Any) -> str:
    episode, step = shown(str(row["episode_id"]), 20), shown(str(row["step"]), 20)
    return f"a label of goal {quoted(goal, 80)} (episode {episode}, step {step})"


def _label_of(goal: str, env_id: str, r: Any) -> Label:
    if not all(isinstance(r[c], int) for c in ("episode_id", "step", "positive")) or r["positive"] not in (
        0,
        1,
    ):
        raise ValueError("not a label Primer wrote")  # said by `typed_row`
    if r["length"] is None or r["episode_env"] != env_id:
        gone = "is not in primer.sqlite" if r["length"] is None else "is of another env"
        raise PrimerError(f"{_label_what(goal, r)}: its episode {gone}; run `primer doctor`")
    if not isinstance(r["length"], int) or r["length"] < 0:  # the episode's row, not the label's
        raise PrimerError(
            f"{_label_what(goal, r)}: its episode's row is damaged (its length is not one Primer"
            " wrote), not the label; run `primer doctor`"
        )
    if not 0 <= r["step"] <= r["length"]:
        raise PrimerError(
            f"{_label_what(goal, r)}: the step is outside its episode (steps 0..{r['length']}): this"
            " label's row or its episode's was changed outside Primer; run `primer doctor`"
        )
    return Label(
        goal, r["episode_id"], r["step"], bool(r["positive"]), str(r["source"]), float(r["created_at"])
    )


def unlabelled_steps(
    ws: Workspace, goal: Goal, episodes: Iterable[int] | None = None
) -> Iterator[tuple[int, Rollout, np.ndarray]]:
    """Per episode (of `episodes`, default all): its id, arrays, and labelable steps with no label yet."""
    labelled: dict[int, set[int]] = {}
    for r in ws.query("SELECT episode_id, step FROM labels WHERE goal_id = ?", (goal.id,)):
        labelled.setdefault(int(r["episode_id"]), set()).add(int(r["step"]))
    allowed = None if episodes is None else set(episodes)
    for info in list_episodes(ws):
        if info.is_evaluation or (allowed is not None and info.id not in allowed):
            continue
        done = labelled.get(info.id, set())
        steps = np.array([s for s in labelable_steps(goal, info.length) if s not in done], dtype=np.int64)
        if len(steps):
            yield info.id, load_rollout(ws, info.id), steps


def label_counts(ws: Workspace, goal_name: str) -> dict[str, int]:
    """The goal's sound labels by kind, and `damaged`: rows left out of every count."""
    goal = get_goal(ws, goal_name)
    row = ws.query(
        "SELECT COUNT(*) FILTER (WHERE l.positive = 1) AS pos, COUNT(*) AS n FROM labels l"
        f" JOIN episodes e ON e.id = l.episode_id WHERE l.goal_id = ? AND {SOUND_LABEL}",
        (goal.id, ws.env_id),
    )[0]
    every = ws.query("SELECT COUNT(*) AS n FROM labels WHERE goal_id = ?", (goal.id,))[0]["n"]
    return {
        "positive": int(row["pos"]),
        "negative": int(row["n"]) - int(row["pos"]),
        "total": int(row["n"]),
        "damaged": int(every) - int(row["n"]),
    }


def left_out_labels(goal: str, count: int) -> str:
    """What a command says of the goal's `count` damaged label rows (`label_counts`)."""
    return (
        f"goal {quoted(goal, 80)}: {count} label rows in primer.sqlite are not what Primer writes and"
        f" count nowhere; `primer labels {shown(goal, 80)}` names them"
    )


def export_labels(ws: Workspace, goal_name: str, out: Path | str, force: bool = False) -> int:
    """Write a goal's labels as JSONL. Each line names its episode's env and uid as well as its
    id, so an import into another workspace, or after episodes changed, cannot attach a label
    to a different episode that happens to have the same id."""
    labels = list_labels(ws, goal_name)
    uids = {int(r["id"]): str(r["uid"]) for r in ws.query("SELECT id, uid FROM episodes")}
    out = check_output(out, force, ws.root)
    if not labels:  # an import refuses an empty file: it is not written (nor replaced)
        raise PrimerError(f"goal {goal_name!r} has no labels to export: nothing was written")
    with atomic_writer(out) as fh:
        for lab in labels:
            row = {**lab.to_json(), "env_id": ws.env_id, "episode_uid": uids[lab.episode]}
            fh.write((json.dumps(row) + "\n").encode())
    return len(labels)


MAX_IMPORTED = 1_000_000
"""Labels one file may hold: far more than people give, and a bound on what an import holds."""
MAX_LABEL_LINE = 64 * 2**10
"""Bytes of one label's line: an exported one takes about 200."""


def import_labels(ws: Workspace, path: Path) -> int:
    """Apply a JSONL label file all or nothing; errors name the line, and the first bad line is
    said without reading on. A label the workspace already has is kept as it is (the same one
    in the file is skipped, the other way refused). Returns how many labels were added."""
    path = Path(path)
    goals: dict[str, Goal] = {}
    lengths: dict[int, int] = {}
    uids: dict[int, str] = {}
    first: dict[tuple[int, int, int], tuple[int, bool]] = {}
    rows: list[tuple[int, Goal, int, int, bool, str, float]] = []
    for lineno, raw in read_jsonl(path, max_line=MAX_LABEL_LINE):
        if len(rows) == MAX_IMPORTED:
            raise PrimerError(f"{path}: more than {MAX_IMPORTED:,} labels in one file; split it")
        row = _check_row(raw, f"{path}:{lineno}")
        try:
            goal = goals.get(row["goal"]) or get_goal(ws, row["goal"])
            goals[goal.name] = goal
            if row["episode"] not in lengths:
                info = get_episode(ws, row["episode"])
                lengths[info.id], uids[info.id] = info.length, info.uid
        except PrimerError as exc:
            raise PrimerError(f"{path}:{lineno}: {exc}") from None
        _check_identity(ws, row, uids[row["episode"]], f"{path}:{lineno}")
        if row["step"] not in labelable_steps(goal, lengths[row["episode"]]):
            raise PrimerError(
                f"{path}:{lineno}: step {row['step']} is outside episode {row['episode']} "
                f"for goal {goal.name!r}"
            )
        key = (goal.id, row["episode"], row["step"])
        if key in first and first[key][1] != row["positive"]:
            raise PrimerError(
                f"{path}:{lineno}: goal {goal.name!r}, episode {row['episode']}, step {row['step']} is "
                f"labelled again, the other way (line {first[key][0]}); keep one of the two lines"
            )
        first.setdefault(key, (lineno, row["positive"]))
        rows.append(
            (lineno, goal, row["episode"], row["step"], row["positive"], row["source"], row["created_at"])
        )
    if not rows:
        raise PrimerError(f"{path}: no labels in the file")
    added = 0
    with ws.transaction() as db:
        for lineno, goal, episode, step, positive, source, created_at in rows:
            stored = db.execute(
                "SELECT positive FROM labels WHERE goal_id = ? AND episode_id = ? AND step = ?",
                (goal.id, episode, step),
            ).fetchone()
            if stored is not None:  # a label already saved is never changed by a file
                if bool(stored[0]) != positive:
                    raise PrimerError(
                        f"{path}:{lineno}: goal {goal.name!r}, episode {episode}, step {step} is"
                        " labelled the other way in the workspace; nothing was imported"
                        " (`primer unlabel` it first to take the file's)"
                    )
                continue
            added += 1
            db.execute(
                "INSERT INTO labels VALUES (?,?,?,?,?,?)",
                (goal.id, episode, step, int(positive), source, created_at),
            )
    return added


def _check_identity(ws: Workspace, row: dict[str, Any], uid: str, where: str) -> None:
    """A label exported with its episode's env and uid is of that episode only."""
    if row["env_id"] is not None and row["env_id"] != ws.env_id:
        raise PrimerError(
            f"{where}: the label is of env {row['env_id']!r}, not this workspace's {ws.env_id!r}"
        )
    if row["episode_uid"] is not None and row["episode_uid"] != uid:
        raise PrimerError(
            f"{where}: episode {row['episode']} here is not the episode the label was"
            f" given on (uid {row['episode_uid']}); nothing was imported"
        )


def _check_row(row: Any, where: str) -> dict[str, Any]:
    if not isinstance(row, dict):
        raise PrimerError(f"{where}: expected a JSON object")
    spec = {"goal": str, "episode": int, "step": int, "positive": bool}
    for key, typ in spec.items():
        if key not in row:
            raise PrimerError(f"{where}: missing field {key!r}")
        val = row[key]
        if typ is int and (isinstance(val, bool) or not isinstance(val, int)):
            raise PrimerError(f"{where}: {key!r} must be an integer, not {val!r}")
        if not isinstance(val, typ):
            raise PrimerError(f"{where}: {key!r} must be {typ.__name__}, not {val!r}")
        if isinstance(val, int) and not 0 <= val < 2**62:
            raise PrimerError(f"{where}: {key!r} is out of range: {val}")
    source = row.get("source", PERSON)
    if not isinstance(source, str) or not source:
        raise PrimerError(f"{where}: 'source' must be a non-empty string")
    try:
        check_text(source, "'source'", 200)
    except PrimerError as exc:
        raise PrimerError(f"{where}: {exc}") from None
    created = row.get("created_at", time.time())
    if isinstance(created, bool) or not isinstance(created, int | float) or not 0 <= created <= MAX_TIME:
        raise PrimerError(f"{where}: 'created_at' must be a time in seconds since 1970 (0 to 1e11)")
    # Written by `labels export`; a hand-written file may leave them out.
    identity = {k: row.get(k) for k in ("env_id", "episode_uid")}
    for key, val in identity.items():
        if val is not None and (not isinstance(val, str) or not 0 < len(val) <= 200 or not val.isprintable()):
            raise PrimerError(f"{where}: {key!r} must be a short printable string")
    unknown = set(row) - {*spec, "source", "created_at", *identity}
    if unknown:
        raise PrimerError(f"{where}: unknown field {sorted(unknown)[0]!r}")
    return {**{k: row[k] for k in spec}, "source": source, "created_at": float(created), **identity}


def labels_fingerprint(ws: Workspace, goal_name: str, episode: int) -> tuple[int, int, int, int, float]:
    """(count, positives) of one episode's labels for a goal, (count, positives) of all of the
    goal's, and its latest write: cheap to poll, and it changes whenever another process labels
    or unlabels there or in any other episode (whose counts a screen shows beside this one's)."""
    row = ws.query(
        "SELECT COALESCE(SUM(l.episode_id = ?), 0) AS n, COALESCE(SUM(l.positive * (l.episode_id = ?)), 0)"
        " AS pos, COUNT(*) AS goal_n, COALESCE(SUM(l.positive), 0) AS goal_pos,"
        " COALESCE(MAX(l.created_at), 0) AS t FROM labels l JOIN goals g ON g.id = l.goal_id"
        " WHERE g.name = ?",
        (episode, episode, goal_name),
    )[0]
    return int(row["n"]), int(row["pos"]), int(row["goal_n"]), int(row["goal_pos"]), float(row["t"])


def undo_summary(prev: Previous) -> str:
    """What an undo returned frames to: `3 frames back to unlabelled, 1 back to positive`."""
    back = {"unlabelled": 0, "positive": 0, "negative": 0}
    for held in prev.values():
        back["unlabelled" if held is None else "positive" if held[0] else "negative"] += 1
    parts = [(n, f"back to {what}") for what, n in back.items() if n]
    frames = f"{len(prev)} frame{'s' if len(prev) != 1 else ''}"
    if len(parts) == 1:
        return f"{frames} {parts[0][1]}"
    return f"{frames}: " + ", ".join(f"{n} {what}" for n, what in parts)
