"""What a running job reports through: progress events, the cancel flag, its folder, and the
executor its units of work run on. Below the job kinds, so they import it and not the runner."""

import json
import os
import time
from pathlib import Path
from typing import Any

from core.common.errors import PrimerError
from core.common.fileio import links_under, odd_under, shared_under
from core.common.text import shown
from core.jobs.record import Job, job_dir, update_job
from core.jobs.work import Executor, InProcess
from core.store.workspace import Workspace


class Cancelled(Exception):
    """Raised by job code that noticed a cancel request between two units of work."""


def _check_no_links(ws: Workspace, folder: Path) -> None:
    """A job reads and writes only its own folder's files: a symbolic link on the way to it or
    anywhere inside it (a checkpoint folder linked elsewhere) was planted, and is not followed."""
    rel = str(folder.relative_to(ws.root))
    why = ws.outside_reason(rel)
    if why:
        raise PrimerError(f"the job's folder {shown(rel)} {why}; remove the link to run the job")
    links = links_under(folder)
    if links:
        raise PrimerError(
            f"the job's folder holds a symbolic link ({shown(str(links[0]))}), which Primer does not"
            " follow inside a workspace; remove it to run the job"
        )
    odd = odd_under(folder)
    if odd:  # opening a FIFO to append waits forever
        raise PrimerError(
            f"the job's folder holds {shown(str(odd[0]))}, which is not a regular file (a FIFO,"
            " socket or device); remove it to run the job"
        )
    shared = shared_under(folder)
    if shared:
        raise PrimerError(
            f"the job's folder holds a hard link ({shown(str(shared[0]))}), a file that is also"
            " elsewhere; remove it to run the job"
        )


class JobContext:
    """What job code gets in the process that owns the workspace: the workspace, its job, ways
    to report, and the executor its work runs on (`run_work`)."""

    def __init__(self, ws: Workspace, job: Job, executor: Executor | None = None) -> None:
        self.ws = ws
        self.job = job
        self.dir = job_dir(ws, job.id)
        _check_no_links(ws, self.dir)
        self.dir.mkdir(parents=True, exist_ok=True)
        self.cancel_requested = False
        self._events = open(self.dir / "events.jsonl", "a", encoding="utf-8")  # noqa: SIM115
        self._last_db = 0.0
        if executor is None:
            executor = InProcess()
        self.executor = executor

    def progress(self, step: int, total: int, *, force: bool = False, **metrics: Any) -> None:
        step = min(int(step), int(total))  # a run that ended part of a rollout past its steps
        now = time.monotonic()
        if force or now - self._last_db > 0.5:  # the row first: a runner it no longer names stops
            self.report(step=int(step), total=int(total), metrics=metrics)
            self._last_db = now
        event = {"time": time.time(), "step": int(step), "total": int(total), "metrics": metrics}
        self._events.write(json.dumps(event) + "\n")
        self._events.flush()

    def report(self, **fields: Any) -> None:
        """Write `fields` to the job's row while it is this runner's; else stop the work. A row
        removed (SQLite may give its id to a new job), marked failed, or naming another runner
        (resumed meanwhile, its pid changed outside Primer) is not this runner's to write: what
        it would store would belong to no job, or be one of two runners' on one folder."""
        mine = update_job(self.ws, self.job.id, created_at=self.job.created_at, runner=os.getpid(), **fields)
        if not mine:
            raise PrimerError(
                f"job {self.job.id}'s row no longer names this process as its runner (removed, marked"
                " failed or resumed by another command, or changed outside Primer): its work stops"
                " here, and nothing more of it is stored"
            )

    def check_owned(self) -> None:
        """Raise unless the job's row is still this runner's (`report`): asked before a result
        is stored."""
        self.report(error="")

    def check_cancel(self) -> None:
        if self.cancel_requested:
            raise Cancelled

    def close(self) -> None:
        self._events.close()
