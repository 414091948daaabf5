"""The app in a real terminal (tmux, 120x40): pictures, keys, saved labels, latency."""

import sys
from pathlib import Path

import pytest

from core.labels import list_labels
from core.workspace import Workspace
from tui import tmuxprobe
from tui.tmuxprobe import TmuxSession

pytestmark = pytest.mark.skipif(not tmuxprobe.available(), reason="tmux is not installed")


def primer(ws_path: Path, *args: str) -> list[str]:
    return [sys.executable, "-m", "core", "tui", "-w", str(ws_path), *args]


def test_label_keys_in_tmux(ws_path: Path) -> None:
    with TmuxSession(primer(ws_path, "--screen", "label", "--goal", "stable", "--episode", "2")) as tmux:
        screen = tmux.wait_for(r"step 0/")
        tmux.wait_for("▀")  # the frame is drawn as half-block cells
        for key in ("p", "Right", "p", "Right", "n"):
            tmux.send(key)
        tmux.wait_for(r"step 2/.*\n(.*\n)*.*negative")
        tmux.send("q")
        tmux.wait_for("play/pause")
        tmux.send("q")
        tmux.wait_for("PRIMER-EXIT=0")
    assert "stable" in screen
    with Workspace.open(ws_path) as ws:
        labels = [(lab.step, lab.positive) for lab in list_labels(ws, "stable", 2)]
    assert labels == [(0, True), (1, True), (2, False)]


def test_key_to_frame_within_50ms_warm(ws_path: Path) -> None:
    with TmuxSession(primer(ws_path, "--screen", "label", "--goal", "stable", "--episode", "2")) as tmux:
        result = tmuxprobe.key_to_frame_latency(tmux, presses=25, warm=30)
    assert result["median_ms"] < 50, result
