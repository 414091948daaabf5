"""A goal's discriminator on an episode's steps, computed in a process of its own.

The label screen shows the goal's probability along the episode. Computed in the app's own
process, the first one imported torch there: 2-3 s with the interpreter held, so the screens
froze, and the label screen beside a PPO job opened in 0.4-1.4 s instead of 0.1 s while it
did (measured). `ProbabilityWorker` is forked from the fork server the preview workers come
from (`core.feedback.preview_worker`), which has imported torch already in its own process;
`Probabilities` is the computation itself, which the worker runs and which a process that
cannot start workers runs in place.
"""

import contextlib
import threading
from multiprocessing.connection import Connection
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from core.common.errors import PrimerError
from core.feedback.preview_worker import answer, silence_stdio, start_worker
from core.store.workspace import Workspace

if TYPE_CHECKING:
    from core.learn.discriminator import Discriminator


class Probabilities:
    """The goal's discriminator of a version on observations (and actions), in this process;
    the last one loaded is kept."""

    def __init__(self, ws: Workspace) -> None:
        self.ws = ws
        self._disc: Discriminator | None = None

    def probs(self, goal: str, version: int, obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """p(goal) per step; PrimerError when the discriminator cannot be read."""
        # Here, not at the top: the app imports this module, and torch only in the worker.
        from core.learn.discriminator import Discriminator, get_discriminator_info

        info = get_discriminator_info(self.ws, goal, version)
        if self._disc is None or self._disc.info.id != info.id:
            self._disc = Discriminator(self.ws, info)
        if self._disc.features == "obs+action":
            return self._disc.prob(obs[:-1], actions)
        return self._disc.prob(obs)


def _serve(root: str, conn: Connection, silent: bool) -> None:
    if silent:
        silence_stdio()
    import torch

    torch.set_num_threads(1)
    ws = Workspace.open(Path(root))
    here = Probabilities(ws)
    conn.send(("ready",))
    while True:
        try:
            msg = conn.recv()
        except EOFError:  # the app ended, however it ended
            break
        if msg[0] != "probs":
            break
        _, goal, version, obs, actions = msg
        try:
            conn.send(("done", np.asarray(here.probs(goal, version, obs, actions), dtype=np.float64)))
        except PrimerError as exc:
            conn.send(("refused", str(exc)))
        except Exception as exc:  # reported to the caller, who raises it
            conn.send(("error", f"{type(exc).__name__}: {exc}"))
    ws.close()


class ProbabilityWorker:
    """`Probabilities` in a worker process; one request at a time, from any thread."""

    def __init__(self, root: Path) -> None:
        self.conn, self.proc = start_worker(_serve, str(root))
        self._lock = threading.Lock()
        msg = answer(self.conn, self.proc)
        if msg[0] != "ready":
            raise RuntimeError(f"the probability worker failed to start: {msg}")

    def probs(self, goal: str, version: int, obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """As `Probabilities.probs`; RuntimeError or EOFError when the worker failed or died."""
        with self._lock:
            self.conn.send(("probs", goal, version, obs, actions))
            kind, *payload = answer(self.conn, self.proc)
        if kind == "refused":
            raise PrimerError(payload[0])
        if kind != "done":
            raise RuntimeError(f"the probability worker failed: {payload[0] if payload else kind}")
        out: np.ndarray = payload[0]
        return out

    def close(self) -> None:
        with contextlib.suppress(BrokenPipeError, OSError):
            self.conn.send(("stop",))
        self.proc.join(timeout=2)
        if self.proc.is_alive():
            self.proc.kill()
        self.conn.close()


class GoalProbabilities:
    """`Probabilities` in a `ProbabilityWorker`, started on first use; in this process where no
    worker can start, or once it has died. For any thread."""

    def __init__(self, ws: Workspace) -> None:
        self.ws = ws
        self.worker: ProbabilityWorker | None = None
        self._here: Probabilities | None = None
        self._lock = threading.Lock()

    def probs(self, goal: str, version: int, obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
        with self._lock:
            if self.worker is None and self._here is None:
                try:
                    self.worker = ProbabilityWorker(self.ws.root)
                except Exception:  # no processes here: torch in this process instead
                    self._here = Probabilities(self.ws)
            worker = self.worker
        if worker is not None:
            try:
                return worker.probs(goal, version, obs, actions)
            except (RuntimeError, EOFError, OSError):  # it died: this process from now on
                with self._lock:
                    self.worker = None
        with self._lock:
            self._here = self._here or Probabilities(self.ws)
            here = self._here
        return here.probs(goal, version, obs, actions)

    def close(self) -> None:
        if self.worker is not None:
            self.worker.close()
