"""The job queue: submit, start, cancel, resume and wait.

The TUI, the CLI and the case study start jobs the same way (a kind's `submit_*` function,
which checks everything before `enqueue`) and watch them the same way (the row, or
`events.jsonl`). Every job runs in a process of its own (`python -m core.jobs.runner WS JOB`)
under the workspace's number of slots; its work runs there or on Ray (the job's backend).
Nothing runs in the background of a primer command: whoever touches the job table next
(`pump`) notices a dead job and starts queued ones, and every finishing job pumps too.
"""

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

from core.common.errors import PrimerError
from core.common.fileio import links_under, odd_under
from core.common.text import quoted, shown
from core.jobs.backends import BACKEND_NAMES
from core.jobs.record import TERMINAL, Job, create_job, get_job, list_jobs, update_job
from core.jobs.settings import job_settings
from core.jobs.zygote_client import is_forked_job
from core.store.workspace import Workspace

if TYPE_CHECKING:
    from core.jobs.spec import JobSpec


class Launcher(Protocol):
    """Starts, watches and stops the process that runs a job."""

    def start(self, ws: Workspace, job: Job) -> int: ...

    def alive(self, ws: Workspace, job: Job) -> bool: ...

    def cancel(self, ws: Workspace, job: Job) -> None: ...


LOG_FLAGS = os.O_WRONLY | os.O_APPEND | os.O_CREAT | os.O_NOFOLLOW | os.O_NONBLOCK
"""How a job's `stderr.log` is opened: appended to, never through a link, never waiting on a
FIFO planted there."""


def _log_file(ws: Workspace, job_id: int) -> Path:
    """Where the job's process writes its output: its folder's `stderr.log`; /dev/null while a
    symbolic link leads into or lies inside that folder (nothing is written through one: the
    job's runner then fails the job, naming the link), or the log is a hard link to a file
    elsewhere too."""
    rel = f"jobs/{job_id}"
    if ws.outside_reason(rel):  # a link at `jobs/` or at the job's folder
        return Path(os.devnull)
    directory = ws.root / rel
    directory.mkdir(parents=True, exist_ok=True)
    log = directory / "stderr.log"
    if links_under(directory) or odd_under(directory) or (log.exists() and log.stat().st_nlink > 1):
        return Path(os.devnull)  # a link, a FIFO (opening it waits forever), a hard link: shared
    return log


class ProcessLauncher:
    """One local process per job (`python -m core.jobs.runner WS JOB`)."""

    def __init__(self) -> None:
        from core.jobs.zygote_client import Client

        self._children: dict[int, tuple[str, int, subprocess.Popen[bytes]]] = {}  # pid: root, job
        self._zygote = Client()

    def reap(self) -> None:
        """Collect the children that have ended, so a long-lived app leaves no zombies."""
        for pid, (_, _, proc) in list(self._children.items()):
            if proc.poll() is not None:
                del self._children[pid]

    def start(self, ws: Workspace, job: Job) -> int:
        self.reap()
        log = _log_file(ws, job.id)
        root, env = str(Path(ws.root).resolve()), {**os.environ, "PYTHONUNBUFFERED": "1"}
        forked = self._zygote.start(root, job.id, log, env)
        if forked is not None:
            return forked
        err = os.open(log, LOG_FLAGS, 0o644)
        try:
            proc = subprocess.Popen(
                [sys.executable, "-m", "core.jobs.runner", root, str(job.id)],
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                stderr=err,
                start_new_session=True,
                env=env,
            )
        finally:
            os.close(err)
        self._children[proc.pid] = (root, job.id, proc)
        return proc.pid

    def alive(self, ws: Workspace, job: Job) -> bool:
        # A row may hold any pid: 0 and -1 would signal a whole process group or every
        # process, and 1 is init. Only a number a job's process could have is ever signalled.
        pid = job.pid
        if isinstance(pid, bool) or not isinstance(pid, int) or not 1 < pid < MAX_PID:
            return False
        self.reap()  # our children that ended are collected: their pids read as gone below
        root = str(Path(ws.root).resolve())
        if pid in self._children:
            return self._children[pid][:2] == (root, job.id)
        try:
            cmdline = [a for a in Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0") if a]
        except OSError:
            return _pid_exists(pid)
        # A reused pid belongs to some other program, and a job of another workspace may have
        # the same id: only this workspace's runner for this job counts.
        started = cmdline[-3:-2] == [b"core.jobs.runner"] and cmdline[-2:] == [
            os.fsencode(root),
            str(job.id).encode(),
        ]
        return started or is_forked_job(pid, job.id, root)

    def cancel(self, ws: Workspace, job: Job) -> None:
        if job.pid is not None and self.alive(ws, job):
            os.kill(job.pid, signal.SIGTERM)


MAX_PID = 2**22
"""Linux's largest pid (`/proc/sys/kernel/pid_max` can be at most this)."""


def _pid_exists(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except (OSError, OverflowError, TypeError):
        return False
    return True


_LAUNCHER: Launcher | None = None


def default_launcher() -> Launcher:
    """One launcher per process, so it can reap the children it started."""
    global _LAUNCHER
    if _LAUNCHER is None:
        _LAUNCHER = ProcessLauncher()
    return _LAUNCHER


def reconcile(ws: Workspace, launcher: Launcher | None = None) -> list[Job]:
    """Mark running jobs whose process is gone (kill -9, reboot) as failed."""
    launcher = launcher or default_launcher()
    if isinstance(launcher, ProcessLauncher):
        launcher.reap()  # a job ended by another command (`primer job cancel`) leaves no zombie
    failed = []
    for job in list_jobs(ws, []):  # a damaged row is never run; `primer doctor` names it
        if job.state == "running" and isinstance(launcher, ProcessLauncher) and _starting(job):
            continue
        if job.state == "running" and not launcher.alive(ws, job):
            fresh = get_job(ws, job.id)  # it may have ended between the two reads
            if fresh.state == "running":
                update_job(
                    ws,
                    job.id,
                    state="failed",
                    finished_at=time.time(),
                    error=(
                        f"{_gone(job)}; `primer job resume {job.id}` runs it again, from its last"
                        " checkpoint if it made one"
                    ),
                )
                failed.append(get_job(ws, job.id))
    return failed


RUNNER_END_WAIT = 15.0
"""Seconds a resume waits for a stopped job's last runner to end before it refuses."""
STARTING_GRACE = 30.0
"""Seconds after its start in which a running job whose process exists counts as alive whatever
that process looks like yet: another command's job, forked on a loaded machine, had not taken
its name when this command looked, was marked failed, and was resumed beside itself (seen)."""


def _starting(job: Job) -> bool:
    """Started moments ago (by any command), its pid recorded with the claim, and that process
    there: a pid reused within seconds is far less likely than a runner still starting."""
    if not isinstance(job.pid, int) or isinstance(job.pid, bool) or not 1 < job.pid < MAX_PID:
        return False
    if job.started_at is None or not 0 <= time.time() - job.started_at < STARTING_GRACE:
        return False
    return _pid_exists(job.pid) and not _zombie(job.pid)  # another user's process counts as none


def _zombie(pid: int) -> bool:
    try:  # /proc/PID/stat: "PID (COMM) STATE ...", COMM may hold spaces and parentheses
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] == "Z"
    except (OSError, IndexError):
        return False


def _gone(job: Job) -> str:
    """Why a running job's runner is not there: its process died, or the number it had is
    another process's now (never signalled: it is not the job's)."""
    if isinstance(job.pid, int) and job.pid > 0:
        try:
            os.kill(job.pid, 0)  # signal 0: nothing is sent, the number is only looked up
            alive = True
        except PermissionError:  # another user's process
            alive = True
        except (OverflowError, OSError):
            alive = False
        if alive and not _zombie(job.pid):  # a zombie is the job's own process, dead, not yet reaped
            return f"the job's process ({job.pid}) is gone (that number is another process's now)"
        return f"the job's process ({job.pid}) died"
    return "the job was marked running with no process of its own (changed outside Primer)"


def pump(ws: Workspace, launcher: Launcher | None = None) -> None:
    """Reconcile, then start queued jobs while fewer than the workspace's slots run (nothing on
    a workspace opened read-only: its jobs can be read, not run)."""
    if ws.read_only:
        return
    launcher = launcher or default_launcher()
    reconcile(ws, launcher)
    jobs = list_jobs(ws, [])
    running = sum(j.state == "running" for j in jobs)
    slots = job_settings(ws).slots
    for job in jobs:
        if running >= slots:
            break
        if job.state != "queued":
            continue
        if job.backend not in BACKEND_NAMES:  # a row changed outside Primer: no process for it
            update_job(
                ws,
                job.id,
                state="failed",
                finished_at=time.time(),
                error=f"its backend {quoted(job.backend, 40)} is none of Primer's"
                f" ({', '.join(BACKEND_NAMES)}); the row was changed outside Primer: `primer job"
                f" resume {job.id}` runs it on the workspace's backend",
            )
            continue
        # Claim, start and record the pid in one transaction: no reader ever sees a
        # running job without its process, and two pumps cannot start one job twice.
        with ws.transaction() as db:
            claimed = db.execute(
                # A resumed job's place was its last runner's (its pid): the new one says its own.
                "UPDATE jobs SET state='running', started_at=?, error='', place=''"
                " WHERE id=? AND state='queued'",
                (time.time(), job.id),
            ).rowcount
            if not claimed:
                continue
            pid = launcher.start(ws, job)
            db.execute("UPDATE jobs SET pid=? WHERE id=?", (pid, job.id))
        running += 1


def enqueue(ws: Workspace, spec: "JobSpec", name: str, launcher: Launcher | None = None) -> Job:
    """Queue a checked spec on the backend of the workspace's settings (or this command's
    override) and start it if a slot is free. Kinds' `submit_*` functions check, then call this."""
    ws.path("jobs/0")  # the jobs folder a run writes in is the workspace's own: checked before a row exists
    job = create_job(ws, spec.kind, name, spec.to_json(), spec.total(), backend=job_settings(ws).backend)
    pump(ws, launcher)
    return get_job(ws, job.id)


def the_job_seen(ws: Workspace, job_id: int, created_at: float | None, verb: str) -> Job:
    """Job `job_id`, which must be the one created at `created_at` when that is given (the job a
    screen showed and asked about): a job removed outside Primer frees its id for the next one,
    which a cancel or resume meant for the first would otherwise reach."""
    job = get_job(ws, job_id)
    if created_at is not None and job.created_at != created_at:
        raise PrimerError(
            f"job {job_id} is no longer the job asked about: it was removed outside Primer and job"
            f" {job_id} is now {shown(job.kind, 20)} {quoted(job.name, 80)}; nothing is {verb}"
        )
    return job


def cancel_job(
    ws: Workspace, job_id: int, launcher: Launcher | None = None, created_at: float | None = None
) -> Job:
    """Cancel job `job_id` (with `created_at`: only if it is still the job of that time)."""
    launcher = launcher or default_launcher()
    job = the_job_seen(ws, job_id, created_at, "cancelled")
    if job.state in TERMINAL:
        raise PrimerError(f"job {job_id} is already {job.state}")
    if job.state == "queued":
        update_job(ws, job_id, state="cancelled", finished_at=time.time())
    elif not launcher.alive(ws, job):  # its process is gone (kill -9, a reboot): nothing to stop
        reconcile(ws, launcher)
        job = get_job(ws, job_id)
        if job.state == "failed":
            raise PrimerError(
                f"job {job_id} had already stopped: no process of it is alive (pid {job.pid} has ended or"
                f" is another program's), so it is now marked failed; `primer job resume {job_id}`"
                " runs it again, from its last checkpoint if it made one"
            )
    else:
        launcher.cancel(ws, job)  # the runner checkpoints, then marks itself cancelled
    return get_job(ws, job_id)


def resume_job(ws: Workspace, job_id: int, launcher: Launcher | None = None) -> Job:
    """Queue a failed or cancelled job again, on the backend of the settings in force now."""
    reconcile(ws, launcher)
    job = get_job(ws, job_id)
    if job.state not in ("failed", "cancelled"):
        raise PrimerError(f"job {job_id} is {job.state}; only failed or cancelled jobs can be resumed")
    launcher = launcher or default_launcher()
    # Cancelled: its runner has checkpointed and said so, and takes a moment to end; a new one
    # started beside it would share the job's folder with it.
    deadline = time.monotonic() + RUNNER_END_WAIT
    while job.pid is not None and launcher.alive(ws, job):
        if time.monotonic() > deadline:
            raise PrimerError(
                f"job {job_id}'s last runner (pid {job.pid}) is still ending; resume it in a moment"
            )
        time.sleep(0.1)
    backend = job_settings(ws).backend
    # The time it ran so far stays its own: kinds whose spec keeps the time before a run add it
    # to the primitive they make and to the job's time (the next run starts its clock again).
    config = job.config
    if "seconds_before" in config:
        config = {**config, "seconds_before": job.seconds_before + job.run_seconds}
    # Taken in one statement that only a stopped job matches: of two resumes at once, one queues
    # it and the other is told (two runners on one job's folder would both train it).
    with ws.transaction() as db:
        taken = db.execute(
            "UPDATE jobs SET state = 'queued', finished_at = NULL, error = '', result = '{}', backend = ?,"
            " config = ? WHERE id = ? AND state IN ('failed', 'cancelled')",
            (backend, json.dumps(config), job_id),
        ).rowcount
    if not taken:
        raise PrimerError(f"job {job_id} is {get_job(ws, job_id).state} already: another command resumed it")
    pump(ws, launcher)
    return get_job(ws, job_id)


def wait_job(
    ws: Workspace,
    job_id: int,
    on_update: Callable[[Job], None] | None = None,
    poll: float = 0.25,
    launcher: Launcher | None = None,
) -> Job:
    """Block until the job ends, pumping the queue and reporting each change."""
    last: tuple[str, int] | None = None
    while True:
        pump(ws, launcher)
        job = get_job(ws, job_id)
        if on_update and (job.state, job.step) != last:
            on_update(job)
            last = (job.state, job.step)
        if job.state in TERMINAL:
            return job
        time.sleep(poll)
