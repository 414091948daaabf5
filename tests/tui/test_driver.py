"""The terminal driver survives a terminal that hangs up (writes failing with EIO)."""

import io
import threading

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
