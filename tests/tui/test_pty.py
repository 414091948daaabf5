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


@pytest.mark.parametrize("rows_cols", [(0, 0), (24, 80)])
def test_a_bare_terminal_draws_and_ends_cleanly(ws_path: Path, rows_cols: tuple[int, int]) -> None:
    """0x0, and 24x80 with no pixel size (the app then asks the terminal, which never answers)."""
    master, slave = os.openpty()
    rows, cols = rows_cols
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", rows, cols, 0, 0))
    assert os.get_terminal_size(slave) == os.terminal_size((cols, rows))
    env = {k: v for k, v in os.environ.items() if k not in ("COLUMNS", "LINES")} | {"TERM": "xterm-256color"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "core", "tui", "-w", str(ws_path)],
        stdin=slave,
        stdout=slave,
        stderr=slave,
        env=env,
        start_new_session=True,
    )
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
        proc.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + 30
        while proc.poll() is None and time.monotonic() < deadline:
            if select.select([master], [], [], 0.2)[0]:
                try:
                    seen += os.read(master, 65536)
                except OSError:
                    break
        assert proc.wait(5) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        os.close(master)
    assert b"Traceback" not in seen and b"Error" not in seen, seen[-2000:]
