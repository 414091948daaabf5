"""The app in a real terminal (tmux, 120x40): pictures, keys, saved labels; latency in the slow tests."""

import re
import sys
import time
from pathlib import Path

import pytest

from core.store.labels import list_labels
from core.store.workspace import Workspace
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
        assert "AAAA" not in tmux.title()  # no picture-protocol query written over the pane's title
        tmux.send("q")
        tmux.wait_for(r"Primer  ·  .* episodes")  # back on the episodes screen
        tmux.send("q")
        tmux.wait_for("PRIMER-EXIT=0", timeout=90)
    assert "stable" in screen
    with Workspace.open(ws_path) as ws:
        labels = [(lab.step, lab.positive) for lab in list_labels(ws, "stable", 2)]
    assert labels == [(0, True), (1, True), (2, False)]


def label_screen_latency(ws_path: Path) -> tuple[dict[str, float], str]:
    """25 timed Right presses on a warm label screen, and the screen after them."""
    with TmuxSession(primer(ws_path, "--screen", "label", "--goal", "stable", "--episode", "2")) as tmux:
        result = tmuxprobe.key_to_frame_latency(tmux, presses=25, warm=30)
        return result, tmux.wait_for_cells("▀", 500, timeout=10)


def test_keys_step_frames_warm(ws_path: Path) -> None:
    """Every key is handled and its frame drawn; how fast is for the slow test and bench/."""
    result, screen = label_screen_latency(ws_path)
    assert result["presses"] == 25
    assert "step 25/" in screen and screen.count("▀") > 500


@pytest.mark.slow
def test_key_to_frame_within_50ms_warm(ws_path: Path) -> None:
    result, _ = label_screen_latency(ws_path)
    assert result["median_ms"] < 50, result


def latency_while_ppo_trains(ws_path: Path) -> tuple[dict[str, float], str]:
    """The label screen's key-to-frame latency while a PPO job really steps beside it."""
    from core.feedback.autolabel import label_auto
    from core.jobs import cancel_job, get_job, wait_job
    from core.jobs.kinds.goal_primitive import goal_primitive_spec, submit_goal_primitive
    from core.learn.discriminator import DiscriminatorConfig, train_discriminator

    with Workspace.open(ws_path) as ws:
        label_auto(ws, "stable", "lunarlander:stable", 80, seed=0)
        train_discriminator(ws, "stable", DiscriminatorConfig(max_epochs=30, patience=10))
        job = submit_goal_primitive(ws, goal_primitive_spec(ws, "busy", "stable", 10**7))
    try:
        with Workspace.open(ws_path) as ws:
            deadline = time.monotonic() + 60
            while get_job(ws, job.id).step == 0 and time.monotonic() < deadline:
                time.sleep(0.2)  # PPO is really stepping
        result, screen = label_screen_latency(ws_path)
        with Workspace.open(ws_path) as ws:
            assert get_job(ws, job.id).state == "running"
    finally:
        with Workspace.open(ws_path) as ws:
            cancel_job(ws, job.id)
            wait_job(ws, job.id)
    return result, screen


def test_ui_handles_keys_while_ppo_trains(ws_path: Path) -> None:
    """Every key is handled and its frame drawn while a PPO job runs."""
    result, screen = latency_while_ppo_trains(ws_path)
    assert result["presses"] == 25
    assert "step 25/" in screen and screen.count("▀") > 500


@pytest.mark.slow
def test_ui_responsive_while_ppo_trains(ws_path: Path) -> None:
    """A key is handled (its frame on screen) within 100 ms while a PPO job runs."""
    result, _ = latency_while_ppo_trains(ws_path)
    assert result["p90_ms"] < 100, result


def test_demo_screen_in_tmux(demo_ws_path: Path) -> None:
    from core.store.comparisons import list_comparisons
    from core.store.demonstrations import list_demos

    args = primer(demo_ws_path, "--screen", "demo", "--primitives", "p1,p2,p3,p4", "--seed", "60")
    with TmuxSession(args) as tmux:
        screen = tmux.wait_for(r"previews in \d+ ms", timeout=60)
        for k in range(3):
            tmux.send("1")
            # Settled: the title of a new decision can be drawn before the status that says its
            # previews are still being computed, and a key then is (visibly) refused.
            screen = tmux.wait_for(rf"decision {k + 2} (.*\n)*.*previews in \d+ ms", timeout=90, settled=0.3)
        # The current frame and four previews, as half-block cells.
        screen = tmux.wait_for_cells("▀", 1000)
        for i in range(1, 5):  # each preview's number, its return, then its name
            assert re.search(rf"{i} [+-]\d+\.\d · p{i}", screen), screen
        tmux.send("q")
        tmux.wait_for(r"Primer  ·  .* episodes")  # back on the episodes screen
        tmux.send("q")
        tmux.wait_for("PRIMER-EXIT=0", timeout=90)
    with Workspace.open(demo_ws_path) as ws:
        [demo] = list_demos(ws)
        assert demo.choices == 3 and len(list_comparisons(ws, demo_id=demo.id)) == 9


def last_drawn_row(screen: str) -> int:
    rows = screen.rstrip("\n").split("\n")
    return max(i for i, row in enumerate(rows) if row.strip())


@pytest.mark.parametrize("exported", [("80", "24"), ("200", "60")])
def test_the_app_follows_the_real_window_whatever_columns_and_lines_say(
    ws_path: Path, exported: tuple[str, str]
) -> None:
    env = {"COLUMNS": exported[0], "LINES": exported[1]}
    with TmuxSession(primer(ws_path), width=120, height=40, env=env) as tmux:
        screen = tmux.wait_for(r"Primer  ·  .* episodes")
        screen = tmux.wait_for(r"q quit", timeout=30)  # the footer, on the window's last row
        rows = screen.rstrip("\n").split("\n")
        assert last_drawn_row(screen) == 39, screen
        assert max(len(r) for r in rows) <= 120 and "q quit" in rows[39]
        tmux.send("q")
        tmux.wait_for("PRIMER-EXIT=0", timeout=90)


@pytest.mark.parametrize("signal_name", ["TERM", "HUP"])
def test_a_kill_or_a_dropped_session_ends_the_app_cleanly(ws_path: Path, signal_name: str) -> None:
    import os
    import signal

    with TmuxSession(primer(ws_path)) as tmux:
        tmux.wait_for(r"Primer  ·  .* episodes")
        sig = getattr(signal, f"SIG{signal_name}")
        os.kill(tmux.app_pid(), sig)
        screen = tmux.wait_for("PRIMER-EXIT=", timeout=30)
        assert f"PRIMER-EXIT={128 + sig}" in screen  # ended as `q` does, with the signal's code


def test_without_a_terminal_the_app_says_so_and_exits(ws_path: Path) -> None:
    import subprocess

    done = subprocess.run(
        primer(ws_path), stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=60, check=False
    )
    assert done.returncode == 2 and "needs a terminal" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1  # a hang fails by the run's timeout


def test_a_terminal_that_hangs_up_ends_the_app_and_its_preview_workers(demo_ws_path: Path) -> None:
    """`tmux kill-session` while previews play (the app writing frames as the terminal goes)."""
    args = primer(demo_ws_path, "--screen", "demo", "--primitives", "p1,p2", "--seed", "61")
    with TmuxSession(args) as tmux:
        tmux.wait_for(r"previews in \d+ ms", timeout=60)
        pid = tmux.app_pid()
        workers = tmuxprobe.children(pid)
        assert workers, "the previews run in worker processes"
        time.sleep(0.5)  # the previews are playing: frames are being written
    deadline = time.monotonic() + 30
    while any(tmuxprobe.alive(p) for p in (pid, *workers)):
        assert time.monotonic() < deadline, f"still running after the hang-up: {pid} {workers}"
        time.sleep(0.2)
