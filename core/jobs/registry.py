"""The job kinds by the name stored in a job's row, found in `core.jobs.kinds`, and resuming a
job once its stored spec reads back as its kind's."""

import importlib
import pkgutil
from functools import cache

import core.jobs.kinds as kinds_package
from core.common.errors import PrimerError
from core.common.text import shown
from core.jobs.queue import reconcile, resume_job, the_job_seen
from core.jobs.record import Job, job_dir, list_jobs
from core.jobs.spec import JobKind, JobSpec
from core.store.workspace import Workspace


@cache
def kinds() -> dict[str, JobKind]:
    """Every module of `core.jobs.kinds` that declares a `KIND`, by its name. Found on use: the
    kinds pull in torch and SB3, which listing jobs does not need."""
    found: dict[str, JobKind] = {}
    for module in pkgutil.iter_modules(kinds_package.__path__, kinds_package.__name__ + "."):
        kind = getattr(importlib.import_module(module.name), "KIND", None)
        if isinstance(kind, JobKind):
            if kind.name in found:
                raise PrimerError(f"two job kinds are named {kind.name!r}")
            found[kind.name] = kind
    return found


def training_kinds() -> frozenset[str]:
    """The kinds whose jobs make a primitive (named as the job is)."""
    return frozenset(name for name, kind in kinds().items() if kind.makes_primitive)


def kind_of(name: str) -> JobKind:
    known = kinds()
    if name not in known:
        raise PrimerError(f"unknown job kind {name!r}; known: {', '.join(sorted(known))}")
    return known[name]


def spec_of(job: Job) -> JobSpec:
    """A job's stored spec read back into its kind's type."""
    return kind_of(job.kind).spec.from_json(job.config)


def resume_checked(ws: Workspace, job_id: int, created_at: float | None = None) -> Job:
    """`resume_job` once the stored spec reads back as its kind's, bounds and all (a row changed
    outside Primer to 4.6e18 steps is refused in one line before anything is queued), and once
    the primitive a training job makes is still free: a primitive given its name since would
    otherwise be met only at the end of the run."""
    reconcile(ws)  # a "running" job whose process is gone is failed first, and checked as one
    job = the_job_seen(ws, job_id, created_at, "resumed")
    spec = spec_of(job)
    if job.state in ("failed", "cancelled"):
        try:
            made = getattr(spec, "primitive", None)
            if made is not None and made != job.name:
                raise PrimerError(
                    f"its stored settings name the primitive {shown(repr(made), 80)}, its row"
                    f" {shown(repr(job.name), 80)} (changed outside Primer)"
                )
            if job.kind in training_kinds():
                check_free_name(ws, job.name)
            spec.check_inputs(ws)  # what it reads is still there (a reward model removed since)
            if checkpoints := spec.checkpoints():  # what it goes on from, read as its runs will
                from core.jobs.kinds.training import check_checkpoints  # SB3: only when resuming

                check_checkpoints(job_dir(ws, job_id), checkpoints)
        except PrimerError as exc:
            raise PrimerError(f"job {job_id} cannot be resumed: {exc}") from None
    return resume_job(ws, job_id)


def check_free_name(ws: Workspace, name: str) -> None:
    """A new primitive's name: valid, not taken, and no queued or running job is training one."""
    from core.learn.primitives import check_new_primitive  # SB3: not for the CLI's listings

    check_new_primitive(ws, name)
    training = training_kinds()
    live = [j for j in list_jobs(ws, []) if j.state in ("queued", "running")]
    if any(j.name == name and j.kind in training for j in live):
        raise PrimerError(f"a job is already training {name!r}")


def free_name(ws: Workspace, base: str) -> str:
    """`base`, or `base-2`, `base-3`, ...: the first name `check_free_name` accepts."""
    for k in range(1, 100):
        name = base if k == 1 else f"{base}-{k}"
        try:
            check_free_name(ws, name)
        except PrimerError:
            continue
        return name
    return base
