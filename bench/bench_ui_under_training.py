"""Key-to-frame latency of the label screen while a PPO job trains, against the same idle.

Same tmux (120x40) and workspace; first idle, then with a PPO primitive training
in a job process. Goal: a key is handled (its frame on screen) within 100 ms
while PPO runs.
"""

import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from core.feedback.autolabel import label_auto
from core.jobs import cancel_job, get_job, wait_job
from core.jobs.kinds.goal_primitive import goal_primitive_spec, submit_goal_primitive
from core.learn.discriminator import DiscriminatorConfig, train_discriminator
from core.store.episodes import record
from core.store.goals import add_goal
from core.store.workspace import Workspace
from tui import tmuxprobe
from tui.tmuxprobe import TmuxSession


def measure(root: Path) -> dict[str, float]:
    cmd = [
        sys.executable,
        "-m",
        "core",
        "tui",
        "-w",
        str(root),
        "--screen",
        "label",
        "--goal",
        "stable",
        "--episode",
        "2",
    ]
    with TmuxSession(cmd) as tmux:
        return tmuxprobe.key_to_frame_latency(tmux, presses=40)


def main() -> None:
    if not tmuxprobe.available():
        print("tmux not installed: skipped")
        return
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "ws"
        with Workspace.create(root, "LunarLander-v3") as ws:
            record(ws, 10, seed=0)
            add_goal(ws, "stable")
            label_auto(ws, "stable", "lunarlander:stable", 100)
            train_discriminator(ws, "stable", DiscriminatorConfig(max_epochs=50))
        idle = measure(root)
        with Workspace.open(root) as ws:
            job = submit_goal_primitive(ws, goal_primitive_spec(ws, "busy", "stable", 10**7))
            while get_job(ws, job.id).step == 0:
                time.sleep(0.2)
        busy = measure(root)
        with Workspace.open(root) as ws:
            steps = get_job(ws, job.id).step
            cancel_job(ws, job.id)
            wait_job(ws, job.id)
    for name, r in (("idle", idle), ("PPO training", busy)):
        print(f"{name:<13} median {r['median_ms']:5.1f} ms  p90 {r['p90_ms']:5.1f}  max {r['max_ms']:5.1f}")
    ratio = busy["median_ms"] / idle["median_ms"]
    print(f"PPO reached {steps} steps meanwhile; ratio training/idle (median) {ratio:.2f}")
    print("goal: p90 while training <= 100 ms")


if __name__ == "__main__":
    main()
