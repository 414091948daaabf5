"""Training jobs: a typed spec in a row of the workspace, a process that runs it, JSON-lines
progress and checkpoints in its folder.

- `record`: the job row and folder; `spec`: typed specs stored as JSON;
- `queue`: submit, start under the workspace's slots, cancel, resume, wait;
- `settings`: where jobs run and how many at once (`primer config`);
- `context` and `work`: what running job code reports through, and the units of work it
  hands to an executor (`InProcess`, or `ray_backend.RayExecutor`);
- `runner`: the process of one job; `kinds`: one module per job kind, with its spec, its
  submit function (every check before anything is queued) and its code.
"""

from core.jobs.queue import (
    Launcher,
    ProcessLauncher,
    cancel_job,
    default_launcher,
    enqueue,
    pump,
    reconcile,
    resume_job,
    wait_job,
)
from core.jobs.record import (
    TERMINAL,
    Job,
    create_job,
    get_job,
    job_dir,
    list_jobs,
    read_event_log,
    read_events,
    update_job,
)

__all__ = [
    "TERMINAL",
    "Job",
    "Launcher",
    "ProcessLauncher",
    "cancel_job",
    "create_job",
    "default_launcher",
    "enqueue",
    "get_job",
    "job_dir",
    "list_jobs",
    "pump",
    "read_event_log",
    "read_events",
    "reconcile",
    "resume_job",
    "update_job",
    "wait_job",
]
