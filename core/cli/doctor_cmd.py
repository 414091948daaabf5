"""CLI command `doctor`: check a workspace and repair what can be repaired safely."""

import argparse

from core.cli.doctor import doctor
from core.cli.output import emit_json
from core.common.paths import resolve_workspace
from core.common.text import shown

REPAIRABLE = ("leftover", "orphan", "legacy")
"""The findings `--repair` fixes; only they are pointed to it."""


def cmd_doctor(args: argparse.Namespace) -> int:
    report = doctor(resolve_workspace(args.workspace), repair=args.repair)
    if args.json:
        emit_json(report.to_json())
    else:
        for f in report.findings:
            state = "repaired" if f.repaired else "note" if f.kind == "note" else "problem"
            # One line each: a file name may hold a newline (`shown` writes it as \n).
            print(f"{state:>8}  {f.kind:<8}  {shown(f.path)}: {shown(f.problem)}")
        left = len(report.problems)
        verdict = "no problems" if not left else f"{left} problem{'s' if left > 1 else ''} left"
        repairable = any(f.kind in REPAIRABLE and not f.repaired for f in report.findings)
        hint = ""
        if repairable and not args.repair:
            hint = " (`primer doctor --repair` fixes leftovers and old formats)"
        print(f"{shown(str(report.workspace))}: {report.checked} files checked, {verdict}{hint}")
    return 0 if not report.problems else 1


def register(sub: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "doctor",
        parents=[common],
        help="check the database and every file of a workspace; --repair fixes what is safe to fix",
    )
    p.add_argument(
        "--repair",
        action="store_true",
        help="remove leftovers (dead writers' temporary files, orphaned files) and convert old SB3 zips",
    )
    p.set_defaults(func=cmd_doctor)
