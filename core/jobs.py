"""Training jobs: a row in the workspace, a subprocess, JSON-lines progress, checkpoints.

The TUI and the CLI start jobs the same way (`submit`) and watch them the same
way (the row, or `events.jsonl`). A backend runs them; `LocalBackend` starts a
process per job under a concurrency limit. Nothing runs in the background of a
primer command: whoever touches the job table next (`pump`) notices a dead job
and starts queued ones, and every finishing job pumps too.
"""

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from core.errors import PrimerError
from core.workspace import Workspace

TERMINAL = ("done", "failed", "cancelled")
TRAINING_KINDS = ("ppo", "preference")
"""The job kinds that train a primitive (its name is the job's name)."""


@dataclass(frozen=True)
class Job:
    id: int
    kind: str
    name: str
    state: str
    config: dict[str, Any]
    pid: int | None
    step: int
    total: int
    metrics: dict[str, Any]
    result: dict[str, Any]
    error: str
    created_at: float
    started_at: float | None
    finished_at: float | None

    @property
    def log_path(self) -> str:
        return f"jobs/{self.id}/events.jsonl"

    @property
    def seconds(self) -> float:
        if self.started_at is None:
            return 0.0
        return (self.finished_at or time.time()) - self.started_at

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
            "log_path": self.log_path,
        }


class JobBackend(Protocol):
    """Where jobs run. A distributed backend implements the same three calls."""

    def start(self, ws: Workspace, job: Job) -> int: ...

    def alive(self, job: Job) -> bool: ...

    def cancel(self, job: Job) -> None: ...


class LocalBackend:
    """One local process per job (`python -m core.jobrunner WS JOB`)."""

    def __init__(self) -> None:
        self._children: dict[int, subprocess.Popen[bytes]] = {}

    def start(self, ws: Workspace, job: Job) -> int:
        directory = job_dir(ws, job.id)
        directory.mkdir(parents=True, exist_ok=True)
        with open(directory / "stderr.log", "ab") as err:
            proc = subprocess.Popen(
                [sys.executable, "-m", "core.jobrunner", str(Path(ws.root).resolve()), str(job.id)],
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                stderr=err,
                start_new_session=True,
                env={**os.environ, "PYTHONUNBUFFERED": "1"},
            )
        self._children[proc.pid] = proc
        return proc.pid

    def alive(self, job: Job) -> bool:
        if job.pid is None:
            return False
        own = self._children.get(job.pid)
        if own is not None:
            return own.poll() is None  # our child: poll() also reaps it
        try:
            cmdline = Path(f"/proc/{job.pid}/cmdline").read_bytes().split(b"\0")
        except OSError:
            return _pid_exists(job.pid)
        # A reused pid belongs to some other program: the job's process is gone.
        return b"core.jobrunner" in cmdline and str(job.id).encode() in cmdline

    def cancel(self, job: Job) -> None:
        if job.pid is not None and self.alive(job):
            os.kill(job.pid, signal.SIGTERM)


def _pid_exists(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except OSError:
        return False
    return True


_BACKEND: JobBackend | None = None


def default_backend() -> JobBackend:
    """One backend per process, so it can reap the children it started."""
    global _BACKEND
    if _BACKEND is None:
        _BACKEND = LocalBackend()
    return _BACKEND


def max_jobs() -> int:
    try:
        return max(1, int(os.environ.get("PRIMER_MAX_JOBS", "1")))
    except ValueError:
        raise PrimerError("PRIMER_MAX_JOBS must be a whole number") from None


def job_dir(ws: Workspace, job_id: int) -> Path:
    return ws.path(f"jobs/{job_id}")


def _job(row: Any) -> Job:
    return Job(
        id=int(row["id"]),
        kind=row["kind"],
        name=row["name"],
        state=row["state"],
        config=json.loads(row["config"]),
        pid=row["pid"],
        step=int(row["step"]),
        total=int(row["total"]),
        metrics=json.loads(row["metrics"]),
        result=json.loads(row["result"]),
        error=row["error"],
        created_at=float(row["created_at"]),
        started_at=row["started_at"],
        finished_at=row["finished_at"],
    )


def get_job(ws: Workspace, job_id: int) -> Job:
    rows = ws.query("SELECT * FROM jobs WHERE id = ?", (job_id,))
    if not rows:
        raise PrimerError(f"no job {job_id}; `primer jobs` lists them")
    return _job(rows[0])


def list_jobs(ws: Workspace) -> list[Job]:
    return [_job(r) for r in ws.query("SELECT * FROM jobs ORDER BY id")]


def update_job(ws: Workspace, job_id: int, **fields: Any) -> None:
    cols = {k: json.dumps(v) if k in ("config", "metrics", "result") else v for k, v in fields.items()}
    sets = ", ".join(f"{k} = ?" for k in cols)
    with ws.transaction() as db:
        db.execute(f"UPDATE jobs SET {sets} WHERE id = ?", (*cols.values(), job_id))


def create_job(ws: Workspace, kind: str, name: str, config: dict[str, Any], total: int) -> Job:
    with ws.transaction() as db:
        cur = db.execute(
            "INSERT INTO jobs (kind, name, state, config, total, created_at) VALUES (?,?,?,?,?,?)",
            (kind, name, "queued", json.dumps(config), total, time.time()),
        )
        job_id = int(cur.lastrowid or 0)
    return get_job(ws, job_id)


def reconcile(ws: Workspace, backend: JobBackend | None = None) -> list[Job]:
    """Mark running jobs whose process is gone (kill -9, reboot) as failed."""
    backend = backend or default_backend()
    failed = []
    for job in list_jobs(ws):
        if job.state == "running" and not backend.alive(job):
            fresh = get_job(ws, job.id)  # it may have ended between the two reads
            if fresh.state == "running":
                update_job(
                    ws,
                    job.id,
                    state="failed",
                    finished_at=time.time(),
                    error=f"the job's process ({job.pid}) died; `primer job resume {job.id}` continues "
                    "from its last checkpoint",
                )
                failed.append(get_job(ws, job.id))
    return failed


def pump(ws: Workspace, backend: JobBackend | None = None) -> None:
    """Reconcile, then start queued jobs while fewer than `max_jobs()` run."""
    backend = backend or default_backend()
    reconcile(ws, backend)
    jobs = list_jobs(ws)
    running = sum(j.state == "running" for j in jobs)
    for job in jobs:
        if running >= max_jobs():
            break
        if job.state != "queued":
            continue
        # Claim, start and record the pid in one transaction: no reader ever sees a
        # running job without its process, and two pumps cannot start one job twice.
        with ws.transaction() as db:
            claimed = db.execute(
                "UPDATE jobs SET state='running', started_at=?, error='' WHERE id=? AND state='queued'",
                (time.time(), job.id),
            ).rowcount
            if not claimed:
                continue
            pid = backend.start(ws, job)
            db.execute("UPDATE jobs SET pid=? WHERE id=?", (pid, job.id))
        running += 1


def submit(
    ws: Workspace, kind: str, name: str, config: dict[str, Any], total: int, backend: JobBackend | None = None
) -> Job:
    job = create_job(ws, kind, name, config, total)
    pump(ws, backend)
    return get_job(ws, job.id)


def cancel_job(ws: Workspace, job_id: int, backend: JobBackend | None = None) -> Job:
    backend = backend or default_backend()
    job = get_job(ws, job_id)
    if job.state in TERMINAL:
        raise PrimerError(f"job {job_id} is already {job.state}")
    if job.state == "queued":
        update_job(ws, job_id, state="cancelled", finished_at=time.time())
    else:
        backend.cancel(job)  # the runner checkpoints, then marks itself cancelled
    return get_job(ws, job_id)


def resume_job(ws: Workspace, job_id: int, backend: JobBackend | None = None) -> Job:
    reconcile(ws, backend)
    job = get_job(ws, job_id)
    if job.state not in ("failed", "cancelled"):
        raise PrimerError(f"job {job_id} is {job.state}; only failed or cancelled jobs can be resumed")
    update_job(ws, job_id, state="queued", finished_at=None, error="", result={})  # no stale outcome
    pump(ws, backend)
    return get_job(ws, job_id)


def wait_job(
    ws: Workspace,
    job_id: int,
    on_update: Callable[[Job], None] | None = None,
    poll: float = 0.25,
    backend: JobBackend | None = None,
) -> Job:
    """Block until the job ends, pumping the queue and reporting each change."""
    last: tuple[str, int] | None = None
    while True:
        pump(ws, backend)
        job = get_job(ws, job_id)
        if on_update and (job.state, job.step) != last:
            on_update(job)
            last = (job.state, job.step)
        if job.state in TERMINAL:
            return job
        time.sleep(poll)


def read_events(ws: Workspace, job_id: int) -> list[dict[str, Any]]:
    path = ws.path(get_job(ws, job_id).log_path)
    if not path.exists():
        return []
    events = []
    for line in path.read_text(encoding="utf-8", errors="replace").splitlines():
        try:
            event = json.loads(line)
        except (json.JSONDecodeError, RecursionError):
            continue  # a line cut short by kill -9 (or not written by the job at all)
        if isinstance(event, dict):
            events.append(event)
    return events
