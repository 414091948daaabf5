"""Drive the app inside tmux as a person would, and time what they would see.

Used by the tmux smoke test and the key-to-frame latency benchmark. A sample is
the wall time from `tmux send-keys` until `capture-pane` shows the new step, so
it includes tmux itself and the polling (a few ms); it is an upper bound.
"""

import os
import re
import shlex
import shutil
import statistics
import subprocess
import time
from collections.abc import Sequence

STEP = re.compile(r"step (\d+)/(\d+)")


def alive(pid: int) -> bool:
    """Whether `pid` runs (a zombie, ended but not yet reaped, does not)."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return False


def children(pid: int) -> list[int]:
    """The processes `pid` started that still run."""
    found = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True, check=False)
    return [int(p) for p in found.stdout.split() if p.isdigit() and alive(int(p))]


def available() -> bool:
    return shutil.which("tmux") is not None


class TmuxSession:
    """One detached tmux session running `command` at a fixed size."""

    def __init__(
        self,
        command: Sequence[str],
        width: int = 120,
        height: int = 40,
        name: str | None = None,
        env: dict[str, str] | None = None,
    ) -> None:
        self.name = name or f"primer-probe-{os.getpid()}-{time.monotonic_ns()}"
        # Keep the pane open after the app exits so its last screen can be read. COLUMNS and
        # LINES the caller has (test runners set them) are not passed on unless `env` sets them.
        settings = [f"{k}={v}" for k, v in (env or {}).items()]
        script = (
            shlex.join(["env", "-u", "COLUMNS", "-u", "LINES", *settings, *command])
            + "; echo PRIMER-EXIT=$?; sleep 600"
        )
        size = ["-x", str(width), "-y", str(height)]
        subprocess.run(["tmux", "new-session", "-d", "-s", self.name, *size, "sleep 600"], check=True)
        # A detached session may still get the server's default size: fix it, then start the app.
        subprocess.run(["tmux", "resize-window", "-t", self.name, *size], check=True)
        subprocess.run(["tmux", "respawn-pane", "-k", "-t", self.name, script], check=True)

    def capture(self) -> str:
        return subprocess.run(
            ["tmux", "capture-pane", "-p", "-t", self.name],
            capture_output=True,
            text=True,
            check=False,
        ).stdout

    def title(self) -> str:
        """The pane's title, which programs in it can set (OSC 2, and APC strings in tmux)."""
        return subprocess.run(
            ["tmux", "display-message", "-p", "-t", self.name, "#{pane_title}"],
            capture_output=True,
            text=True,
            check=False,
        ).stdout.strip()

    def send(self, *keys: str) -> None:
        subprocess.run(["tmux", "send-keys", "-t", self.name, *keys], check=True)

    def wait_for(self, pattern: str, timeout: float = 30.0, settled: float = 0.0) -> str:
        """The screen once `pattern` appears on it; with `settled`, once it still does that many
        seconds later (tmux can be read while a frame is half written: its top new, its bottom
        still the last frame's)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            screen = self.capture()
            if re.search(pattern, screen):
                if not settled:
                    return screen
                time.sleep(settled)
                screen = self.capture()
                if re.search(pattern, screen):
                    return screen
            time.sleep(0.02)
        raise TimeoutError(f"{pattern!r} never appeared; screen was:\n{self.capture()}")

    def wait_for_cells(self, cell: str, more_than: int, timeout: float = 30.0) -> str:
        """The screen once it shows more than `more_than` of `cell` (pictures as half-block
        cells are painted a frame or more after the status line that names them)."""
        deadline = time.monotonic() + timeout
        screen = self.capture()
        while screen.count(cell) <= more_than:
            if time.monotonic() > deadline:
                raise TimeoutError(f"{more_than} {cell!r} cells never appeared; screen was:\n{screen}")
            time.sleep(0.05)
            screen = self.capture()
        return screen

    def step(self) -> int:
        m = STEP.search(self.capture())
        return int(m.group(1)) if m else -1

    def app_pid(self) -> int:
        """The process the pane runs the command in (the shell's child)."""
        shell = subprocess.run(
            ["tmux", "display-message", "-p", "-t", self.name, "#{pane_pid}"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
        pids = children(int(shell)) if shell.isdigit() else []
        if not pids:
            raise RuntimeError(f"nothing runs in tmux session {self.name}")
        return min(pids)

    def close(self) -> None:
        subprocess.run(["tmux", "kill-session", "-t", self.name], capture_output=True, check=False)

    def __enter__(self) -> "TmuxSession":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def key_to_frame_latency(
    session: TmuxSession, presses: int = 30, warm: int = 40, timeout: float = 10.0
) -> dict[str, float]:
    """Step through `warm` frames to fill the cache, go back, then time `presses` Right keys.

    Every press must show its step within `timeout` seconds (else TimeoutError), so a
    result means every key was handled and its frame drawn, however slow the machine.
    """
    session.wait_for(r"step 0/")
    for _ in range(warm):
        session.send("Right")
        time.sleep(0.03)
    time.sleep(1.5)
    session.send("Home")
    session.wait_for(r"step 0/")
    time.sleep(0.3)
    samples = []
    for i in range(1, presses + 1):
        t0 = time.perf_counter()
        session.send("Right")
        while session.step() != i:
            if time.perf_counter() - t0 > timeout:
                raise TimeoutError(f"step {i} never appeared; screen was:\n{session.capture()}")
        samples.append(time.perf_counter() - t0)
    samples.sort()
    return {
        "presses": float(len(samples)),
        "median_ms": 1000 * statistics.median(samples),
        "p90_ms": 1000 * samples[int(0.9 * (len(samples) - 1))],
        "max_ms": 1000 * samples[-1],
    }
