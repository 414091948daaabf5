"""The terminal driver survives a terminal that hangs up (writes failing with EIO)."""

import io
import os
import threading
from pathlib import Path

import pytest
from textual.drivers._writer_thread import MAX_QUEUED_WRITES, WriterThread

from tui.driver import Terminal


class HungUp(io.StringIO):
    def write(self, text: str) -> int:
        raise OSError(5, "Input/output error")


def stops_within(writer: WriterThread, writes: int, seconds: float) -> bool:
    """Whether `writes` writes and then the writer's stop all return within `seconds`."""
    done = threading.Event()

    def go() -> None:
        for _ in range(writes):
            writer.write("frame")
        writer.stop()
        done.set()

    threading.Thread(target=go, daemon=True).start()
    return done.wait(seconds)


def test_writes_after_a_hang_up_are_dropped_and_the_writer_stops() -> None:
    terminal = Terminal(HungUp())
    writer = WriterThread(terminal)  # type: ignore[arg-type]
    writer.start()
    assert stops_within(writer, 3 * MAX_QUEUED_WRITES, 5.0)
    assert terminal.gone


@pytest.mark.filterwarnings("ignore::pytest.PytestUnhandledThreadExceptionWarning")
def test_without_it_the_writer_dies_and_stopping_waits_forever() -> None:
    """Why the driver has it: Textual's writer thread ends on the first failed write, the queue
    fills, and the app's exit blocks handing it the last write."""
    writer = WriterThread(HungUp())
    writer.start()
    assert not stops_within(writer, 3 * MAX_QUEUED_WRITES, 2.0)


def test_a_terminal_gone_unseen_ends_the_app_then_the_process(monkeypatch: pytest.MonkeyPatch) -> None:
    """A hang-up no write has met (an idle app reading end-of-file): the watchdog asks the app
    to end, and ends the process itself if the app has not ended within the grace period."""
    import asyncio
    import os
    import pty

    import tui.driver as driver

    master, slave = pty.openpty()
    exits: list[str] = []

    class App:
        def exit(self) -> None:
            exits.append("app")

    watcher = object.__new__(driver.HangupSafeDriver)
    watcher._terminal = Terminal(os.fdopen(slave, "w"))  # type: ignore[arg-type]
    watcher._app = App()  # type: ignore[assignment]
    loop = asyncio.new_event_loop()
    threading.Thread(target=loop.run_forever, daemon=True).start()
    monkeypatch.setattr(driver, "GRACE", 0.2)
    ended = threading.Event()
    monkeypatch.setattr(driver.os, "_exit", lambda code: (exits.append(f"process {code}"), ended.set()))
    monkeypatch.setattr(driver, "remove_multiprocessing_folder", lambda: None)  # this process lives on
    thread = threading.Thread(target=watcher._watch, args=(loop,), daemon=True)
    thread.start()
    thread.join(1.5)
    assert thread.is_alive() and exits == []  # the terminal is there: it only watches
    os.close(master)  # the terminal hangs up
    assert ended.wait(5.0)
    assert exits == ["app", "process 129"]
    loop.call_soon_threadsafe(loop.stop)


def test_a_quit_app_whose_thread_never_returns_still_ends(monkeypatch: pytest.MonkeyPatch) -> None:
    """`end_within`: the process ends after the grace, giving the terminal back first."""
    import os

    import tui.driver as driver

    ended: list[int] = []
    written: list[bytes] = []
    removed: list[bool] = []
    monkeypatch.setattr(driver.os, "_exit", ended.append)
    monkeypatch.setattr(driver.os, "write", lambda fd, data: written.append(data) or len(data))
    monkeypatch.setattr(driver, "remove_multiprocessing_folder", lambda: removed.append(True))
    driver.end_within(0.05, 7, wait=True)
    assert ended == [7] and written and b"\x1b[?1049l" in written[0] and removed == [True]
    assert os.getpid()  # still here: `_exit` was the stand-in


def test_a_forced_end_leaves_no_multiprocessing_folder(tmp_path: Path) -> None:
    """Run in a process of its own: the folder removed is that process's."""
    import subprocess
    import sys

    code = (
        "import multiprocessing.util as u, os, sys\n"
        "from tui.driver import remove_multiprocessing_folder\n"
        "d = u.get_temp_dir(); assert os.path.isdir(d)\n"
        "remove_multiprocessing_folder(); print(d, os.path.exists(d))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
        env={**os.environ, "TMPDIR": str(tmp_path)},
        cwd=Path(__file__).resolve().parents[2],
    )
    folder, exists = done.stdout.split()
    assert folder.startswith(str(tmp_path)) and exists == "False"
