"""Asking the zygote (`core.jobs.zygote`) for a job, and telling a job it forked by its pid.

The zygote is started here (`python -m core.jobs.zygote SOCKET`) on the first job.
"""

import contextlib
import json
import os
import socket
import subprocess
import sys
import tempfile
from pathlib import Path

VAR = "PRIMER_ZYGOTE"


READ_AT_IMPORT = ("PYTHON", "OMP_", "MKL_", "OPENBLAS_", "TORCH", "CUDA", "LD_")
"""Environment read when those modules load: a job asked for with other values of these starts
fresh instead."""


def comm_name(job_id: int) -> str:
    """The name a forked job gives itself (`/proc/PID/comm`, at most 15 bytes)."""
    return f"primer-job-{job_id}"[:15]


def is_forked_job(pid: int, job_id: int, root: str) -> bool:
    """Whether `pid` is the process a zygote forked for job `job_id` of the workspace at `root`
    (not a reused pid, nor the job with the same id of another workspace: a forked job holds its
    workspace folder open from its first moment, see `_hold_workspace`)."""
    try:
        cmdline = Path(f"/proc/{pid}/cmdline").read_bytes()
        comm = Path(f"/proc/{pid}/comm").read_text().strip()
        if b"core.jobs.zygote" not in cmdline or comm != comm_name(job_id):
            return False
        fds = os.listdir(f"/proc/{pid}/fd")
    except OSError:
        return False
    for fd in fds:
        with contextlib.suppress(OSError):
            if os.readlink(f"/proc/{pid}/fd/{fd}") == root:
                return True
    return False


def import_env(env: dict[str, str]) -> dict[str, str]:
    return {k: v for k, v in env.items() if k.startswith(READ_AT_IMPORT)}


class Client:
    """This process's way to a zygote: the one its own job inherited, or one it starts."""

    def __init__(self) -> None:
        self._proc: subprocess.Popen[bytes] | None = None
        self._path = ""
        self._off = False

    def address(self) -> str:
        """The socket of a ready zygote, or "" (then the caller starts the job fresh)."""
        given = os.environ.get(VAR, "")
        if given == "off" or self._off or not hasattr(os, "fork"):
            return ""
        if given and not self._proc:
            return given if os.path.exists(given) else ""
        if self._proc is None:
            self._start()
            return ""  # warming up: this job starts fresh
        if self._proc.poll() is not None:
            self._off = True  # it died: fresh starts from now on
            return ""
        return self._path if os.path.exists(self._path) else ""

    def _start(self) -> None:
        folder = tempfile.mkdtemp(prefix="primer-zygote-")
        self._path = os.path.join(folder, "socket")
        try:
            self._proc = subprocess.Popen(
                [sys.executable, "-m", "core.jobs.zygote", self._path],
                env={**os.environ, "PYTHONUNBUFFERED": "1"},  # as every job's
                stdin=subprocess.PIPE,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
                start_new_session=True,  # a Ctrl-C meant for the command does not reach it
            )
        except OSError:
            self._off = True

    def start(self, root: str, job_id: int, stderr: Path, env: dict[str, str]) -> int | None:
        """The pid of the job forked for (root, job_id), or None if no zygote could."""
        path = self.address()
        if not path:
            return None
        request = {
            "root": root,
            "job": job_id,
            "stderr": str(stderr),
            "cwd": os.getcwd(),
            "env": {**env, VAR: path},
        }
        try:
            with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
                s.settimeout(10)
                s.connect(path)
                s.sendall(json.dumps(request).encode() + b"\n")
                reply = json.loads(s.makefile("rb").readline() or b"{}")
        except (OSError, ValueError):
            return None
        pid = reply.get("pid") if isinstance(reply, dict) else None
        return pid if isinstance(pid, int) and pid > 0 else None
