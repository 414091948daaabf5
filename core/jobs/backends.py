"""Where a job's work runs: a backend per name, each one object of the `Backend` protocol.

A backend gives a job its executor, lets a command that starts many jobs share one cluster,
says how many seeds of a comparison run side by side, describes itself in a line, and declares
its own options (`BackendOption`), which the workspace's settings store by
`<backend>_<option>` (`ray_address`) and the CLI offers as flags. `local` runs the work in the
job's own process; `ray` (`core.jobs.ray_backend`) as Ray tasks. Adding a backend is a module
with one such object and its entry in `BACKENDS`.
"""

import contextlib
from collections.abc import Iterator

from core.common.errors import PrimerError
from core.jobs.backend_protocol import Backend, BackendOption, Options
from core.jobs.ray_backend import RAY
from core.jobs.work import Executor, InProcess


class LocalBackend:
    name = "local"
    about = "in the job's own process"
    options: tuple[BackendOption, ...] = ()

    def executor(self, options: Options) -> Executor:
        return InProcess()

    @contextlib.contextmanager
    def cluster(self, options: Options) -> Iterator[Options]:
        yield {}

    def seeds_at_once(self, seeds: int) -> int:
        return 1  # the jobs of one seed already keep the workspace's slots busy

    def describe(self, options: Options) -> str:
        return "locally"


BACKENDS: dict[str, Backend] = {b.name: b for b in (LocalBackend(), RAY)}
BACKEND_NAMES = tuple(BACKENDS)


def backend_named(name: str) -> Backend:
    if name not in BACKENDS:
        raise PrimerError(f"unknown backend {name!r}; known: {', '.join(BACKENDS)}")
    return BACKENDS[name]


def option_key(backend: Backend, option: BackendOption) -> str:
    """How the settings, `primer config` and its flags name a backend's option."""
    return f"{backend.name}_{option.name}"


def all_options() -> dict[str, tuple[Backend, BackendOption]]:
    """Every backend's options by their settings' names."""
    return {option_key(b, o): (b, o) for b in BACKENDS.values() for o in b.options}
