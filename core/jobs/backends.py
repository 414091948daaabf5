"""Where a job's work runs: a backend per name, each one object of the `Backend` protocol.

A backend gives a job its executor, lets a command that starts many jobs share one cluster,
says how many seeds of a comparison run side by side, and describes itself in a line. `local`
runs the work in the job's own process; `ray` (`core.jobs.ray_backend`) as Ray tasks. Adding a
backend is a module with one such object and its entry in `BACKENDS`.
"""

import contextlib
from collections.abc import Iterator
from typing import Protocol

from core.common.errors import PrimerError
from core.jobs.ray_backend import RAY
from core.jobs.settings import BACKEND_NAMES, JobSettings
from core.jobs.work import Executor, InProcess


class Backend(Protocol):
    name: str

    def executor(self, settings: JobSettings) -> Executor:
        """What runs a job's units of work, in the job's process."""
        ...

    def cluster(self, settings: JobSettings) -> contextlib.AbstractContextManager[None]:
        """Around a command that starts many jobs: what they share while it runs."""
        ...

    def seeds_at_once(self, settings: JobSettings, seeds: int) -> int:
        """How many seeds of a comparison run side by side unless told."""
        ...

    def describe(self, settings: JobSettings) -> str:
        """Where the work runs, in words ("locally", "on Ray (a local cluster)")."""
        ...


class LocalBackend:
    name = "local"

    def executor(self, settings: JobSettings) -> Executor:
        return InProcess()

    @contextlib.contextmanager
    def cluster(self, settings: JobSettings) -> Iterator[None]:
        yield

    def seeds_at_once(self, settings: JobSettings, seeds: int) -> int:
        return 1  # the jobs of one seed already keep the workspace's slots busy

    def describe(self, settings: JobSettings) -> str:
        return "locally"


BACKENDS: dict[str, Backend] = {b.name: b for b in (LocalBackend(), RAY)}
if tuple(BACKENDS) != BACKEND_NAMES:
    raise RuntimeError(f"the backends {tuple(BACKENDS)} are not the settings' {BACKEND_NAMES}")


def backend_named(name: str) -> Backend:
    if name not in BACKENDS:
        raise PrimerError(f"unknown backend {name!r}; known: {', '.join(BACKENDS)}")
    return BACKENDS[name]


def backend_for(settings: JobSettings) -> Backend:
    return backend_named(settings.backend)


def executor_for(backend: str, settings: JobSettings) -> Executor:
    """The executor of a job stored with `backend` (the settings may have changed since)."""
    return backend_named(backend).executor(settings)
