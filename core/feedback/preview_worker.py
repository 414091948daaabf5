"""Previews spread over worker processes: each owns some menu items and their envs.

Box2D stepping and the policies' forward passes hold the GIL, so threads would
not overlap; processes do. Workers are forked from a fork server (not from the
caller, which may be a threaded TUI), load their primitives once, and between requests build spare
envs at the states the next decision may start from (`PreviewRunner.work`).

Inside a running Textual app `sys.stderr` is the app's stand-in, whose `fileno()`
is -1. multiprocessing hands that number to the resource tracker it starts on the
first spawn, and the spawn fails ("bad value(s) in fds_to_keep"); so the pool
starts the tracker itself with a stderr that has a real descriptor, and its
workers write nowhere, since the terminal belongs to the app. `sys.stderr` is one
for the whole process, so that swap is held only around starting the tracker and
the fork server, under a lock: two threads swapping it at once could leave it
pointing at a closed file.
"""

import contextlib
import multiprocessing as mp
import os
import sys
import threading
from collections.abc import Callable, Iterator
from multiprocessing import forkserver, resource_tracker
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

import numpy as np

from core.feedback.previews import PreviewRunner
from core.store.comparisons import Segment
from core.store.demonstrations import MenuItem


def has_real_stderr() -> bool:
    try:
        return sys.stderr is not None and sys.stderr.fileno() >= 0
    except (AttributeError, OSError, ValueError):
        return False


_STDERR_SWAP = threading.Lock()


@contextlib.contextmanager
def _real_stderr() -> Iterator[None]:
    """`sys.stderr` with a valid descriptor while the helpers start (os.devnull if it has none)."""
    with _STDERR_SWAP:
        if has_real_stderr():
            yield
            return
        with open(os.devnull, "w") as devnull, contextlib.redirect_stderr(devnull):
            yield


def start_helpers() -> None:
    """The resource tracker and the fork server: the two processes that read `sys.stderr`."""
    with _real_stderr():
        resource_tracker.ensure_running()
        forkserver.ensure_running()


def silence_stdio() -> None:
    """Point this process's descriptors 1 and 2 at os.devnull (errors go back through the pipe)."""
    fd = os.open(os.devnull, os.O_WRONLY)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    os.close(fd)


PRELOAD = [
    "torch",
    "torch._dynamo",
    "stable_baselines3",
    "gymnasium",
    "core.feedback.previews",
    "core.feedback.prob_worker",
    "core.learn.discriminator",
    "core.learn.primitives",
]
"""What the fork server imports once, so that each worker it forks (preview workers, the label
screen's probability worker) starts warm. torch._dynamo:
SB3 builds an Adam optimizer for every policy it loads, and torch imports it for the first
one, 3-4 s (measured)."""


def fork_context() -> Any:
    """Workers are forked from a fork server: a fresh process (safe to start from a threaded
    TUI) that imports torch, SB3 and the envs once, so a demonstration's workers start in a
    fraction of a second instead of importing all of it each (4-8 s on 2 cores)."""
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(PRELOAD)
    return ctx


def warm_up() -> None:
    """Start the fork server now (it imports for a few seconds in its own process), so that
    the next pool starts warm; it ends with this process."""
    fork_context()
    start_helpers()


def start_worker(target: Callable[..., None], *args: Any) -> tuple[Connection, Any]:
    """A worker process forked from the fork server, running `target(*args, conn, silent)`:
    the pipe's other end, and whether its output must go nowhere (someone else, the app, owns
    the terminal). Returns this end of the pipe and the process, which says "ready" first."""
    ctx = fork_context()
    silent = not has_real_stderr()
    start_helpers()
    parent, child = ctx.Pipe()
    proc = ctx.Process(target=target, args=(*args, child, silent), daemon=True)
    proc.start()
    child.close()
    return parent, proc


def _serve(
    root: str, menu: list[dict[str, Any]], items: list[int], conn: Connection, silent: bool = False
) -> None:
    if silent:
        silence_stdio()
    import torch

    torch.set_num_threads(1)
    from core.store.workspace import Workspace

    ws = Workspace.open(Path(root))
    runner = PreviewRunner(ws, [MenuItem.from_json(m) for m in menu], items)
    conn.send(("ready", os.getpid()))
    while True:
        # Idle: build spare envs, checking for a request between each one.
        while not conn.poll(0 if runner.has_pending else None):
            if not runner.work():
                break
        try:
            msg = conn.recv()
        except EOFError:
            break
        if msg[0] == "stop":
            break
        if msg[0] == "prefetch":
            runner.prefetch(msg[1])
        elif msg[0] == "run":
            _, seed, prefix, steps, rng_seeds, width = msg
            try:
                conn.send(("done", runner.run(seed, prefix, steps, rng_seeds, width)))
            except Exception as exc:  # reported to the caller, who raises it
                conn.send(("error", f"{type(exc).__name__}: {exc}"))
    runner.close()
    ws.close()


class PreviewPool:
    """`PreviewRunner`'s interface over `workers` processes (menu items dealt round-robin)."""

    def __init__(self, root: Path, menu: list[MenuItem], workers: int = 2) -> None:
        self.menu = menu
        # One exchange on the pipes at a time: two threads asking at once (keys in a burst each
        # start previews) would read each other's answers, out of step.
        self._lock = threading.Lock()
        workers = max(1, min(workers, len(menu)))
        self.assign = [list(range(w, len(menu), workers)) for w in range(workers)]
        self.conns: list[Connection] = []
        self.procs: list[Any] = []
        for items in self.assign:
            conn, proc = start_worker(_serve, str(root), [m.to_json() for m in menu], items)
            self.conns.append(conn)
            self.procs.append(proc)
        for c, p in zip(self.conns, self.procs, strict=True):
            msg = answer(c, p)
            if msg[0] != "ready":
                raise RuntimeError(f"preview worker failed to start: {msg}")

    def run(
        self, seed: int, prefix: np.ndarray, steps: int, rng_seeds: list[int], thumb_width: int | None = None
    ) -> list[Segment]:
        out: list[Segment | None] = [None] * len(self.menu)
        error = None
        with self._lock:
            for c in self.conns:
                c.send(("run", seed, prefix, steps, rng_seeds, thumb_width))
            for c, p, items in zip(self.conns, self.procs, self.assign, strict=True):
                kind, payload = answer(c, p)
                if kind == "error":
                    error = payload
                    continue
                for i, seg in zip(items, payload, strict=True):
                    out[i] = seg
        if error:
            from core.common.errors import PrimerError

            raise PrimerError(f"a preview failed: {error}")
        return [s for s in out if s is not None]

    def prefetch(self, states: list[tuple[int, np.ndarray]]) -> None:
        with self._lock:
            for c in self.conns:
                c.send(("prefetch", states))

    def close(self) -> None:
        # After an exchange under way (a stop sent in its middle is read as its answer), but
        # never waiting on one for long: the workers are killed below if they do not stop.
        held = self._lock.acquire(timeout=5)
        try:
            for c in self.conns:
                with contextlib.suppress(BrokenPipeError, OSError):
                    c.send(("stop",))
        finally:
            if held:
                self._lock.release()
        for p in self.procs:
            p.join(timeout=5)
            if p.is_alive():
                p.kill()
        for c in self.conns:
            c.close()


def answer(conn: Connection, proc: Any) -> Any:
    """The worker's next message; EOFError once it has died (a kill -9) without one: a pipe
    whose other end another process still holds would wait for ever."""
    from multiprocessing.connection import wait

    while conn not in wait([conn, proc.sentinel]):
        if not proc.is_alive():
            raise EOFError(f"preview worker {proc.pid} died (exit {proc.exitcode})")
    return conn.recv()
