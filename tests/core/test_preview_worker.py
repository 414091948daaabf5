"""The preview pool's stderr swap: one `sys.stderr` per process, shared by every thread."""

import io
import sys
import threading
import time
from typing import Any

from core.feedback import preview_worker


class _StandIn(io.StringIO):
    """Like Textual's stand-in for stderr inside an app: no descriptor."""

    def fileno(self) -> int:
        return -1


def test_threads_swapping_stderr_leave_it_as_it_was(monkeypatch: Any) -> None:
    stand_in = _StandIn()
    monkeypatch.setattr(sys, "stderr", stand_in)
    seen: list[int] = []

    def start() -> None:
        with preview_worker._real_stderr():
            seen.append(sys.stderr.fileno())
            time.sleep(0.01)  # overlap with the other threads if nothing keeps them apart

    threads = [threading.Thread(target=start) for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sys.stderr is stand_in
    assert len(seen) == 8 and all(fd >= 0 for fd in seen)
