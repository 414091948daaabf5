"""`primer casestudy NAME`: an env kit's case study end to end, with scripted users."""

import argparse
import contextlib
import sys
from pathlib import Path

from core.cli.config_cmd import add_job_options
from core.cli.output import emit_json, integer
from core.common.errors import PrimerError
from core.common.paths import resolve_workspace
from core.common.progress import Progress
from core.common.stats import success_title
from core.common.text import path_text
from core.store.workspace import Workspace


class PhaseProgress:
    """One progress bar per phase, on stderr (silent when stderr is not a terminal)."""

    def __init__(self, enabled: bool | None) -> None:
        self.enabled = enabled
        self.phase: str | None = None
        self.bar: Progress | None = None

    def __call__(self, phase: str, done: int, total: int) -> None:
        if phase != self.phase:
            self.close()
            self.phase = phase
            self.bar = Progress(total, phase, enabled=self.enabled).__enter__()
        assert self.bar is not None
        self.bar.total = max(total, 1)
        self.bar.advance(done - self.bar.done)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.__exit__(None, None, None)
            self.bar = None


def jobs_run_on(workspaces: list[Path], again: str) -> KeyboardInterrupt:
    """The interruption of a command that waited on jobs in `workspaces`, saying what became of
    them: they run on (each in its own process), and running the command `again` picks them up."""
    from core.jobs import TERMINAL, list_jobs

    live = []
    for root in workspaces:
        with contextlib.suppress(PrimerError), Workspace.open(root) as ws:
            if any(j.state not in TERMINAL for j in list_jobs(ws, [])):
                live.append(root)
    if not live:
        return KeyboardInterrupt(f"`{again}` picks up where it stopped")
    where = " ".join(f"-w {path_text(p)}" for p in live[:3]) + (" ..." if len(live) > 3 else "")
    return KeyboardInterrupt(
        f"the jobs it started run on (`primer jobs {where}` lists them, `primer job cancel ID` stops"
        f" one); `{again}` picks them up"
    )


def add_set_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="a budget other than the study's own, e.g. --set task_steps=1000000 (repeatable; a "
        "wrong field lists them)",
    )


def cmd_casestudy(args: argparse.Namespace) -> int:
    from core.study.casestudy import find_study, parse_settings, run_casestudy, study_config

    study = find_study(args.study)
    cfg = study_config(study, **parse_settings(args.set), seed=args.seed)
    root = resolve_workspace(args.workspace)
    ws = Workspace.open(root) if Workspace.exists(root) else Workspace.create(root, study.env_id)
    bar = PhaseProgress(False if args.json else None)
    try:
        with ws:
            report = run_casestudy(ws, cfg, bar, study, slots=args.slots or 2)
    except KeyboardInterrupt:
        raise jobs_run_on([root], f"primer casestudy {args.study} -w {path_text(root)}") from None
    finally:
        bar.close()
    if args.json:
        emit_json(report.to_json())
        return 0
    for p in report.phases:
        extra = ", ".join(f"{k} {v}" for k, v in p.items() if k not in ("phase", "seconds", "rounds"))
        print(f"{p['phase']:>22}: {p['seconds']:.0f}s  {extra}")
    for name in (study.task, "bc"):
        lnd, smp = report.final[name].success, report.final[name].success_sampled
        print(
            f"{name}: {success_title(lnd.name)} {lnd.rate:.2f} [{lnd.ci95[0]:.2f}, {lnd.ci95[1]:.2f}]"
            f" on 100 unseen seeds with its most likely actions, {smp.rate:.2f} sampling them"
        )
    print(f"wall time {report.wall_seconds}s", file=sys.stderr)
    return 0


def register(sub: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "casestudy",
        parents=[common],
        help="run an env kit's case study headlessly with scripted users (resumes if interrupted)",
    )
    p.add_argument(
        "study", metavar="NAME", help="the case study (its env kit's name; a wrong one lists them)"
    )
    p.add_argument("--seed", type=integer, default=0, help="seed of the whole run (default 0)")
    add_set_option(p)
    add_job_options(p, default_slots=2)
    p.set_defaults(func=cmd_casestudy)
