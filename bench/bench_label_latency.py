"""Key-to-frame latency of the label screen in a real terminal (tmux 120x40), warm cache.

The baseline, in the same run and the same tmux, is a one-label Textual app whose
key handler only changes the text: what any Textual app costs for a key here.
Goal: the label screen shows the next frame within 50 ms.
"""

import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from core.store.episodes import record
from core.store.goals import add_goal
from core.store.workspace import Workspace
from tui import tmuxprobe
from tui.tmuxprobe import TmuxSession


def baseline_app() -> None:
    from textual.app import App, ComposeResult
    from textual.widgets import Static

    class Counter(App[None]):
        BINDINGS = [("right", "inc", ""), ("home", "zero", ""), ("q", "quit", "")]
        n = 0

        def compose(self) -> ComposeResult:
            yield Static("step 0/1000", id="s")

        def action_inc(self) -> None:
            self.n += 1
            self.query_one(Static).update(f"step {self.n}/1000")

        def action_zero(self) -> None:
            self.n = 0
            self.query_one(Static).update("step 0/1000")

    Counter().run()


def main() -> None:
    if not tmuxprobe.available():
        print("tmux not installed: skipped")
        return
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "ws"
        with Workspace.create(root, "LunarLander-v3") as ws:
            record(ws, 3, seed=0)
            add_goal(ws, "stable")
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
            app = tmuxprobe.key_to_frame_latency(tmux, presses=40)
        with TmuxSession([sys.executable, __file__, "--baseline-app"]) as tmux:
            base = tmuxprobe.key_to_frame_latency(tmux, presses=40)
    print("tmux 120x40, half-block pictures, warm cache, 40 Right presses")
    for name, r in (("label screen", app), ("baseline app", base)):
        print(f"{name:<16} median {r['median_ms']:5.1f} ms  p90 {r['p90_ms']:5.1f}  max {r['max_ms']:5.1f}")
    print("goal: label screen median <= 50 ms")
    print(f"ratio label/baseline {app['median_ms'] / base['median_ms']:.2f}")


if __name__ == "__main__":
    if "--baseline-app" in sys.argv:
        baseline_app()
    else:
        main()
