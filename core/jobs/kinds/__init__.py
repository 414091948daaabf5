"""The job kinds, by the name stored in a job's row: each a typed spec, the checks its submit
function makes before anything is queued, and the code that runs it."""

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from core.errors import PrimerError
from core.jobs.queue import resume_job
from core.jobs.record import TRAINING_KINDS, Job, get_job

if TYPE_CHECKING:
    from core.jobs.context import JobContext
    from core.jobs.spec import JobSpec
    from core.workspace import Workspace


@dataclass(frozen=True)
class JobKind:
    name: str
    spec: "type[JobSpec]"
    run: "Callable[[JobContext, Any], dict[str, Any]]"
    """Runs a job of this kind in the process that owns the workspace; its result for the row."""


def kinds() -> dict[str, JobKind]:
    # Imported on use: the kinds pull in torch and SB3, which listing jobs does not need.
    from core.jobs.kinds import discriminator, goal_primitive, reward_primitive

    return {k.name: k for k in (discriminator.KIND, goal_primitive.KIND, reward_primitive.KIND)}


def kind_of(name: str) -> JobKind:
    known = kinds()
    if name not in known:
        raise PrimerError(f"unknown job kind {name!r}; known: {', '.join(sorted(known))}")
    return known[name]


def spec_of(job: "Job") -> "JobSpec":
    """A job's stored spec read back into its kind's type."""
    return kind_of(job.kind).spec.from_json(job.config)


def resume_checked(ws: "Workspace", job_id: int) -> Job:
    """`resume_job` once the stored spec reads back as its kind's, bounds and all (a row changed
    outside Primer to 4.6e18 steps is refused in one line before anything is queued), and once
    the primitive a training job makes is still free: a primitive given its name since would
    otherwise be met only at the end of the run."""
    job = get_job(ws, job_id)
    spec_of(job)
    if job.kind in TRAINING_KINDS and job.state in ("failed", "cancelled"):
        from core.primitives import check_free_name  # SB3: not for the CLI's listings and help

        try:
            check_free_name(ws, job.name)
        except PrimerError as exc:
            raise PrimerError(f"job {job_id} cannot be resumed: {exc}") from None
    return resume_job(ws, job_id)
