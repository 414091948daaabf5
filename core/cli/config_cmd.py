"""`primer config`: the workspace's job settings (where jobs run, how many at once), and the
`--backend` / `--slots` / `--address` options a command that starts jobs takes to override
them for the jobs it starts."""

import argparse
from typing import Any

from core.cli.output import bounded, emit_json, integer, table, typed
from core.common.paths import resolve_workspace
from core.jobs.backends import BACKEND_NAMES, BACKENDS, all_options
from core.jobs.settings import (
    SLOTS,
    JobSettings,
    clear_override,
    override_settings,
    save_settings,
    stored_settings,
)
from core.store.workspace import Workspace


def add_job_options(p: argparse.ArgumentParser, default_slots: int | None = None) -> None:
    """The options of a command that starts jobs."""
    g = p.add_argument_group("where its jobs run (default: the workspace's `primer config`)")
    g.add_argument("--backend", choices=BACKEND_NAMES, default=None, help=_BACKEND_HELP)
    slots = f" (default {default_slots}: two cores)" if default_slots else ""
    bounded(
        g.add_argument("--slots", type=integer, default=None, metavar="N", help=f"jobs at a time{slots}"),
        SLOTS,
    )
    for key, (backend, option) in all_options().items():
        if option.flag:
            flag = g.add_argument(
                option.flag,
                dest=key,
                type=typed(option.default),
                default=None,
                metavar=option.name.upper(),
                help=f"{backend.name}: {option.about} (default: the workspace's setting)",
            )
            if option.bound:
                bounded(flag, option.bound)


_BACKEND_HELP = "where the jobs' work runs: " + "; ".join(f"{b.name}, {b.about}" for b in BACKENDS.values())


def apply_job_options(args: argparse.Namespace) -> None:
    """A command's job options as this process's override (checked now, before any work);
    an earlier command's in the same process are gone."""
    clear_override()
    if getattr(args, "slots", None) is not None and args.slots < 1:
        from core.common.errors import PrimerError

        raise PrimerError("--slots must be at least 1")
    flagged = [key for key, (_, option) in all_options().items() if option.flag]
    override_settings(
        backend=getattr(args, "backend", None),
        slots=getattr(args, "slots", None),
        **{key: getattr(args, key, None) for key in flagged},
    )


def cmd_config(args: argparse.Namespace) -> int:
    with Workspace.open(resolve_workspace(args.workspace)) as ws:
        # Damaged settings are an error that says to --reset.
        settings = JobSettings() if args.reset else stored_settings(ws)
        changes = _changes(args)
        if changes or args.reset:
            settings = settings.changed(**changes)
            save_settings(ws, settings)
    if args.json:
        emit_json(settings.to_json())
        return 0
    rows = [(k, v if v != "" else "(none)", _ABOUT[k]) for k, v in settings.to_json().items()]
    print(table(rows, ["setting", "value", "meaning"]))
    return 0


def _changes(args: argparse.Namespace) -> dict[str, Any]:
    given = {"backend": args.set_backend, "slots": args.set_slots}
    given.update({key: getattr(args, f"set_{key}") for key in all_options()})
    return {k: v for k, v in given.items() if v is not None}


_ABOUT = {
    "backend": "where a job's work runs: " + ", ".join(BACKEND_NAMES),
    "slots": "jobs that run at once; more wait in the queue",
    **{key: f"{backend.name}: {option.about}" for key, (backend, option) in all_options().items()},
}


def register(sub: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "config", parents=[common], help="show or change where the workspace's jobs run and how many at once"
    )
    p.add_argument("--backend", dest="set_backend", choices=BACKEND_NAMES, default=None)
    bounded(p.add_argument("--slots", dest="set_slots", type=integer, default=None, metavar="N"), SLOTS)
    for key, (_, option) in all_options().items():
        flag = p.add_argument(
            "--" + key.replace("_", "-"),
            dest=f"set_{key}",
            type=typed(option.default),
            default=None,
            metavar=option.name.upper(),
            help=option.about + ("; '' clears it" if isinstance(option.default, str) else ""),
        )
        if option.bound:
            bounded(flag, option.bound)
    p.add_argument("--reset", action="store_true", help="back to the defaults (local, one slot)")
    p.set_defaults(func=cmd_config)
