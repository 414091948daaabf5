"""Units of a job's work and the executors they run on.

A job kind splits what it computes into `Work`: a module-level function and its arguments,
which need no workspace (the process that owns the workspace gathers the inputs and commits
the outputs), a checkpoint folder of its own and a share of the job's steps. `InProcess`
runs the units one after another in the job's process; `core.jobs.ray_backend.RayExecutor`
runs them as Ray tasks side by side. A unit reports through a `WorkContext` either way, so
the same seeds give the same models on both.
"""

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, TypeVar

from core.jobs.record import Job


class JobHandle(Protocol):
    """What an executor needs of the job it runs work for (`core.jobs.context.JobContext`)."""

    job: Job
    dir: Path
    """The job's folder."""
    cancel_requested: bool

    def progress(self, step: int, total: int, *, force: bool = False, **metrics: Any) -> None: ...


class WorkContext(Protocol):
    """What a unit of work gets wherever it runs."""

    dir: Path
    """Its checkpoint folder: holds the last checkpoint when the job is resumed."""
    logs: Path
    """Where its TensorBoard logs go (they end up in the job's `tensorboard` folder)."""

    def progress(self, step: int, *, force: bool = False, **metrics: Any) -> None:
        """Its own steps done so far (of `Work.steps`) and the latest metrics."""
        ...

    @property
    def cancel_requested(self) -> bool: ...

    def saved(self) -> None:
        """A checkpoint was written in `dir` (a remote unit sends it home)."""
        ...


@dataclass(frozen=True)
class Work:
    """One unit of a job's work."""

    fn: Callable[..., Any]
    """Called as `fn(work_context, *args)`; module level, its arguments and result picklable."""
    args: tuple[Any, ...]
    folder: str
    """Its checkpoint folder in the job's folder (`jobs/ID/FOLDER`)."""
    steps: int
    """Its share of the job's total steps."""
    cpus: int = 1
    """CPUs it asks of a Ray cluster."""


class Actor(Protocol):
    """A long-lived unit of work (a PPO learner kept across rounds): its methods run where it
    lives, one call at a time, reporting through its `WorkContext`."""

    def call(self, method: str, *args: Any) -> Any: ...

    def close(self) -> None: ...


class Executor(Protocol):
    name: str

    def actor(
        self,
        ctx: JobHandle,
        cls: type,
        args: tuple[Any, ...],
        folder: str,
        steps: int,
        cpus: int,
        offset: int = 0,
    ) -> Actor:
        """`cls(work_context, *args)` made where this executor runs work; its progress counts
        from `offset` of the job's `steps` (a job's later learners go on from the earlier ones')."""
        ...

    def run(self, ctx: JobHandle, works: list[Work]) -> list[Any]:
        """Run every unit; their results in order. Progress is the sum over units."""
        ...

    def where(self) -> str:
        """Where the work ran, in words (for the job's row)."""
        ...

    def close(self) -> None: ...


class _LocalWork:
    def __init__(self, ctx: JobHandle, folder: str, offset: int, grand_total: int) -> None:
        self.ctx, self.offset, self.grand_total = ctx, offset, grand_total
        self.dir = ctx.dir / folder
        self.logs = ctx.dir / "tensorboard"

    def progress(self, step: int, *, force: bool = False, **metrics: Any) -> None:
        self.ctx.progress(self.offset + step, self.grand_total, force=force, **metrics)

    @property
    def cancel_requested(self) -> bool:
        return self.ctx.cancel_requested

    def saved(self) -> None:
        return None


class _LocalActor:
    def __init__(self, obj: Any) -> None:
        self.obj = obj

    def call(self, method: str, *args: Any) -> Any:
        return getattr(self.obj, method)(*args)

    def close(self) -> None:
        self.obj = None


class InProcess:
    """Every unit in the job's own process, one after another."""

    name = "local"

    def actor(
        self,
        ctx: JobHandle,
        cls: type,
        args: tuple[Any, ...],
        folder: str,
        steps: int,
        cpus: int,
        offset: int = 0,
    ) -> Actor:
        return _LocalActor(cls(_LocalWork(ctx, folder, offset, steps), *args))

    def run(self, ctx: JobHandle, works: list[Work]) -> list[Any]:
        grand_total = sum(w.steps for w in works)
        results, offset = [], 0
        for work in works:
            w = _LocalWork(ctx, work.folder, offset, grand_total)
            results.append(work.fn(w, *work.args))
            offset += work.steps
            if ctx.cancel_requested:
                break  # the units after a cancel never start
        return results

    def where(self) -> str:
        import os
        import socket

        return f"pid {os.getpid()} on {socket.gethostname()}"

    def close(self) -> None:
        return None


def pack_dir(path: Path) -> dict[str, bytes]:
    """Every file under `path` by its relative name (a checkpoint to send elsewhere)."""
    if not path.is_dir():
        return {}
    return {str(p.relative_to(path)): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file()}


def unpack_dir(files: dict[str, bytes], path: Path) -> None:
    """Write `files` under `path`, each atomically; names that would leave `path` are refused."""
    from core.common.errors import PrimerError
    from core.common.fileio import write_bytes_atomic

    root = path.resolve()
    for rel, data in files.items():
        target = (path / rel).resolve()
        if root not in target.parents:
            raise PrimerError(f"a returned checkpoint names a file outside its folder: {rel!r}")
        target.parent.mkdir(parents=True, exist_ok=True)
        write_bytes_atomic(target, data)


T = TypeVar("T")


def load_shipped(files: dict[str, bytes], load: Callable[[Path], T]) -> T:
    """A model sent with a unit as its folder's files: written to a temporary folder and
    loaded from there by `load` (which must read everything it needs before returning)."""
    import tempfile

    with tempfile.TemporaryDirectory(prefix="primer-model-") as tmp:
        unpack_dir(files, Path(tmp))
        return load(Path(tmp))


def replace_dir(files: dict[str, bytes], path: Path) -> None:
    """Make `path` hold exactly `files`: written beside it, then swapped in, so a crash leaves
    the old checkpoint or the new one."""
    import shutil

    new, old = path.with_name(path.name + ".new"), path.with_name(path.name + ".old")
    shutil.rmtree(new, ignore_errors=True)
    new.mkdir(parents=True)
    unpack_dir(files, new)
    if path.exists():
        shutil.rmtree(old, ignore_errors=True)
        path.rename(old)
    new.rename(path)
    shutil.rmtree(old, ignore_errors=True)


def rng_state() -> tuple[Any, Any, Any]:
    """The process-wide random states (Python's, NumPy's, torch's) that PPO draws from."""
    import random

    import numpy as np
    import torch

    return random.getstate(), np.random.get_state(), torch.get_rng_state()


def set_rng_state(state: tuple[Any, Any, Any]) -> None:
    import random

    import numpy as np
    import torch

    random.setstate(state[0])
    np.random.set_state(state[1])
    torch.set_rng_state(state[2])


class keep_rng:
    """Leave the process-wide random states as they were: code that builds a model to look at
    it (SB3 seeds them on construction) must not change what the training beside it draws."""

    def __enter__(self) -> None:
        self.state = rng_state()

    def __exit__(self, *exc: object) -> None:
        set_rng_state(self.state)
