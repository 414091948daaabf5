"""Which executor a job's work runs on: in the job's own process, or on Ray."""

from core.jobs.work import Executor, InProcess


def executor_for(backend: str, ray_address: str = "", ray_cpus: int = 0) -> Executor:
    if backend == "ray":
        from core.jobs.ray_backend import RayExecutor

        return RayExecutor(ray_address, ray_cpus)
    return InProcess()
