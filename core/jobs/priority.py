"""Jobs run behind people: a job's process takes a lower CPU priority than the app and the
commands a person waits on, so that training beside the app leaves its screens quick; on an
otherwise idle machine it costs a job nothing.

Linux groups processes by session for scheduling (autogroup, on by default), and a process's
niceness counts only within its group. A job leads a session of its own, so its group's
niceness is lowered too: without that, a PPO job at niceness 10 still took a whole core from
the app's session (the label screen opened in 1.0-1.2 s beside it, measured)."""

import contextlib
import os
from pathlib import Path

JOB_NICENESS = 10
"""The niceness a job runs at (POSIX `nice`: 0 is a person's default, 19 the lowest)."""
AUTOGROUP = Path("/proc/self/autogroup")


def run_behind_people() -> None:
    """Lower this process's priority to `JOB_NICENESS`, and its session's scheduling group's
    when it leads that session alone (never another session's, never raised). Where
    niceness does not exist or cannot change, the job runs as it is."""
    with contextlib.suppress(AttributeError, OSError):
        now = os.nice(0)
        if now < JOB_NICENESS:
            os.nice(JOB_NICENESS - now)
    with contextlib.suppress(AttributeError, OSError, ValueError):
        # Only a session leader: a job run inside a person's session (a test, a debugger) would
        # otherwise lower the person's shell and everything in it.
        if os.getsid(0) == os.getpid() and AUTOGROUP.exists():
            group_nice = int(AUTOGROUP.read_text().split("nice")[-1])
            if group_nice < JOB_NICENESS:
                AUTOGROUP.write_text(str(JOB_NICENESS))
