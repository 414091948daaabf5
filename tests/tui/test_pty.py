"""The app on a bare pseudo-terminal, whose window size is 0x0 until someone sets it (a serial
console, some SSH clients before their first resize)."""

import fcntl
import os
import select
import signal
import struct
import subprocess
import sys
import termios
import time
from pathlib import Path

import pytest


def _app_on(tty: int, ws_path: Path) -> subprocess.Popen[bytes]:
    """`primer tui` with `tty` as its terminal, sized by the terminal alone."""
    env = {k: v for k, v in os.environ.items() if k not in ("COLUMNS", "LINES")} | {"TERM": "xterm-256color"}
    return subprocess.Popen(
        [sys.executable, "-m", "core", "tui", "-w", str(ws_path)],
        stdin=tty,
        stdout=tty,
        stderr=tty,
        env=env,
        start_new_session=True,
    )


@pytest.mark.parametrize(("rows_cols", "sig"), [((0, 0), signal.SIGTERM), ((24, 80), signal.SIGINT)])
def test_a_bare_terminal_draws_and_ends_cleanly(
    ws_path: Path, rows_cols: tuple[int, int], sig: signal.Signals
) -> None:
    """0x0, and 24x80 with no pixel size (the app then asks the terminal, which never answers);
    ended by a `kill` and by an interrupt sent to it (`kill -INT`: its own Ctrl+C is a key)."""
    master, slave = os.openpty()
    rows, cols = rows_cols
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", rows, cols, 0, 0))
    assert os.get_terminal_size(slave) == os.terminal_size((cols, rows))
    proc = _app_on(slave, ws_path)
    os.close(slave)
    seen = b""
    try:
        deadline = time.monotonic() + 60
        while b"episodes" not in seen and proc.poll() is None and time.monotonic() < deadline:
            if select.select([master], [], [], 0.2)[0]:
                try:
                    seen += os.read(master, 65536)
                except OSError:
                    break
        assert b"episodes" in seen, seen[-2000:]
        proc.send_signal(sig)
        deadline = time.monotonic() + 30
        while proc.poll() is None and time.monotonic() < deadline:
            if select.select([master], [], [], 0.2)[0]:
                try:
                    seen += os.read(master, 65536)
                except OSError:
                    break
        assert proc.wait(5) == 128 + sig  # ended cleanly, and a shell can tell why
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        os.close(master)
    assert b"Traceback" not in seen and b"Error" not in seen, seen[-2000:]


def test_a_window_too_large_to_draw_is_refused_and_growing_into_one_is_drawn_in_part(ws_path: Path) -> None:
    """5000x5000 at the start: one line and exit 2 at once. 24x80 grown to 5000x5000: the app
    goes on (drawn in its top-left 2000x1000: `test_small_terminal`), instead of drawing 25 million cells."""
    for start in ((5000, 5000), (24, 80)):
        master, slave = os.openpty()
        fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", *start, 0, 0))
        proc = _app_on(slave, ws_path)
        seen = b""
        grown_at = None
        try:
            deadline = time.monotonic() + 60
            while proc.poll() is None and time.monotonic() < deadline:
                if start == (24, 80) and b"episodes" in seen and grown_at is None:
                    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 5000, 5000, 0, 0))
                    os.killpg(proc.pid, signal.SIGWINCH)
                    grown_at = time.monotonic()
                if grown_at is not None and time.monotonic() - grown_at > 8:
                    pages = int(Path(f"/proc/{proc.pid}/statm").read_text().split()[1])
                    assert pages * os.sysconf("SC_PAGE_SIZE") < 2**30  # a full draw took 400 MB and more
                    proc.send_signal(signal.SIGTERM)
                    grown_at = float("inf")
                if select.select([master], [], [], 0.05)[0]:
                    try:
                        seen += os.read(master, 1 << 20)
                    except OSError:
                        break
            code = proc.wait(5)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
            os.close(slave)
            os.close(master)
        if start == (5000, 5000):
            said = b"primer: error: the terminal is 5000x5000 cells; the app draws in at most 2000x1000"
            assert code == 2 and said in seen, seen[-2000:]
        else:
            assert code == 128 + signal.SIGTERM and grown_at == float("inf"), seen[
                -2000:
            ]  # ended by the signal
        assert b"Traceback" not in seen
