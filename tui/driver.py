"""Textual's terminal driver, made to end when the terminal hangs up.

When an SSH session drops or a tmux pane is killed, writes to the terminal fail (EIO). Textual's
writer thread dies on the first such failure, and the app's exit then waits forever to hand that
thread its last write: the app never ends, and its preview workers live on (seen after `tmux
kill-session` on a demonstration). Here a failed write marks the terminal gone and later writes
are dropped, so a hang-up ends the app as `q` does.
"""

from typing import IO, Any

from textual.drivers.linux_driver import LinuxDriver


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
        self._file = Terminal(self._file)  # type: ignore[arg-type,assignment]
