"""Previews spread over worker processes: each owns some menu items and their envs.

Box2D stepping and the policies' forward passes hold the GIL, so threads would
not overlap; processes do. Workers are spawned (not forked: the caller may be
a threaded TUI), load their primitives once, and between requests build spare
envs at the states the next decision may start from (`PreviewRunner.work`).
"""

import contextlib
import multiprocessing as mp
import os
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

import numpy as np

from core.previews import MenuItem, PreviewRunner, Segment


def _serve(root: str, menu: list[dict[str, Any]], items: list[int], conn: Connection) -> None:
    import torch

    torch.set_num_threads(1)
    from core.workspace import Workspace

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
        workers = max(1, min(workers, len(menu)))
        self.assign = [list(range(w, len(menu), workers)) for w in range(workers)]
        ctx = mp.get_context("spawn")
        self.conns: list[Connection] = []
        self.procs: list[Any] = []
        for items in self.assign:
            parent, child = ctx.Pipe()
            p = ctx.Process(
                target=_serve, args=(str(root), [m.to_json() for m in menu], items, child), daemon=True
            )
            p.start()
            child.close()
            self.conns.append(parent)
            self.procs.append(p)
        for c in self.conns:
            msg = c.recv()
            if msg[0] != "ready":
                raise RuntimeError(f"preview worker failed to start: {msg}")

    def run(
        self, seed: int, prefix: np.ndarray, steps: int, rng_seeds: list[int], thumb_width: int | None = None
    ) -> list[Segment]:
        for c in self.conns:
            c.send(("run", seed, prefix, steps, rng_seeds, thumb_width))
        out: list[Segment | None] = [None] * len(self.menu)
        error = None
        for c, items in zip(self.conns, self.assign, strict=True):
            kind, payload = c.recv()
            if kind == "error":
                error = payload
                continue
            for i, seg in zip(items, payload, strict=True):
                out[i] = seg
        if error:
            from core.errors import PrimerError

            raise PrimerError(f"a preview failed: {error}")
        return [s for s in out if s is not None]

    def prefetch(self, states: list[tuple[int, np.ndarray]]) -> None:
        for c in self.conns:
            c.send(("prefetch", states))

    def close(self) -> None:
        for c in self.conns:
            with contextlib.suppress(BrokenPipeError, OSError):
                c.send(("stop",))
        for p in self.procs:
            p.join(timeout=5)
            if p.is_alive():
                p.kill()
        for c in self.conns:
            c.close()
