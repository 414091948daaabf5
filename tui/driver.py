"""Textual's terminal driver, made to end when the terminal hangs up.

When an SSH session drops or a tmux pane is killed, writes to the terminal fail (EIO). Textual's
writer thread dies on the first such failure, and the app's exit then waits forever to hand that
thread its last write: the app never ends, and its preview workers live on (seen after `tmux
kill-session` on a demonstration). Here a failed write marks the terminal gone and later writes
are dropped, so a hang-up ends the app as `q` does.

A hang-up can also go unseen: the input thread reads end-of-file from a dead terminal at full
speed, and an app that writes nothing meanwhile never fails a write. So a watchdog looks at the
terminal every second; once it is gone it asks the app to end, and ends the process itself
(and its worker processes) if the app has not ended a few seconds later.

Its input is parsed by `PasteSafeParser`, which keeps a bracketed paste one bounded event.
"""

import asyncio
import contextlib
import multiprocessing
import os
import shutil
import termios
import threading
from typing import IO, Any

from textual.drivers import linux_driver
from textual.drivers.linux_driver import LinuxDriver

from tui.paste import PasteSafeParser

GRACE = 8.0
"""Seconds the app has to end on its own once its terminal is gone."""
HANGUP_EXIT = 129
"""The exit code of a process ended by SIGHUP (128 + 1), as a shell reports it."""


class Terminal:
    """The file the driver writes to; after the first failed write, writes go nowhere."""

    def __init__(self, file: IO[str]) -> None:
        self._file = file
        self.gone = False

    def write(self, text: str) -> int:
        if not self.gone:
            try:
                return self._file.write(text)
            except OSError:
                self.gone = True
        return len(text)

    def flush(self) -> None:
        if not self.gone:
            try:
                self._file.flush()
            except OSError:
                self.gone = True

    def fileno(self) -> int:
        return self._file.fileno()

    def __getattr__(self, name: str) -> Any:
        return getattr(self._file, name)


class HangupSafeDriver(LinuxDriver):
    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._terminal = Terminal(self._file)  # type: ignore[arg-type]
        self._file = self._terminal  # type: ignore[assignment]
        self._watching = threading.Event()

    def run_input_thread(self) -> None:
        # Textual's input thread builds its parser by this name; this driver's parses pastes safely.
        setattr(linux_driver, "XTermParser", PasteSafeParser)  # noqa: B010 (not an exported name)
        super().run_input_thread()

    def start_application_mode(self) -> None:
        super().start_application_mode()  # type: ignore[no-untyped-call]
        if not self._watching.is_set():
            self._watching.set()
            loop = asyncio.get_running_loop()
            threading.Thread(target=self._watch, args=(loop,), name="primer-hangup", daemon=True).start()

    def _watch(self, loop: asyncio.AbstractEventLoop) -> None:
        while not self._terminal_gone():
            if loop.is_closed():
                return
            threading.Event().wait(1.0)
        self._terminal.gone = True
        try:
            loop.call_soon_threadsafe(self._app.exit)
        except RuntimeError:  # the loop has closed: the app is ending already
            return
        end_within(GRACE, HANGUP_EXIT, wait=True)

    def _terminal_gone(self) -> bool:
        if self._terminal.gone:
            return True
        try:
            termios.tcgetattr(self._terminal.fileno())
        except (termios.error, OSError, ValueError):
            return True
        return False


RESTORE = "\x1b[?1049l\x1b[?25h\x1b[?1000l\x1b[?1002l\x1b[?1003l\x1b[?1006l\x1b[?2004l"
"""What gives a terminal back after a forced end: the main screen, the cursor, no mouse reports,
no bracketed paste (Textual's own exit does this, when it gets that far)."""
_ending = threading.Lock()


def end_within(seconds: float, code: int, wait: bool = False) -> None:
    """End this process `seconds` from now unless it has ended by then: a thread that never
    returns (a user's kit hanging in a worker) must not keep a quit app alive. Its worker
    processes end with it, and the terminal is given back. `wait`: in this thread, else in a
    daemon thread of its own (started once)."""
    if not wait:
        if _ending.acquire(blocking=False):
            threading.Thread(
                target=end_within, args=(seconds, code, True), name="primer-end", daemon=True
            ).start()
        return
    threading.Event().wait(seconds)
    for child in multiprocessing.active_children():  # the preview workers end with it
        child.terminate()
    remove_multiprocessing_folder()
    with contextlib.suppress(OSError):
        os.write(2, RESTORE.encode())
    os._exit(code)


def remove_multiprocessing_folder() -> None:
    """`os._exit` skips multiprocessing's own clean-up, which removes its folder in /tmp (the
    preview workers' forkserver socket): removed here, as the process is about to end."""
    tempdir = getattr(multiprocessing.current_process(), "_config", {}).get("tempdir")
    if isinstance(tempdir, str) and os.path.basename(tempdir).startswith("pymp-"):
        shutil.rmtree(tempdir, ignore_errors=True)
