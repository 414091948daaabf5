"""The jobs screen: live progress of every job; cancel and resume with a key.

Refreshes twice a second from the workspace (the job processes write their
progress there) and pumps the queue, so a job killed elsewhere shows as failed
and queued jobs start without anyone running a command. The refresh reads the
workspace in a worker thread, never on the UI thread.
"""

from typing import Any

from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.widgets import DataTable, Footer, Static

from core.common.errors import PrimerError
from core.common.text import shown
from core.jobs import TERMINAL, Job, cancel_job, list_jobs, pump
from core.jobs.registry import resume_checked
from tui.markup import lit
from tui.screens.base import PrimerScreen


def outcome(result: dict[str, Any]) -> str:
    """A job's result in words: `steps 9,280`, numbers formatted, nested records by their name."""
    parts = []
    for k, v in result.items():
        if isinstance(v, bool) or not isinstance(v, int | float | str | dict):
            continue
        if isinstance(v, dict):
            if "name" in v:
                parts.append(f"{k} {v['name']}" + (f" v{v['version']}" if "version" in v else ""))
        elif isinstance(v, int):
            parts.append(f"{k.replace('_', ' ')} {v:,}")
        elif isinstance(v, float):
            parts.append(f"{k.replace('_', ' ')} {v:.3g}")
        else:
            parts.append(f"{k.replace('_', ' ')} {v}")
    return " · ".join(parts)


def job_detail(job: Job) -> str:
    """The selected job's line: its state, then why it ended (only once it has), then its log."""
    text = f" job {job.id} ({lit(job.kind)} {lit(job.name)}, {lit(job.where)}): {lit(job.state)}"
    if job.state in TERMINAL:
        if job.error:
            text += f" — {lit(job.error.splitlines()[0])}"
        elif job.result:
            text += f" — {lit(outcome(job.result))}"
    return text + f"  ·  log {lit(job.log_path)}"


def bar(step: int, total: int, width: int = 20) -> str:
    # A row changed outside Primer may hold any counts: the bar stays within its cells.
    frac = min(1.0, max(0.0, step / total)) if total > 0 else 0.0
    filled = round(frac * width)
    return "█" * filled + "░" * (width - filled) + f" {100 * frac:3.0f}%"


class JobsScreen(PrimerScreen[None]):
    BINDINGS = [
        Binding("c", "cancel", "cancel", tooltip="cancel the selected job (asks first)"),
        Binding("r", "resume", "resume", tooltip="resume a failed or cancelled job from its checkpoint"),
        Binding("L", "log", "log", tooltip="the selected job's progress events and output"),
        Binding("q,escape", "back", "back"),
    ]
    HELP_TITLE = "Jobs"
    HELP_NOTES = (
        "Training runs as jobs in their own processes; this screen follows them from the workspace. "
        "A resumed job continues from its last checkpoint to the same total."
    )

    def compose(self) -> ComposeResult:
        yield Static(self._title(), id="jobs-title")
        yield DataTable(id="jobs-table", cursor_type="row", zebra_stripes=True)
        yield Static(id="job-detail")
        yield Footer()

    def on_mount(self) -> None:
        table = self.query_one(DataTable)
        table.add_columns("id", "kind", "name", "state", "progress", "time", "where", "latest")
        self.refresh_jobs()
        self.set_interval(0.5, self.poll)
        table.focus()

    def _title(self) -> str:
        from core.jobs.settings import describe, job_settings

        try:
            runs = describe(job_settings(self.ws))
        except PrimerError as exc:
            runs = str(exc)
        return f" [b]Jobs[/b] ({runs}: `primer config`)  ·  ? all keys"

    def selected(self, jobs: list[Job] | None = None) -> Job | None:
        table = self.query_one(DataTable)
        if table.row_count == 0:
            return None
        key = table.coordinate_to_cell_key(table.cursor_coordinate).row_key.value
        jobs = jobs if jobs is not None else list_jobs(self.ws, [])
        return next((j for j in jobs if str(j.id) == key), None)

    def poll(self) -> None:
        self.read_in_worker(self._read_jobs, self.show_jobs)

    def _read_jobs(self) -> tuple[list[Job], list[str]]:
        pump(self.ws)
        damaged: list[str] = []  # a damaged row hides no other: left out, and said once
        return list_jobs(self.ws, damaged), damaged

    def refresh_jobs(self) -> None:
        """At once, on the UI thread: after a key that changed a job, and on opening. A row or
        setting the workspace refuses (changed outside Primer) is said, and the screen goes on."""
        try:
            self.show_jobs(self._read_jobs())
        except PrimerError as exc:
            self.notify(shown(str(exc), 400), severity="error", timeout=10, markup=False)

    def show_jobs(self, read: tuple[list[Job], list[str]]) -> None:
        stored, damaged = read
        self.tell_once(damaged)
        table = self.query_one(DataTable)
        jobs = list(reversed(stored))
        rows = [(str(j.id), self._row(j)) for j in jobs]
        if [k for k, _ in rows] == [str(k.value) for k in table.rows]:
            # The same jobs: change the cells in place (clearing redraws the table and leaves
            # stray cells behind when a column narrows).
            for key, cells in rows:
                for col, value in zip(table.columns, cells, strict=True):
                    if table.get_cell(key, col) != value:
                        table.update_cell(key, col, value, update_width=True)
        else:
            keep = table.cursor_row
            was = (
                None
                if table.row_count == 0
                else table.coordinate_to_cell_key(table.cursor_coordinate).row_key.value
            )
            table.clear()
            for key, cells in rows:
                table.add_row(*cells, key=key)
            keys = [k for k, _ in rows]
            if jobs:  # the cursor stays on its job when rows come or go; else at its place
                table.move_cursor(row=keys.index(was) if was in keys else min(keep, len(jobs) - 1))
        job = self.selected(jobs)
        self.query_one("#job-detail", Static).update(job_detail(job) if job else "")

    def _row(self, j: Job) -> tuple[str, ...]:
        latest = lit(
            ", ".join(f"{k} {v:.3g}" for k, v in j.metrics.items() if isinstance(v, int | float)), 60
        )
        # Below 100 columns the percentage alone, and a shorter place, keep where the job runs on
        # screen (the detail line below the table has it in full).
        wide = self.app.size.width >= 100
        room = 24 if wide else 22
        where = j.where if len(j.where) <= room else j.where[: room - 1] + "…"
        return (
            str(j.id),
            lit(j.kind, 20),
            lit(j.name, 40),
            lit(j.state, 20),
            bar(j.step, j.total, width=20 if wide else 0).strip(),
            f"{j.seconds:.0f}s",
            lit(where),
            latest,
        )

    def selected_or_said(self, verb: str) -> Job | None:
        """The selected job; None, said, when there is none or its row was removed since the
        table was drawn (by another program: the table is drawn again)."""
        job = self.selected()
        if job is None:
            table = self.query_one(DataTable)
            if table.row_count == 0:
                self.notify(f"no job to {verb} here")
            else:
                key = table.coordinate_to_cell_key(table.cursor_coordinate).row_key.value
                self.notify(f"job {lit(str(key), 20)} is no longer in the workspace (removed outside Primer)")
                self.refresh_jobs()
        return job

    def action_cancel(self) -> None:
        job = self.selected_or_said("cancel")
        if job is None or job.state in TERMINAL:
            if job is not None:
                self.notify(f"job {job.id} is already {job.state}")
            return
        from tui.screens.confirm import Confirm

        def answer(yes: bool | None) -> None:
            if yes:  # the job asked about, wherever the cursor is now
                self._act_in_worker(
                    cancel_job,
                    job,
                    "cancel asked: it stops at its next report (one still starting, once started)",
                )

        what = f"{lit(job.kind)} {lit(job.name)}, {lit(job.state)}, step {job.step}/{job.total}"
        question = f"Cancel job {job.id} ({what})?"
        self.app.push_screen(Confirm(question), answer)

    def action_log(self) -> None:
        job = self.selected()
        if job is not None:
            from tui.screens.job_log import JobLog

            self.app.push_screen(JobLog(self.ws, job))

    def action_resume(self) -> None:
        job = self.selected_or_said("resume")
        if job is not None:
            self._act_in_worker(resume_checked, job, "resumed")

    @work(thread=True, group="job-act")
    def _act_in_worker(self, fn: Any, job: Job, done: str) -> None:
        """In a thread: a resume waits (seconds at most) for a cancelled job's runner to end,
        and the screen keeps answering keys meanwhile. Only on the job shown: one given its id
        since (the first removed outside Primer) is refused."""
        try:
            fn(self.ws, job.id, created_at=job.created_at)
        except PrimerError as exc:
            self.app.call_from_thread(self.notify, str(exc), severity="warning", timeout=4)
            return
        self.app.call_from_thread(self._acted, job.id, done)

    def _acted(self, job_id: int, done: str) -> None:
        self.notify(f"job {job_id}: {done}", timeout=6)
        if self.is_mounted:
            self.refresh_jobs()

    def action_back(self) -> None:
        self.app.pop_screen()
