"""Jobs' work as Ray tasks (`primer config --backend ray`).

The job's own process stays the only one that opens the workspace: it gathers each unit's
inputs, starts the units as Ray tasks with the CPUs they ask for, and turns what they send
back (progress, checkpoints, results) into the job's row, events and files. A unit runs in a
temporary folder of its worker, so a worker needs no shared filesystem. A cancel reaches the
units through a small actor they poll; a worker or node that dies fails the job, which
`primer job resume` continues from the last checkpoint a unit sent home.
"""

import contextlib
import os
import shutil
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from core.common.errors import PrimerError
from core.common.text import quoted
from core.jobs.backend_protocol import BackendOption, Options
from core.jobs.work import JobHandle, Work, pack_dir, replace_dir, rng_state, set_rng_state, unpack_dir

INSTALL = "the Ray backend needs Ray: pip install 'primer[ray]' (or pip install 'ray>=2.60')"


def import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise PrimerError(INSTALL) from None
    return ray


def connect(address: str = "", cpus: int = 0) -> Any:
    """Join the cluster at `address`, or (empty) start a local one with `cpus`."""
    ray = import_ray()
    if ray.is_initialized():
        return ray
    kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False, "configure_logging": False}
    if address:
        check_reachable(address)
    try:
        if address:
            ray.init(address=address, **kwargs)
        else:
            ray.init(num_cpus=cpus or os.cpu_count() or 1, **kwargs)
    except Exception as exc:  # Ray raises ConnectionError, RuntimeError, ValueError ...
        where = f"the Ray cluster at {address}" if address else "a local Ray cluster"
        raise PrimerError(f"could not start or join {where}: {exc}") from None
    return ray


def address_of(options: Options) -> str:
    """The cluster a job joins: the option (a command's `--address` or the workspace's setting),
    else `RAY_ADDRESS`; empty: a local cluster."""
    return str(options["address"]) or os.environ.get("RAY_ADDRESS", "")


@contextlib.contextmanager
def one_cluster(options: Options) -> Iterator[Options]:
    """For a command that starts many jobs on Ray with no cluster named: one local cluster in
    this process, which every job it starts joins (its address is what the jobs run with),
    ended with the command. Without it each job would start a cluster of its own (seconds
    each), and jobs side by side would each think they own every core."""
    if address_of(options):
        yield {}
        return
    ray = connect("", int(options["cpus"]))
    try:
        yield {"address": ray.get_runtime_context().gcs_address}
    finally:
        ray.shutdown()


def address_form(address: str) -> tuple[str, int]:
    """HOST and PORT of `HOST:PORT` or `ray://HOST:PORT` (a port from 1 to 65535)."""
    host, _, port = address.removeprefix("ray://").rpartition(":")
    if not host or not (port.isascii() and port.isdigit() and 1 <= int(port) <= 65535):
        raise PrimerError(
            "a Ray address is HOST:PORT or ray://HOST:PORT (a port from 1 to 65535),"
            f" not {quoted(address, 80)}"
        )
    return host, int(port)


def check_address(address: str) -> None:
    """The form of the `address` option: empty (none), `auto`, or an address."""
    if address not in ("", "auto"):
        address_form(address)


def check_reachable(address: str, timeout: float = 5.0) -> None:
    """Refuse an address nothing answers at now (Ray itself waits a minute or more)."""
    import socket

    if address == "auto":
        return  # Ray finds a cluster started on this machine
    host, port = address_form(address)
    try:
        socket.create_connection((host, port), timeout=timeout).close()
    except OSError as exc:
        raise PrimerError(
            f"could not start or join the Ray cluster at {address}: nothing answers there"
            f" ({exc.strerror or exc})"
        ) from None


class _Channel:
    """Events from the units to the job's process, and the cancel flag the other way."""

    def __init__(self) -> None:
        self.events: list[tuple[int, str, Any]] = []
        self.cancel = False

    def put(self, index: int, what: str, payload: Any) -> None:
        self.events.append((index, what, payload))

    def drain(self) -> list[tuple[int, str, Any]]:
        out, self.events = self.events, []
        return out

    def request_cancel(self) -> None:
        self.cancel = True

    def cancelled(self) -> bool:
        return self.cancel


class _RemoteWork:
    """A unit's `WorkContext` in a Ray worker."""

    def __init__(self, channel: Any, index: int, directory: Path, logs: Path) -> None:
        self.channel, self.index, self.dir, self.logs = channel, index, directory, logs
        self._cancel = False
        self._checked = 0.0

    def progress(self, step: int, *, force: bool = False, **metrics: Any) -> None:
        self.channel.put.remote(self.index, "progress", {"step": int(step), "metrics": metrics})

    @property
    def cancel_requested(self) -> bool:
        now = time.monotonic()
        if not self._cancel and now - self._checked > 0.5:
            import ray

            self._cancel = bool(ray.get(self.channel.cancelled.remote()))
            self._checked = now
        return self._cancel

    def saved(self) -> None:
        self.channel.put.remote(self.index, "checkpoint", pack_dir(self.dir))


def _node() -> str:
    """This worker's host and Ray node (two nodes may share a host)."""
    import socket

    import ray

    return f"{socket.gethostname()}/{ray.get_runtime_context().get_node_id()[:6]}"


def _run_unit(fn: Any, args: tuple[Any, ...], index: int, files: dict[str, bytes], channel: Any) -> Any:
    """A unit in a Ray worker: its checkpoint unpacked in a folder of its own, then `fn`; the
    result and the final checkpoint go back."""
    import torch

    torch.set_num_threads(1)  # as in a local job: small MLPs, and units side by side
    root = Path(tempfile.mkdtemp(prefix="primer-work-"))
    try:
        unpack_dir(files, root / "work")
        result = fn(_RemoteWork(channel, index, root / "work", root / "tensorboard"), *args)
        return result, pack_dir(root / "work"), pack_dir(root / "tensorboard"), _node()
    finally:
        shutil.rmtree(root, ignore_errors=True)


class _ActorHost:
    """Hosts a job's actor in a Ray worker. Each call carries the job process's random states
    in and out, so a learner kept across rounds draws what it would draw in one process (the
    job refits its reward model between rounds, which reseeds torch)."""

    def __init__(self, channel: Any) -> None:
        import torch

        torch.set_num_threads(1)
        self.dir = Path(tempfile.mkdtemp(prefix="primer-actor-"))
        self.w = _RemoteWork(channel, 0, self.dir / "work", self.dir / "tensorboard")
        self.w.dir.mkdir()
        self.obj: Any = None

    def call(self, method: str, state: Any, args: tuple[Any, ...], cls: Any = None) -> Any:

        set_rng_state(state)
        result = None
        if method == "__init__":
            self.obj = cls(self.w, *args)
        else:
            result = getattr(self.obj, method)(*args)
        return result, rng_state(), _node()

    def close(self) -> dict[str, bytes]:
        """Its TensorBoard logs, as it goes."""
        logs = pack_dir(self.dir / "tensorboard")
        shutil.rmtree(self.dir, ignore_errors=True)
        return logs


class _RayActor:
    def __init__(
        self,
        executor: "RayExecutor",
        ctx: JobHandle,
        cls: type,
        args: tuple[Any, ...],
        steps: int,
        cpus: int,
        offset: int = 0,
    ) -> None:
        ray = executor.ray
        self.executor, self.ctx, self.steps, self.offset = executor, ctx, steps, offset
        self.channel = ray.remote(num_cpus=0)(_Channel).remote()
        self.host = ray.remote(_ActorHost).options(num_cpus=cpus, max_restarts=0).remote(self.channel)
        executor.units += 1
        self._call("__init__", args, cls)

    def call(self, method: str, *args: Any) -> Any:
        return self._call(method, args)

    def _call(self, method: str, args: tuple[Any, ...], cls: Any = None) -> Any:

        ray, ctx = self.executor.ray, self.ctx
        ref = self.host.call.remote(method, rng_state(), args, cls)
        pending, cancel_sent, steps = [ref], False, [0]
        try:
            while pending:
                _, pending = ray.wait(pending, num_returns=1, timeout=0.25)
                self._deliver(ray.get(self.channel.drain.remote()), steps)
                if ctx.cancel_requested and not cancel_sent:
                    self.channel.request_cancel.remote()
                    cancel_sent = True
            self._deliver(ray.get(self.channel.drain.remote()), steps)
            result, state, host = ray.get(ref)
        except ray.exceptions.RayError as exc:
            raise PrimerError(
                f"the Ray worker running this job died ({type(exc).__name__}); `primer job resume "
                f"{ctx.job.id}` continues after its last finished round"
            ) from None
        set_rng_state(state)
        self.executor.hosts.add(host)
        return result

    def _deliver(self, events: list[Any], steps: list[int]) -> None:
        for _, what, payload in events:
            if what == "progress":
                self.ctx.progress(self.offset + payload["step"], self.steps, **payload["metrics"])

    def close(self) -> None:
        with contextlib.suppress(Exception):  # a dead actor has nothing left to send
            unpack_dir(
                self.executor.ray.get(self.host.close.remote(), timeout=30), self.ctx.dir / "tensorboard"
            )
        self.executor.ray.kill(self.host)


class RayExecutor:
    name = "ray"

    def actor(
        self,
        ctx: JobHandle,
        cls: type,
        args: tuple[Any, ...],
        folder: str,
        steps: int,
        cpus: int,
        offset: int = 0,
    ) -> Any:
        return _RayActor(self, ctx, cls, args, steps, cpus, offset)

    def __init__(self, address: str = "", cpus: int = 0) -> None:
        self.ray = connect(address, cpus)
        self.address = address
        self.hosts: set[str] = set()
        self.units = 0

    def run(self, ctx: JobHandle, works: list[Work]) -> list[Any]:
        ray = self.ray
        channel = ray.remote(num_cpus=0)(_Channel).remote()
        remote = ray.remote(_run_unit)
        refs = [
            remote.options(num_cpus=w.cpus, max_retries=0).remote(
                w.fn, w.args, i, pack_dir(ctx.dir / w.folder), channel
            )
            for i, w in enumerate(works)
        ]
        index = {ref: i for i, ref in enumerate(refs)}
        self.units += len(works)
        steps = [0] * len(works)
        total = sum(w.steps for w in works)
        results: list[Any] = [None] * len(works)
        pending, cancel_sent = list(refs), False
        try:
            while pending:
                ready, pending = ray.wait(pending, num_returns=1, timeout=0.25)
                self._deliver(ctx, works, ray.get(channel.drain.remote()), steps, total)
                for ref in ready:
                    result, files, logs, host = ray.get(ref)
                    i = index[ref]
                    replace_dir(files, ctx.dir / works[i].folder)
                    unpack_dir(logs, ctx.dir / "tensorboard")
                    results[i] = result
                    self.hosts.add(host)
                if ctx.cancel_requested and not cancel_sent:
                    channel.request_cancel.remote()  # the units checkpoint and return
                    cancel_sent = True
            self._deliver(ctx, works, ray.get(channel.drain.remote()), steps, total)
        except ray.exceptions.RayError as exc:
            for ref in pending:
                ray.cancel(ref, force=True)
            self._deliver_quietly(ctx, works, channel, steps, total)
            raise PrimerError(
                f"a Ray worker running this job died ({type(exc).__name__}); `primer job resume "
                f"{ctx.job.id}` runs it again, from the last checkpoint it sent if it sent one"
            ) from None
        return results

    def _deliver(
        self, ctx: JobHandle, works: list[Work], events: list[Any], steps: list[int], total: int
    ) -> None:
        for i, what, payload in events:
            if what == "checkpoint":
                replace_dir(payload, ctx.dir / works[i].folder)
            else:
                steps[i] = payload["step"]
                ctx.progress(sum(steps), total, **payload["metrics"])

    def _deliver_quietly(
        self, ctx: JobHandle, works: list[Work], channel: Any, steps: list[int], total: int
    ) -> None:
        try:
            self._deliver(ctx, works, self.ray.get(channel.drain.remote(), timeout=5), steps, total)
        except Exception:  # the channel may have died with the node; what arrived is kept
            return

    def where(self) -> str:
        if not self.hosts:
            return f"cluster at {self.address}" if self.address else "a local cluster"
        nodes = ", ".join(sorted(self.hosts))
        return f"{self.units} task{'s' * (self.units != 1)} on {nodes}"

    def close(self) -> None:
        return None


class RayBackend:
    """Jobs' work as Ray tasks and actors, on a local cluster or the one at the address."""

    name = "ray"
    about = "as Ray tasks, on a local cluster or the one at the address"
    options: tuple[BackendOption, ...] = (
        BackendOption(
            "address",
            "",
            'the Ray cluster to join ("ray://host:10001" or "host:6379"); none: $RAY_ADDRESS,'
            " else a local cluster",
            flag="--address",
            form=check_address,
        ),
        BackendOption("cpus", 0, "CPUs of a local Ray cluster (0: every core)"),
    )

    def executor(self, options: Options) -> "RayExecutor":
        return RayExecutor(address_of(options), int(options["cpus"]))

    def cluster(self, options: Options) -> contextlib.AbstractContextManager[Options]:
        return one_cluster(options)

    def seeds_at_once(self, seeds: int) -> int:
        return seeds  # Ray shares the cores out among them

    def describe(self, options: Options) -> str:
        return f"on Ray ({options['address'] or 'a local cluster'})"


RAY = RayBackend()
