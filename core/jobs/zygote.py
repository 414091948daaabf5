"""Warm starts for job processes: one process that has imported torch, SB3 and the job kinds
forks each job from itself, so a job starts in milliseconds instead of the seconds a fresh
interpreter spends on those imports.

A process that starts jobs starts one zygote (`python -m core.jobs.zygote SOCKET`) on its
first job (that job starts the usual way while the zygote warms up), and asks it over a Unix
socket for the jobs after. It passes the socket to its jobs (`PRIMER_ZYGOTE`), so a finishing
job that starts the next queued one uses the same zygote. The zygote ends when the process that
started it exits (its stdin closes). A forked job is a process of its own: a session, stdio,
working folder and environment of its own, and it outlives the zygote as any job outlives the
command that started it. `PRIMER_ZYGOTE=off` starts every job as a fresh interpreter.
"""

import contextlib
import json
import os
import select
import signal
import socket
import sys
import time
from pathlib import Path
from typing import Any

from core.jobs.priority import run_behind_people
from core.jobs.zygote_client import comm_name, import_env

PRELOAD = (
    "torch",
    "torch._dynamo",
    "stable_baselines3",
    "core.jobs.runner",
    "core.jobs.kinds.discriminator",
    "core.jobs.kinds.goal_primitive",
    "core.jobs.kinds.reward_primitive",
)
"""What a job imports anyway (Ray is left out: it starts threads, and a process that has
started threads cannot be forked safely). torch._dynamo: torch imports it for the first
optimizer a process builds (every discriminator member's, every PPO policy's), 3-6 s a job
when each forked job did so itself; it starts no thread."""


# -- the client: in a process that starts jobs -----------------------------------------


# -- the zygote itself ------------------------------------------------------------------


def _check(request: Any) -> dict[str, Any]:
    """A request as the client sends it, or ValueError."""
    if not isinstance(request, dict):
        raise ValueError("not an object")
    kinds = {"root": str, "job": int, "stderr": str, "cwd": str, "env": dict}
    for key, kind in kinds.items():
        if not isinstance(request.get(key), kind) or isinstance(request.get(key), bool):
            raise ValueError(f"{key} missing or of the wrong type")
    if not all(isinstance(k, str) and isinstance(v, str) for k, v in request["env"].items()):
        raise ValueError("env holds names and values as strings")
    return request


def serve(path: str) -> dict[str, Any] | None:
    """Fork a job for each request until stdin closes. Returns in a forked child (its
    request), and None in the zygote when it is time to end."""
    import importlib

    run_behind_people()  # its imports, and every job it forks, run behind the app
    for name in PRELOAD:
        importlib.import_module(name)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # the runner's import set a handler for jobs
    signal.signal(signal.SIGCHLD, signal.SIG_IGN)  # the kernel reaps the jobs that end
    mine = import_env(dict(os.environ))
    server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    server.bind(path + ".new")
    os.replace(path + ".new", path)  # clients see the socket only once it listens
    server.listen(16)
    zygote = os.getpid()
    try:
        while True:
            ready, _, _ = select.select([server, sys.stdin], [], [])
            if sys.stdin in ready and not os.read(sys.stdin.fileno(), 4096):
                return None  # the process that started us has ended
            if server not in ready:
                continue
            conn, _ = server.accept()
            with conn:
                conn.settimeout(5)
                try:
                    request = _check(json.loads(conn.makefile("rb").readline()))
                except (OSError, ValueError):
                    continue
                if import_env(request["env"]) != mine:
                    conn.sendall(b'{"error": "environment"}\n')
                    continue
                named_r, named_w = os.pipe()
                pid = os.fork()
                if pid == 0:
                    server.close()
                    os.close(named_r)
                    _hold_workspace(request["root"])
                    _name_self(request["job"], named_w)
                    return request
                os.close(named_w)
                # The pid goes out only once the job answers to its name, or `alive` would
                # take it for some other process and fail the job.
                select.select([named_r], [], [], 5)
                os.close(named_r)
                conn.sendall(json.dumps({"pid": pid}).encode() + b"\n")
    finally:
        if os.getpid() == zygote:
            server.close()
            with contextlib.suppress(OSError):
                os.unlink(path)
                os.rmdir(os.path.dirname(path))


_HELD: list[int] = []


def _hold_workspace(root: str) -> None:
    """Keep the workspace folder open for the job's life: its pid and name alone do not say which
    workspace's job it is. (The folder, not the database: closing any descriptor of the database
    would drop SQLite's locks on it.)"""
    with contextlib.suppress(OSError):
        _HELD.append(os.open(root, os.O_RDONLY | os.O_DIRECTORY))


def _name_self(job_id: int, done: int) -> None:
    with contextlib.suppress(OSError):
        Path("/proc/self/comm").write_text(comm_name(job_id))
    os.close(done)


def become_job(request: dict[str, Any]) -> int:
    """In the forked child: take the job's session, stdio, folder and environment, start afresh
    what a new interpreter would draw at random, and run the job."""
    import random

    import numpy as np

    from core.jobs import runner

    os.setsid()
    signal.signal(signal.SIGCHLD, signal.SIG_DFL)
    runner.capture_early_cancel()
    null = os.open(os.devnull, os.O_RDWR)
    err = os.open(
        request["stderr"], os.O_WRONLY | os.O_APPEND | os.O_CREAT | os.O_NOFOLLOW | os.O_NONBLOCK, 0o644
    )
    os.dup2(null, 0)
    os.dup2(null, 1)
    os.dup2(err, 2)
    os.close(null)
    os.close(err)
    os.chdir(request["cwd"])
    os.environ.clear()
    os.environ.update(request["env"])
    random.seed()
    np.random.seed()  # a fresh interpreter's global states come from the OS, not from us
    time.tzset()
    return runner.main(request["root"], request["job"])


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print("usage: python -m core.jobs.zygote SOCKET", file=sys.stderr)
        return 2
    request = serve(argv[0])
    return 0 if request is None else become_job(request)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
