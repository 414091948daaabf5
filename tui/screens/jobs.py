"""The jobs screen: live progress of every job; cancel and resume with a key.

Refreshes twice a second from the workspace (the job processes write their
progress there) and pumps the queue, so a job killed elsewhere shows as failed
and queued jobs start without anyone running a command.
"""

from typing import Any

from textual.app import ComposeResult
from textual.binding import Binding
from textual.widgets import DataTable, Footer, Static

from core.errors import PrimerError
from core.jobs import Job, cancel_job, list_jobs, pump, resume_job
from tui.screens.base import PrimerScreen


def bar(step: int, total: int, width: int = 20) -> str:
    frac = min(1.0, step / total) if total else 0.0
    filled = round(frac * width)
    return "█" * filled + "░" * (width - filled) + f" {100 * frac:3.0f}%"


class JobsScreen(PrimerScreen[None]):
    BINDINGS = [
        Binding("c", "cancel", "cancel"),
        Binding("r", "resume", "resume"),
        Binding("q,escape", "back", "back"),
    ]

    def compose(self) -> ComposeResult:
        yield Static(" [b]Jobs[/b]  ·  c cancel · r resume (failed or cancelled) · q back", id="jobs-title")
        yield DataTable(id="jobs-table", cursor_type="row", zebra_stripes=True)
        yield Static(id="job-detail")
        yield Footer()

    def on_mount(self) -> None:
        table = self.query_one(DataTable)
        table.add_columns("id", "kind", "name", "state", "progress", "time", "latest")
        self.refresh_jobs()
        self.set_interval(0.5, self.refresh_jobs)
        table.focus()

    def selected(self, jobs: list[Job] | None = None) -> Job | None:
        table = self.query_one(DataTable)
        if table.row_count == 0:
            return None
        key = table.coordinate_to_cell_key(table.cursor_coordinate).row_key.value
        return next((j for j in (jobs if jobs is not None else list_jobs(self.ws)) if str(j.id) == key), None)

    def refresh_jobs(self) -> None:
        pump(self.ws)
        table = self.query_one(DataTable)
        jobs = list_jobs(self.ws)
        keep = table.cursor_row
        table.clear()
        for j in reversed(jobs):
            latest = ", ".join(f"{k} {v:.3g}" for k, v in j.metrics.items() if isinstance(v, int | float))
            table.add_row(
                str(j.id),
                j.kind,
                j.name,
                j.state,
                bar(j.step, j.total),
                f"{j.seconds:.0f}s",
                latest[:60],
                key=str(j.id),
            )
        if jobs:
            table.move_cursor(row=min(keep, len(jobs) - 1))
        job = self.selected(jobs)
        detail = ""
        if job is not None:
            detail = f" job {job.id}: {job.state}"
            if job.error:
                detail += f" — {job.error.splitlines()[0]}"
            elif job.result:
                detail += f" — {job.result}"
            detail += f"  ·  log {job.log_path}"
        self.query_one("#job-detail", Static).update(detail[:400])

    def action_cancel(self) -> None:
        self._act(cancel_job, "cancel requested")

    def action_resume(self) -> None:
        self._act(resume_job, "resumed")

    def _act(self, fn: Any, done: str) -> None:
        job = self.selected()
        if job is None:
            return
        try:
            fn(self.ws, job.id)
        except PrimerError as exc:
            self.notify(str(exc), severity="warning")
            return
        self.notify(f"job {job.id}: {done}")
        self.refresh_jobs()

    def action_back(self) -> None:
        self.app.pop_screen()
