"""A job's log in the app: its progress events in words and the tail of its process's output."""

from typing import Any

from rich.text import Text
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import VerticalScroll
from textual.widgets import Static

from core.common.errors import PrimerError
from core.common.fileio import read_tail
from core.common.text import shown
from core.jobs import Job, job_dir, read_event_log
from core.store.workspace import Workspace
from tui.screens.dialog import Dialog

TAIL = 40
"""Lines shown of each log."""
TAIL_BYTES = 2**20
"""How much of the end of a job's output is read for its last lines."""
SCREEN_LOG_BYTES = 4 * 2**20
"""How much of the end of a job's events log a screen reads: a few hours of training (a line
every few thousand steps), parsed in well under a second; `primer job logs` reads more."""


def event_line(e: dict[str, Any]) -> str:
    """A progress event in words; whatever a changed events file holds is shown, never acted on."""
    raw = e.get("metrics")
    metrics = " ".join(
        f"{shown(str(k), 60).replace('_', ' ')} {v:.4g}"
        for k, v in (raw.items() if isinstance(raw, dict) else ())
        if isinstance(v, int | float) and not isinstance(v, bool)
    )
    return f"step {_count(e.get('step'))}/{_count(e.get('total'))}  {metrics}".rstrip()


def _count(value: object) -> str:
    return f"{value:,}" if isinstance(value, int) and not isinstance(value, bool) else "?"


def job_log_text(ws: Workspace, job: Job) -> Text:
    out = Text()
    out.append(
        f"job {job.id} · {shown(job.kind, 60)} {shown(job.name, 200)} · {shown(job.state, 20)}\n",
        style="bold",
    )
    try:
        events, left_out = read_event_log(ws, job.id, SCREEN_LOG_BYTES)
    except PrimerError as exc:  # a planted or damaged log: said here, the rest still shown
        events = []
        out.append(f"\nprogress: {shown(str(exc), 300)}\n", style="bold")
    else:
        out.append(f"\nprogress ({len(events)} events, the last {min(TAIL, len(events))}):\n", style="bold")
        if left_out:
            out.append(f"({left_out})\n", style="dim")
    for e in events[-TAIL:]:
        out.append(event_line(e) + "\n")
    stderr = job_dir(ws, job.id) / "stderr.log"
    try:
        if stderr.is_symlink():  # planted: what it leads to is not the job's to show
            raw = b"(a symbolic link, not followed)"
        else:
            raw = read_tail(stderr, TAIL_BYTES) if stderr.exists() else b""
    except OSError as exc:
        raw = f"(cannot be read: {exc})".encode()
    lines = raw.decode("utf-8", errors="replace").splitlines()
    of = f"of {len(lines)} lines"
    if len(raw) == TAIL_BYTES and lines:
        lines, of = lines[1:], "lines"  # the first may be cut: the tail starts at a whole line
    out.append(f"\n{stderr.name} (the last {min(TAIL, len(lines))} {of}):\n", style="bold")
    for line in lines[-TAIL:]:
        out.append(shown(line, 2000) + "\n", style="dim")  # escape sequences written out, not sent
    return out


class JobLog(Dialog[None]):
    BINDINGS = [Binding("escape,q,L", "close", "close")]

    def __init__(self, ws: Workspace, job: Job) -> None:
        super().__init__()
        self.ws, self.job = ws, job

    def compose(self) -> ComposeResult:
        with VerticalScroll(id="help-box"):
            yield Static(job_log_text(self.ws, self.job), id="job-log")
            yield Static("esc closes", classes="dim")

    def on_mount(self) -> None:
        self.query_one(VerticalScroll).scroll_end(animate=False)

    def action_close(self) -> None:
        self.dismiss(None)
