"""How long a person waits for a screen: episodes -> label screen, and a demonstration's start.

In a real terminal (tmux, 120x40), on a new workspace of `--env` with four primitives as PPO
makes them (untrained: the same networks, so the same cost per step), first idle and then
beside a PPO job that really trains:
  label open   `l` on the episodes screen until the label screen shows its step and picture
               (a different episode each time, so nothing is cached)
  help open    `?` on the episodes screen until the help shows: the baseline, what opening a
               screen of text costs in the same app and terminal
  demo start   `enter` in the demonstrate dialog until the first previews are on screen
  previews     what the demonstration screen itself measured for 4 primitives x 20 steps
               ("previews in N ms") on the decisions after the first, warm
Prints medians and each against the baseline. Goals: label open <= 500 ms, demo start
<= 1 s, previews <= 50 ms.
    python bench/bench_screen_open.py [--env LunarLander-v3] [--repeats 5] [--idle-only]
"""

import argparse
import re
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench._workspace import untrained_primitives
from core.store.episodes import record
from core.store.goals import add_goal, remember_goal
from core.store.workspace import Workspace
from tui.tmuxprobe import TmuxSession

EPISODES = r"Primer  ·  .* episodes"
LABEL = r"step \d+/\d+  ·  g (.*\n)*.*n negative"
"""The label screen's title (step, goal) and its footer: the episodes screen has neither."""


def primer(root: Path, *args: str) -> list[str]:
    return [sys.executable, "-m", "core", "tui", "-w", str(root), *args]


def timed(tmux: TmuxSession, key: str, pattern: str, cells: int = 0, settled: float = 0.0) -> float:
    t0 = time.perf_counter()
    tmux.send(key)
    tmux.wait_for(pattern, timeout=60)
    if cells:
        tmux.wait_for_cells("▀", cells, timeout=60)
    if settled:
        tmux.wait_for(pattern, timeout=60, settled=settled)
    return (time.perf_counter() - t0) * 1000


def screens(root: Path, repeats: int) -> dict[str, list[float]]:
    out: dict[str, list[float]] = {"label open": [], "help open": [], "demo start": [], "previews": []}
    with TmuxSession(primer(root)) as tmux:
        tmux.wait_for(EPISODES, timeout=60)
        time.sleep(1.0)
        for _ in range(repeats):
            tmux.send("Down")  # another episode: its frames are not cached yet
            time.sleep(0.5)
            out["label open"].append(timed(tmux, "l", LABEL, cells=1500))
            tmux.send("q")
            tmux.wait_for(EPISODES)
            out["help open"].append(timed(tmux, "?", r"(?i)keys"))
            tmux.send("Escape")
            tmux.wait_for(EPISODES)
            time.sleep(0.3)
        tmux.send("G")
        tmux.wait_for(r"(?i)goals")
        for _ in range(max(2, repeats // 2)):
            tmux.send("D")
            tmux.wait_for("Demonstrate with")
            out["demo start"].append(timed(tmux, "Enter", r"previews in \d+ ms", settled=0.2))
            for k in range(3):
                tmux.send("1")
                screen = tmux.wait_for(
                    rf"decision {k + 2} (.*\n)*.*previews in \d+ ms", timeout=60, settled=0.3
                )
                m = re.search(r"previews in (\d+) ms", screen)
                assert m is not None
                out["previews"].append(float(m.group(1)))
            tmux.send("q")
            tmux.wait_for(r"(?i)goals")
            time.sleep(0.5)
        tmux.send("q")
        tmux.wait_for(EPISODES)
        tmux.send("q")
        tmux.wait_for("PRIMER-EXIT=0", timeout=60)
    return out


def busy_job(root: Path) -> int:
    """A PPO job that trains for longer than the measurement (cancelled after it)."""
    from core.feedback.autolabel import label_auto
    from core.jobs import get_job
    from core.jobs.kinds.goal_primitive import goal_primitive_spec, submit_goal_primitive
    from core.learn.discriminator import DiscriminatorConfig, train_discriminator

    with Workspace.open(root) as ws:
        label_auto(ws, "g", "lunarlander:stable", 80, seed=0)
        train_discriminator(ws, "g", DiscriminatorConfig(max_epochs=30, patience=10))
        job = submit_goal_primitive(ws, goal_primitive_spec(ws, "busy", "g", 10**7))
        deadline = time.monotonic() + 60
        while get_job(ws, job.id).step == 0 and time.monotonic() < deadline:
            time.sleep(0.2)
    return job.id


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--env", default="LunarLander-v3")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--idle-only", action="store_true")
    a = ap.parse_args()
    root = Path(tempfile.mkdtemp(prefix="primer-open-")) / "ws"
    with untrained_primitives(root, a.env) as ws:
        record(ws, a.repeats + 2, seed=100)
        add_goal(ws, "g")
        remember_goal(ws, "g")  # `l` opens the label screen on it, not the goal picker
    runs = {"idle": screens(root, a.repeats)}
    if not a.idle_only and a.env == "LunarLander-v3":
        from core.jobs import cancel_job, wait_job

        job = busy_job(root)
        try:
            runs["beside PPO"] = screens(root, a.repeats)
        finally:
            with Workspace.open(root) as ws:
                cancel_job(ws, job)
                wait_job(ws, job)
    goals = {"label open": 500.0, "demo start": 1000.0, "previews": 50.0}
    print(f"{a.env}, tmux 120x40, medians (ms) of {a.repeats} (previews: of every warm decision)")
    for name, out in runs.items():
        base = statistics.median(out["help open"])
        print(f"-- {name}: help open (baseline) {base:.0f} ms")
        for what, goal in goals.items():
            m = statistics.median(out[what])
            mark = "ok" if m <= goal else "over"
            print(
                f"   {what:<11} {m:7.0f} ms  (max {max(out[what]):.0f})  goal {goal:.0f}: {mark}"
                f"   x{m / base:.1f} the baseline"
            )
            print(f"      in order: {' '.join(f'{v:.0f}' for v in out[what])}")


if __name__ == "__main__":
    main()
