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


def session_group_niceness() -> int | None:
    """This process's scheduling group's niceness, or None where it has none: no autogroup
    support, or a task group that is not a session's (the kernel then shows an empty file,
    as in containers that place processes in cgroups of their own)."""
    try:
        text = AUTOGROUP.read_text()
    except OSError:
        return None
    head, sep, tail = text.rpartition(" nice ")
    if not sep or not head.startswith("/autogroup-"):
        return None
    try:
        return int(tail)
    except ValueError:
        return None


def run_behind_people() -> None:
    """Lower this process's priority to `JOB_NICENESS`, and its session's scheduling group's
    when it leads that session alone (never another session's, never raised). Where
    niceness does not exist or cannot change, the job runs as it is."""
    with contextlib.suppress(AttributeError, OSError):
        now = os.nice(0)
        if now < JOB_NICENESS:
            os.nice(JOB_NICENESS - now)
    with contextlib.suppress(AttributeError, OSError):
        # Only a session leader: a job run inside a person's session (a test, a debugger) would
        # otherwise lower the person's shell and everything in it.
        if os.getsid(0) == os.getpid():
            group_nice = session_group_niceness()
            if group_nice is not None and group_nice < JOB_NICENESS:
                AUTOGROUP.write_text(str(JOB_NICENESS))
