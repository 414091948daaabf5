"""The training curve has a name, a scale and its steps; a job's log opens in the app."""

from pathlib import Path
from typing import Any

from rich.console import Console

from core.jobs import create_job, job_dir, update_job
from core.store.workspace import Workspace
from tui.app import PrimerApp
from tui.screens.job_log import JobLog
from tui.widgets.curve import plot


def rendered(text: Any, width: int = 80) -> str:
    console = Console(width=width, record=True, color_system=None)
    console.print(text)
    return console.export_text()


def test_the_curve_shows_what_its_values_and_steps_are() -> None:
    steps = list(range(0, 300_000, 2048))
    values = [-733.6 + 0.005 * s for s in steps]
    out = rendered(plot("learned reward per step", steps, values, width=80, height=4))
    lines = out.splitlines()
    assert lines[0].startswith("learned reward per step") and f"{steps[-1]:,}" in lines[0]
    assert "-733.6" in out and f"{values[-1]:.1f}"[:5] in out  # the scale, numbers whole
    assert lines[-1].strip().startswith("└step 0") and lines[-1].rstrip().endswith("299k")
    assert all(len(line) <= 80 for line in lines)


def test_a_flat_curve_labels_only_its_value() -> None:
    out = rendered(plot("success", [0, 2048, 4096], [0.25, 0.25, 0.25], width=60, height=5))
    rows = out.splitlines()[1:-1]
    assert [row.split("│")[0].strip() for row in rows] == ["", "", "", "", "0.250"]


def test_values_a_whole_float_range_apart_are_drawn() -> None:
    out = rendered(plot("x", [1, 2], [1e308, -1e308], width=40, height=4))
    assert " 1e+308 │█" in out and "-1e+308 │█▁" in out and "2.5e+307" in out
    assert "step 2048 2048" not in rendered(plot("x", [2048], [1.0], width=40, height=4))


def test_a_curve_in_a_window_too_narrow_for_it_is_drawn() -> None:
    for width in range(1, 14):
        out = rendered(plot("x", [1, 2, 3], [-1.79e308, 0.0, 1e17], width=width, height=3), width=40)
        assert "x" in out
    labels = rendered(plot("x", [1, 10**17], [-1.79e308, 1.0], width=60, height=3))
    assert "-2e+308 │" in labels and "1e+17" in labels


def test_an_empty_curve_says_so() -> None:
    assert "no points yet" in rendered(plot("learned reward per step", [], [], width=80, height=4))


async def test_the_job_log_opens_from_the_jobs_screen(ws_path: Path, halfcell: type[Any]) -> None:
    with Workspace.open(ws_path) as ws:
        job = create_job(ws, "ppo", "old", {}, total=100)
        update_job(ws, job.id, state="failed", error="boom")
        d = job_dir(ws, job.id)
        d.mkdir(parents=True, exist_ok=True)
        (d / "stderr.log").write_text("Traceback: something went wrong\n")
        (ws.path(job.log_path)).write_text('{"step": 64, "total": 100, "metrics": {"env_return": -120.5}}\n')
    app = PrimerApp(ws_path, halfcell, screen="jobs")
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.pause()
        await pilot.press("L")
        await pilot.pause()
        assert isinstance(app.screen, JobLog)
        text = str(app.screen.query_one("#job-log").render())
        assert "step 64/100" in text and "env return -120.5" in text and "something went wrong" in text
        await pilot.press("escape")


async def test_the_goals_screen_plots_the_watched_job(ws_path: Path, halfcell: type[Any]) -> None:
    from tui.widgets.curve import Curve

    with Workspace.open(ws_path) as ws:
        job = create_job(ws, "ppo", "stable", {}, total=4096)
        update_job(ws, job.id, state="cancelled", step=4096)
        lines = [
            f'{{"step": {s}, "total": 4096, "metrics": {{"learned_reward_per_step": {0.1 * k:.2f}}}}}'
            for k, s in enumerate(range(0, 4096, 512))
        ]
        ws.path(job.log_path).parent.mkdir(parents=True, exist_ok=True)
        ws.path(job.log_path).write_text("\n".join(lines) + "\n")
    app = PrimerApp(ws_path, halfcell, screen="goals")
    async with app.run_test(size=(80, 24)) as pilot:
        curve = app.screen.query_one(Curve)
        for _ in range(30):
            await pilot.pause(0.1)
            if curve.display:
                break
        text = str(curve.render())
        assert curve.display and "learned reward per step" in text and "0.700" in text and "3584" in text
