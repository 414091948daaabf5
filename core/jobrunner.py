"""The process that runs one job: `python -m core.jobrunner WORKSPACE JOB_ID`.

It reports progress as JSON lines and in the job row, checkpoints through the
job's own code, turns SIGTERM into a clean cancel, and records how the job
ended. Whatever happens, it pumps the queue on the way out.
"""

import json
import signal
import sys
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

from core.jobs import Job, get_job, job_dir, pump, update_job
from core.workspace import Workspace


class Cancelled(Exception):
    """Raised by job code that noticed a cancel request between two units of work."""


class JobContext:
    """What job code gets: the workspace, its job, and ways to report."""

    def __init__(self, ws: Workspace, job: Job) -> None:
        self.ws = ws
        self.job = job
        self.dir = job_dir(ws, job.id)
        self.dir.mkdir(parents=True, exist_ok=True)
        self.cancel_requested = False
        self._events = open(self.dir / "events.jsonl", "a", encoding="utf-8")  # noqa: SIM115
        self._last_db = 0.0

    def progress(self, step: int, total: int, *, force: bool = False, **metrics: Any) -> None:
        event = {"time": time.time(), "step": int(step), "total": int(total), "metrics": metrics}
        self._events.write(json.dumps(event) + "\n")
        self._events.flush()
        now = time.monotonic()
        if force or now - self._last_db > 0.5:
            update_job(self.ws, self.job.id, step=int(step), total=int(total), metrics=metrics)
            self._last_db = now

    def check_cancel(self) -> None:
        if self.cancel_requested:
            raise Cancelled

    def close(self) -> None:
        self._events.close()


Runner = Callable[[JobContext], dict[str, Any]]


def runners() -> dict[str, Runner]:
    from core.discriminator_job import run_discriminator_job
    from core.preference_job import run_preference_job
    from core.primitive_job import run_ppo_job

    return {"discriminator": run_discriminator_job, "ppo": run_ppo_job, "preference": run_preference_job}


def main(root: str, job_id: int) -> int:
    import torch

    torch.set_num_threads(1)  # small MLPs: one thread is fastest, and jobs run side by side
    ws = Workspace.open(Path(root))
    job = get_job(ws, job_id)
    ctx = JobContext(ws, job)

    def on_term(signum: int, frame: Any) -> None:
        ctx.cancel_requested = True

    signal.signal(signal.SIGTERM, on_term)
    try:
        result = runners()[job.kind](ctx)
        state = "cancelled" if ctx.cancel_requested else "done"
        update_job(ws, job_id, state=state, result=result, finished_at=time.time())
        code = 0
    except Cancelled:
        update_job(ws, job_id, state="cancelled", finished_at=time.time())
        code = 0
    except Exception as exc:  # the job failed; keep its story in the row and the log
        update_job(
            ws,
            job_id,
            state="failed",
            finished_at=time.time(),
            error=f"{type(exc).__name__}: {exc}\n{traceback.format_exc()}",
        )
        code = 1
    finally:
        ctx.close()
    pump(ws)
    ws.close()
    return code


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], int(sys.argv[2])))
