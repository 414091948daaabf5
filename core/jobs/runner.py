"""The process that runs one job: `python -m core.jobs.runner WORKSPACE JOB_ID`.

It reads the job's spec back into its kind's type, runs it with the executor of the job's
backend (its work in this process, or as Ray tasks), reports progress as JSON lines and in the
job row, turns SIGTERM into a clean cancel, and records how the job ended. Whatever happens,
it pumps the queue on the way out.
"""

import os
import signal
import sqlite3
import sys
import time
import traceback
from pathlib import Path
from typing import Any

from core.common.errors import PrimerError
from core.jobs.context import Cancelled, JobContext
from core.jobs.priority import run_behind_people
from core.jobs.queue import pump
from core.jobs.record import get_job, update_job
from core.jobs.registry import kind_of
from core.jobs.settings import executor_for, job_settings
from core.jobs.work import Executor
from core.store.workspace import SET_ASIDE, Workspace

_EARLY_CANCEL: list[int] = []


def capture_early_cancel() -> None:
    """A cancel that arrives while the job is still starting (torch and SB3 take seconds to
    import) is kept for later instead of killing the process."""
    _EARLY_CANCEL.clear()
    signal.signal(signal.SIGTERM, lambda signum, frame: _EARLY_CANCEL.append(signum))


capture_early_cancel()


def main(root: str, job_id: int) -> int:
    run_behind_people()
    import torch

    torch.set_num_threads(1)  # small MLPs: one thread is fastest, and jobs run side by side
    try:
        ws = Workspace.open(Path(root))
        job = get_job(ws, job_id)
    except PrimerError as exc:
        return failed_at_start(Path(root), job_id, exc)
    cancel = {"requested": bool(_EARLY_CANCEL)}

    def on_term(signum: int, frame: Any) -> None:
        cancel["requested"] = True
        if ctx is not None:
            ctx.cancel_requested = True

    ctx: JobContext | None = None
    # Its row while it is this runner's: never another job's given its id, nor one resumed by
    # another runner or marked failed meanwhile (`JobContext.report`).
    mine: dict[str, Any] = {"created_at": job.created_at, "runner": os.getpid()}
    signal.signal(signal.SIGTERM, on_term)
    executor: Executor | None = None
    try:
        kind = kind_of(job.kind)
        spec = kind.spec.from_json(job.config)
        settings = job_settings(ws)  # with the options its command carried
        executor = executor_for(job.backend, settings)
        signal.signal(signal.SIGTERM, on_term)  # again: joining Ray installs a handler that kills
        ctx = JobContext(ws, job, executor)
        ctx.cancel_requested = cancel["requested"]
        ctx.report(place=executor.where())  # stops here if the row no longer names this runner
        result = kind.run(ctx, spec).to_json()
        if SET_ASIDE:  # folders no row named, where this job's models went: said in its row and log
            result["set_aside"] = [f"{moved} -> {to}" for moved, to in SET_ASIDE]
            moved_all = "; ".join(result["set_aside"])
            print(f"moved files no row refers to under orphans/: {moved_all}", file=sys.stderr)
        state = "cancelled" if ctx.cancel_requested else "done"
        update_job(
            ws,
            job_id,
            **mine,
            state=state,
            result=result,
            finished_at=time.time(),
            place=executor.where(),
        )
        code = 0
    except Cancelled:
        update_job(
            ws,
            job_id,
            **mine,
            state="cancelled",
            finished_at=time.time(),
            place=where(executor),
        )
        code = 0
    except PrimerError as exc:  # a failure the job explains itself (bad spec, a worker died)
        update_job(
            ws,
            job_id,
            **mine,
            state="failed",
            finished_at=time.time(),
            place=where(executor),
            error=str(exc),
        )
        code = 1
    except Exception as exc:  # the job failed; keep its story in the row and the log
        update_job(
            ws,
            job_id,
            **mine,
            state="failed",
            finished_at=time.time(),
            place=where(executor),
            error=f"{type(exc).__name__}: {exc}\n{traceback.format_exc()}",
        )
        code = 1
    finally:
        if ctx is not None:
            ctx.close()
        if executor is not None:
            executor.close()
    pump(ws)
    ws.close()
    return code


def failed_at_start(root: Path, job_id: int, exc: PrimerError) -> int:
    """The workspace refused as the runner opened it (a row another program damaged, say): the
    reason goes in the log and, as far as the row can be written, in this job's own row, where
    it would otherwise read as a process that died."""
    print(f"primer: {exc}", file=sys.stderr)
    try:
        with Workspace.open(root, check_types=False) as ws:
            now = time.time()
            update_job(ws, job_id, runner=os.getpid(), state="failed", finished_at=now, error=str(exc))
    except (PrimerError, OSError, sqlite3.Error):
        pass  # the log above keeps the reason; the row says its process ended
    return 1


def where(executor: Executor | None) -> str:
    """Where the job ran, for its row: nowhere when it failed before its backend started (a
    place left from an earlier run would say it ran there)."""
    if executor is None:
        return ""
    try:
        return executor.where()
    except Exception:  # a backend that failed may not say where it is: the row is written anyway
        return ""


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], int(sys.argv[2])))
