"""Warm job starts: after a process's first job, its jobs are forked from a zygote that has
imported torch and the job kinds; they give the models a fresh process gives, bit for bit."""

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from core.jobs import wait_job
from core.jobs.queue import ProcessLauncher
from core.jobs.zygote_client import VAR, comm_name, is_forked_job
from core.learn.policy_store import load_ppo
from core.store.workspace import Workspace
from tests.core.ppo_helpers import ppo_spec, start, wait_until


def weights(ws: Workspace, name: str) -> list[np.ndarray]:
    model = load_ppo(ws.path(f"models/primitives/{name}"))
    return [v.detach().numpy() for v in model.policy.state_dict().values()]


def cmdline(pid: int) -> bytes:
    return Path(f"/proc/{pid}/cmdline").read_bytes()


def test_jobs_after_the_first_are_forked_warm_and_train_the_same_models(
    trained: Workspace, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv(VAR, raising=False)
    launcher = ProcessLauncher()
    import core.jobs.queue as queue

    monkeypatch.setattr(queue, "_LAUNCHER", launcher)
    first = wait_job(trained, start(trained, ppo_spec(trained, "fresh", 1024)).id)
    assert first.state == "done", first.error
    assert launcher._zygote._proc is not None  # warming up while the first job ran
    wait_until(lambda: launcher._zygote.address() != "", 60)
    job = start(trained, ppo_spec(trained, "warm", 1024))
    assert job.pid is not None and b"core.jobs.zygote" in cmdline(job.pid)
    assert Path(f"/proc/{job.pid}/comm").read_text().strip() == comm_name(job.id)
    root = str(trained.root.resolve())
    assert launcher.alive(trained, job) and is_forked_job(job.pid, job.id, root)
    assert not is_forked_job(job.pid, job.id + 1, root)
    assert not is_forked_job(job.pid, job.id, root + "-other")  # the same id in another workspace
    done = wait_job(trained, job.id)
    assert done.state == "done", done.error
    assert done.step == first.step
    a, b = weights(trained, "fresh"), weights(trained, "warm")
    assert len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert done.result == first.result | {"primitive": "warm", "seconds": done.result["seconds"]}
    # A job started with other import-time settings starts fresh instead.
    monkeypatch.setenv("OMP_NUM_THREADS", "3")
    other = start(trained, ppo_spec(trained, "other-env", 256))
    assert other.pid in launcher._children  # started as a fresh interpreter
    assert wait_job(trained, other.id).state == "done"


def test_the_zygote_ignores_bad_requests_and_ends_with_its_starter(tmp_path: Path) -> None:
    path = str(tmp_path / "z.sock")
    proc = subprocess.Popen(
        [sys.executable, "-m", "core.jobs.zygote", path],
        stdin=subprocess.PIPE,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    try:
        wait_until(lambda: os.path.exists(path), 60)
        for junk in (b"not json\n", b"[1, 2]\n", json.dumps({"root": 1, "job": "x"}).encode() + b"\n"):
            with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
                s.settimeout(10)
                s.connect(path)
                s.sendall(junk)
                assert s.recv(100) == b""  # no fork, no answer
        assert proc.poll() is None
        assert proc.stdin is not None
        proc.stdin.close()  # what the starter's exit does
        assert proc.wait(10) == 0
        assert not os.path.exists(path)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert subprocess.run([sys.executable, "-m", "core.jobs.zygote"], capture_output=True).returncode == 2
