"""The job record: one row of the workspace's `jobs` table and its folder (`jobs/ID/`)."""

import json
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from core.common.errors import PrimerError
from core.common.fileio import check_regular, read_tail
from core.common.jsonl import stored_loads
from core.common.numbers import is_finite, is_int
from core.store.workspace import Workspace, checked_rows, stored_time, typed_row

TERMINAL = ("done", "failed", "cancelled")


@dataclass(frozen=True)
class Job:
    id: int
    kind: str
    name: str
    state: str
    config: dict[str, Any]
    """The job's spec as stored (`core.jobs.kinds.spec_of` reads it back typed)."""
    pid: int | None
    step: int
    total: int
    metrics: dict[str, Any]
    result: dict[str, Any]
    error: str
    created_at: float
    started_at: float | None
    finished_at: float | None
    backend: str = "local"
    """Where the job's work runs: "local" (its own process) or "ray" (Ray tasks)."""
    place: str = ""
    """Where it ran last, in words ("pid 4242", "ray: 2 tasks on 10.0.0.5")."""

    @property
    def log_path(self) -> str:
        return f"jobs/{self.id}/events.jsonl"

    @property
    def run_seconds(self) -> float:
        """The time of its latest run (since it was last started or resumed)."""
        if self.started_at is None:
            return 0.0
        if self.finished_at is None and self.state in TERMINAL:  # ended with no time (changed outside)
            return 0.0
        return max(0.0, (self.finished_at or time.time()) - self.started_at)

    @property
    def seconds_before(self) -> float:
        """The time of its runs before the latest (a resumed job's), as its spec keeps it."""
        before = self.config.get("seconds_before", 0.0)
        return float(before) if is_finite(before) and before > 0 else 0.0

    @property
    def seconds(self) -> float:
        """Its whole time: every run's, the latest one's so far."""
        return self.seconds_before + self.run_seconds

    @property
    def where(self) -> str:
        """The backend, and once started where it ran."""
        return f"{self.backend}: {self.place}" if self.place else self.backend

    def to_json(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "kind": self.kind,
            "name": self.name,
            "state": self.state,
            "config": self.config,
            "pid": self.pid,
            "step": self.step,
            "total": self.total,
            "metrics": self.metrics,
            "result": self.result,
            "error": self.error,
            "created_at": self.created_at,
            "started_at": self.started_at,
            "finished_at": self.finished_at,
            "seconds": self.seconds,
            "backend": self.backend,
            "place": self.place,
            "log_path": self.log_path,
        }


def job_dir(ws: Workspace, job_id: int) -> Path:
    return ws.path(f"jobs/{job_id}")


MAX_JOB_JSON = 1_000_000
"""Characters of a job row's JSON column: a spec, its metrics and result are a few KiB."""


def stored_object(row: Any, column: str) -> dict[str, Any]:
    """A job row's JSON column as a dict, or a `PrimerError` naming the job and the column. Its
    config is a spec, whose numbers are all finite: a `NaN` there was written outside Primer,
    and shown as `null` it would read as a default. Primer's own are a few KiB."""
    raw = row[column]
    if isinstance(raw, str | bytes) and len(raw) > MAX_JOB_JSON:
        raise PrimerError(
            f"job {row['id']}: its {column} in primer.sqlite holds {len(raw):,} characters, more than"
            f" Primer writes ({MAX_JOB_JSON:,} at most): remove the job or restore the workspace from"
            " a backup"
        )
    try:
        value = stored_loads(raw)  # an integer too long to read is said in Primer's words
    except (TypeError, ValueError, RecursionError) as exc:
        raise PrimerError(
            f"job {row['id']}: its {column} in primer.sqlite is not JSON ({exc}); the row was changed"
            " outside Primer: remove the job or restore the workspace from a backup"
        ) from None
    if not isinstance(value, dict):
        raise PrimerError(f"job {row['id']}: its {column} in primer.sqlite is not a JSON object")
    try:
        where = _not_finite(value, "") if column == "config" else ""
    except RecursionError:
        where = "numbers nested too deeply to read"
    if where:
        raise PrimerError(
            f"job {row['id']}: its config in primer.sqlite gives {where}, which no setting is; the row"
            " was changed outside Primer: remove the job or restore the workspace from a backup"
        )
    return value


def _not_finite(value: Any, path: str) -> str:
    """`path = value` of the first number in `value` that is not finite, '' if there is none."""
    if isinstance(value, float) and not math.isfinite(value):
        return f"{path or 'a number'} = {value}"
    items = value.items() if isinstance(value, dict) else enumerate(value) if isinstance(value, list) else ()
    for key, inner in items:
        if found := _not_finite(inner, f"{path}.{key}" if path else str(key)):
            return found
    return ""


def _job(row: Any) -> Job:
    return typed_row(row, _job_of, f"job {row['id']}")


def _job_of(row: Any) -> Job:
    where = f"job {row['id']}"
    for column in ("step", "total"):
        if not 0 <= int(row[column]) <= MAX_STEP:
            raise PrimerError(
                f"{where}: its {column} in primer.sqlite is not a count of steps; run `primer doctor`"
            )
    started, finished = row["started_at"], row["finished_at"]
    return Job(
        id=int(row["id"]),
        kind=row["kind"],
        name=row["name"],
        state=row["state"],
        config=stored_object(row, "config"),
        pid=row["pid"],
        step=int(row["step"]),
        total=int(row["total"]),
        metrics=stored_object(row, "metrics"),
        result=stored_object(row, "result"),
        error=row["error"],
        created_at=stored_time(row["created_at"], f"{where}: its created_at"),
        started_at=None if started is None else stored_time(started, f"{where}: its started_at"),
        finished_at=None if finished is None else stored_time(finished, f"{where}: its finished_at"),
        backend=row["backend"],
        place=row["place"],
    )


def get_job(ws: Workspace, job_id: int) -> Job:
    rows = ws.query("SELECT * FROM jobs WHERE id = ?", (job_id,))
    if not rows:
        raise PrimerError(f"no job {job_id}; `primer jobs` lists them")
    return _job(rows[0])


def list_jobs(ws: Workspace, problems: list[str] | None = None) -> list[Job]:
    """Every job, oldest first. A damaged row is an error, or with `problems` it is left out and
    what is wrong with it appended there (one bad row hides no other)."""
    return checked_rows(ws.query("SELECT * FROM jobs ORDER BY id"), _job, problems)


def update_job(
    ws: Workspace, job_id: int, *, created_at: float | None = None, runner: int | None = None, **fields: Any
) -> bool:
    """Set the job's fields; False when its row is gone (removed outside Primer), or with
    `created_at` is another job's (a new job may be given a removed one's id), or with `runner`
    (a pid) no longer names that process as its running runner (marked failed, resumed by
    another runner, its pid changed outside Primer)."""
    cols = {k: json.dumps(v) if k in ("config", "metrics", "result") else v for k, v in fields.items()}
    sets = ", ".join(f"{k} = ?" for k in cols)
    where = "id = ?"
    args: list[Any] = [job_id]
    if created_at is not None:
        where, args = where + " AND created_at = ?", [*args, created_at]
    if runner is not None:
        where, args = where + " AND pid = ? AND state = 'running'", [*args, runner]
    with ws.transaction() as db:
        return db.execute(f"UPDATE jobs SET {sets} WHERE {where}", (*cols.values(), *args)).rowcount > 0


def create_job(
    ws: Workspace, kind: str, name: str, config: dict[str, Any], total: int, backend: str = "local"
) -> Job:
    with ws.transaction() as db:
        cur = db.execute(
            "INSERT INTO jobs (kind, name, state, config, total, created_at, backend) VALUES (?,?,?,?,?,?,?)",
            (kind, name, "queued", json.dumps(config), total, time.time(), backend),
        )
        job_id = int(cur.lastrowid or 0)
    # SQLite gives a removed row's id to the next one: a folder of that id is a removed job's
    # (its log, checkpoints, events), never this one's to inherit or resume from.
    try:
        leftover = job_dir(ws, job_id)
        if leftover.exists() or leftover.is_symlink():
            ws.set_aside(leftover)
    except BaseException:  # refused (a link planted there): no queued row is left to run later
        with ws.transaction() as db:
            db.execute("DELETE FROM jobs WHERE id = ? AND state = 'queued'", (job_id,))
        raise
    return get_job(ws, job_id)


MAX_EVENTS_FILE = 64 * 2**20
"""A job's event log: a line every few thousand steps, a few MiB for the longest run."""


def read_events(ws: Workspace, job_id: int) -> list[dict[str, Any]]:
    return read_event_log(ws, job_id)[0]


def read_event_log(
    ws: Workspace, job_id: int, limit: int = MAX_EVENTS_FILE
) -> tuple[list[dict[str, Any]], str]:
    """A job's progress events, and what of its log was left out, in words ('' if nothing):
    a log past `limit` bytes is read by its end; a line the job could not have written
    (cut short by kill -9, or planted) is skipped."""
    path = ws.path(get_job(ws, job_id).log_path)
    if not path.exists():
        return [], ""
    try:
        size = path.stat().st_size
        data = read_tail(path, limit)  # a log that grew past it is read by its end
    except OSError as exc:
        raise PrimerError(f"cannot read {path}: {exc}; run `primer doctor`") from None
    lines = data.decode("utf-8", errors="replace").splitlines()
    cut = len(data) == limit and size > limit
    events = []
    skipped = 0
    for line in lines[1:] if cut else lines:  # the first may be cut
        try:
            event = _event(stored_loads(line))
        except (ValueError, RecursionError):  # JSONDecodeError, or an integer of 5,000 digits
            event = None
        if event is None:
            skipped += 1
        else:
            events.append(event)
    said = []
    if cut and len(lines) <= 1:
        said.append(
            f"the log is {size / 2**20:,.0f} MiB and its last {limit / 2**20:g} MiB hold no whole line"
        )
    elif cut:
        said.append(f"the log is {size / 2**20:,.0f} MiB: only its last {limit / 2**20:g} MiB are read")
    if skipped:
        said.append(
            f"{skipped:,} line{'s' if skipped != 1 else ''} of it {'are' if skipped != 1 else 'is'} not a"
            " progress event the job wrote (cut short, or written by something else) and left out"
        )
    return events, "; ".join(said)


class EventFollower:
    """A job's progress events as its log grows, for a screen that polls it: each `read` parses
    only the lines appended since the last (a log of 40 MB is parsed once, not at every poll),
    and at most `limit` bytes of it, its end, as `read_event_log` does."""

    def __init__(self, ws: Workspace, job_id: int, limit: int = MAX_EVENTS_FILE) -> None:
        self.ws, self.job_id, self.limit = ws, job_id, limit
        self.offset = 0
        self.rest = b""  # the start of a line not yet ended
        self.events: list[dict[str, Any]] = []

    def read(self) -> list[dict[str, Any]]:
        path = self.ws.path(get_job(self.ws, self.job_id).log_path)
        try:
            if not path.exists():
                return self.events
            check_regular(path)
            with open(path, "rb") as fh:
                size = fh.seek(0, os.SEEK_END)
                if size < self.offset:  # the log was replaced: start again
                    self.offset, self.rest, self.events = 0, b"", []
                skip = size - self.offset > self.limit  # more new than is read: its end, whole lines
                start = size - self.limit if skip else self.offset
                fh.seek(start)
                data = fh.read(size - start)
        except OSError as exc:
            raise PrimerError(f"cannot read {path}: {exc}; run `primer doctor`") from None
        self.offset = start + len(data)
        if skip:
            self.rest, self.events = b"", []
            data = data.split(b"\n", 1)[1] if b"\n" in data else b""
        lines = (self.rest + data).split(b"\n")
        self.rest = lines.pop()[: self.limit]
        for line in lines:
            try:
                event = _event(stored_loads(line.decode("utf-8", errors="replace")))
            except (ValueError, RecursionError):
                continue  # said by `read_event_log`, which `primer job logs` uses
            if event is not None:
                self.events.append(event)
        del self.events[: max(0, len(self.events) - MAX_FOLLOWED)]
        return self.events


MAX_FOLLOWED = 100_000
"""Events an `EventFollower` keeps (a line every few thousand steps: hours of training)."""


def _event(raw: Any) -> dict[str, Any] | None:
    """A progress event as the job writes it, or None for a line it could not have written:
    whole step counts, a metrics object; metrics that are neither a finite number nor a text
    are left out (so `--json` stays strict JSON)."""
    if not isinstance(raw, dict) or "step" not in raw or "total" not in raw:  # the job writes both
        return None
    step, total, metrics = raw["step"], raw["total"], raw.get("metrics", {})
    if not (is_int(step) and is_int(total) and 0 <= step <= total <= MAX_STEP):
        return None  # a job never reports past its total (`JobContext.progress`)
    if not isinstance(metrics, dict) or (raw.get("time") is not None and not is_finite(raw.get("time"))):
        return None
    kept = {
        k[:MAX_WORDS]: v[:MAX_WORDS] if isinstance(v, str) else v
        for k, v in list(metrics.items())[:MAX_METRICS]
        if isinstance(v, str) or is_finite(v)
    }
    event = {"step": step, "total": total, "metrics": kept}
    return event | ({"time": raw["time"]} if raw.get("time") is not None else {})


MAX_METRICS = 64
"""Metrics kept of one event (a job reports a dozen); the rest of a planted line is left out."""
MAX_WORDS = 200
"""Characters kept of a metric's name or text value, so one event is one line to print."""


MAX_STEP = 2**62
"""The most steps a job may count (a spec's PPO steps are bounded far below)."""
