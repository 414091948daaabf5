"""`kill -9` during recording loses at most the episode in flight."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from core.store.episodes import list_episodes, load_rollout
from core.store.labels import list_labels, set_labels
from core.store.workspace import Workspace


def test_kill_9_during_record_keeps_everything_saved(ws_path: Path) -> None:
    with Workspace.open(ws_path) as ws:
        set_labels(ws, "stable", 1, [0, 1, 2], True)
    proc = subprocess.Popen(
        [sys.executable, "-m", "core", "record", "--episodes", "100000", "-w", str(ws_path)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            with Workspace.open(ws_path) as ws:
                if len(list_episodes(ws)) >= 30:
                    break
            time.sleep(0.05)
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    with Workspace.open(ws_path) as ws:
        assert ws.query("PRAGMA integrity_check")[0][0] == "ok"
        episodes = list_episodes(ws)
        assert len(episodes) >= 30
        for e in episodes:
            assert load_rollout(ws, e.id).length == e.length
        assert len(list_labels(ws, "stable")) == 3
