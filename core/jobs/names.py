"""Names of new primitives: free of stored primitives and of the jobs that are training one."""

from core.common.errors import PrimerError
from core.jobs.record import TRAINING_KINDS, list_jobs
from core.learn.primitives import check_new_primitive
from core.store.workspace import Workspace


def check_free_name(ws: Workspace, name: str) -> None:
    """A new primitive's name: valid, not taken, and no queued or running job is training one."""
    check_new_primitive(ws, name)
    if any(
        j.name == name and j.kind in TRAINING_KINDS and j.state in ("queued", "running")
        for j in list_jobs(ws)
    ):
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
