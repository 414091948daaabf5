"""CLI commands for demonstrations and comparisons: demo, demos, comparisons."""

import argparse
import importlib
import sys
from pathlib import Path

from core.cli.episodes_cmds import open_ws
from core.cli.option_flags import add_end_flags, goal_end
from core.cli.output import bounded, emit_json, integer, said_damaged, table
from core.cli.tui_cmd import check_terminal
from core.common.errors import PrimerError
from core.common.paths import resolve_workspace
from core.common.progress import Progress
from core.common.text import number_text, path_text
from core.feedback.demonstration import verify_demo
from core.feedback.previews import parse_menu
from core.feedback.scripted_demonstrator import DEMONSTRATIONS
from core.store.comparisons import (
    SOURCES,
    export_comparisons,
    import_comparisons,
    list_comparisons,
    parse_sources,
)
from core.store.demonstrations import SEGMENT_STEPS, close_stale_demos, get_demo, list_demos


def cmd_demo(args: argparse.Namespace) -> int:
    ends = goal_end(args)  # the flags are said before the workspace is read
    with open_ws(args) as ws:
        close_stale_demos(ws)
        menu = parse_menu(ws, args.primitives, ends)
        if args.scripted is None:
            if args.episodes is not None:
                raise PrimerError(
                    "--episodes is for --scripted demonstrations; a person demonstrates one at a time"
                )
        else:
            from core.feedback.scripted_demonstrator import run_scripted

            episodes = args.episodes if args.episodes is not None else 1
            with Progress(
                episodes, f"scripted demonstrations ({args.scripted})", enabled=False if args.json else None
            ) as bar:
                report = run_scripted(
                    ws,
                    args.scripted,
                    menu,
                    episodes,
                    seed=args.seed,
                    segment=args.segment,
                    depth=args.depth,
                    progress=lambda k, n: bar.advance(),
                )
            if args.json:
                emit_json(report)
            else:
                print(
                    f"{report['episodes']} demonstrations, {report['succeeded']} succeeded, "
                    f"{report['choices']} choices, {report['comparisons']} comparisons, {report['seconds']} s"
                )
            return 0
    check_terminal()  # the demonstration screen reads keys; without a terminal it would wait forever
    launch = importlib.import_module("tui.launch")
    result: int = launch.run(
        resolve_workspace(args.workspace),
        screen="demo",
        primitives=[m.label for m in menu],
        segment=args.segment,
        seed=args.seed,
        image_protocol=args.image_protocol,
        ends=ends,
    )
    return result


def cmd_demos(args: argparse.Namespace) -> int:
    with open_ws(args) as ws:
        close_stale_demos(ws)
        if args.verify is not None:
            problems = verify_demo(ws, args.verify)
            if args.json:
                emit_json({"demo": args.verify, "exact": not problems, "problems": problems})
            else:
                print("\n".join(problems) if problems else f"demonstration {args.verify} replays exactly")
            return 1 if problems else 0
        damaged: list[str] = []  # a damaged row hides no other: the rest are listed, it is said
        demos = list_demos(ws, damaged)
    said_damaged(damaged)
    if args.json:
        emit_json([d.to_json() for d in demos])
    elif not demos:
        print(
            "no other demonstrations"
            if damaged
            else "no demonstrations yet: `primer demo --primitives a,b,c`"
        )
    else:
        print(
            table(
                [
                    (
                        d.id,
                        d.seed,
                        d.who,
                        d.state,
                        d.choices,
                        number_text(d.ret),
                        "yes" if d.success else "",
                        d.episode_id,
                    )
                    for d in demos
                ],
                ["id", "seed", "who", "state", "choices", "return", "success", "episode"],
            )
        )
    return 1 if damaged else 0


NOT_FOR = {
    "list": ("file", "no_verify", "force"),
    "export": ("demo", "no_verify"),
    "import": ("source", "demo", "force"),
}
"""What each action of `primer comparisons` does not take: given, it is refused, not ignored."""


def cmd_comparisons(args: argparse.Namespace) -> int:
    given = [k for k in NOT_FOR[args.action] if getattr(args, k) not in (None, False)]
    if given:
        flags = ", ".join("FILE" if k == "file" else f"--{k.replace('_', '-')}" for k in given)
        raise PrimerError(f"{flags}: not for `primer comparisons {args.action}`")
    sources = parse_sources(args.source, "--source") if args.source is not None else None
    with open_ws(args) as ws:
        if args.action == "import":
            if not args.file:
                raise PrimerError("usage: primer comparisons import FILE.jsonl")
            notes: list[str] = []
            n = import_comparisons(ws, Path(args.file), verify=not args.no_verify, notes=notes)
            already = "" if n else ": the workspace has every comparison in it already"
            print(f"imported {n} comparison{'' if n == 1 else 's'} from {path_text(args.file)}{already}")
            for note in notes:
                print(f"primer: {note}", file=sys.stderr)
            return 0
        if args.action == "export":
            if not args.file:
                raise PrimerError("usage: primer comparisons export FILE.jsonl")
            n, left_out = export_comparisons(ws, args.file, sources, force=args.force)
            print(f"wrote {n} comparison{'' if n == 1 else 's'} to {path_text(args.file)}")
            if left_out:
                pairs = "pair" if left_out == 1 else "pairs"
                print(
                    f"left out {left_out} {pairs} of one segment twice (two menu items took the same"
                    " steps): such a pair teaches nothing, and an import refuses it",
                    file=sys.stderr,
                )
            return 0
        if args.demo is not None:
            get_demo(ws, args.demo)  # an id with no demonstration is said as such
        comps = list_comparisons(ws, sources, args.demo)
    if args.json:
        emit_json([c.to_json() for c in comps])
    elif not comps and (sources or args.demo is not None):
        asked = [
            f"source {', '.join(sources)}" if sources else "",
            f"demonstration {args.demo}" if args.demo is not None else "",
        ]
        print(f"no comparisons of {' and '.join(a for a in asked if a)}")
    elif not comps:
        print("no comparisons yet: they come from demonstrations (`primer demo`) and the judge (`j`)")
    else:
        print(
            table(
                [
                    (c.id, c.source, c.who, c.demo_id, c.decision, c.better_label, c.worse_label)
                    for c in comps
                ],
                ["id", "source", "who", "demo", "decision", "better", "worse"],
            )
        )
    return 0


def register(sub: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:  # type: ignore[type-arg]
    from core.cli.tui_cmd import PROTOCOLS

    p = sub.add_parser(
        "demo",
        parents=[common],
        help="demonstrate by choosing primitives (opens the TUI), or run the scripted demonstrator",
    )
    p.add_argument(
        "--primitives",
        metavar="A,B,C",
        help="the menu: primitive names, or repeat:ACTION (default: every primitive, at most 9)",
    )
    bounded(
        p.add_argument(
            "--segment", type=integer, default=20, metavar="N", help="steps per choice (default 20)"
        ),
        SEGMENT_STEPS,
    )
    p.add_argument("--seed", type=integer, help="reset seed (scripted: of the first demonstration)")
    p.add_argument(
        "--scripted",
        metavar="PLAN",
        help="run the scripted demonstrator, e.g. pendulum:swing-up (data/presets/)",
    )
    bounded(
        p.add_argument(
            "--episodes", type=integer, metavar="K", help="scripted demonstrations to run (default 1)"
        ),
        DEMONSTRATIONS,
    )
    p.add_argument(
        "--depth", type=integer, metavar="D", help="scripted look-ahead depth (default: the plan's)"
    )
    add_end_flags(p, "every goal primitive on the menu runs as an option: it")
    p.add_argument("--image-protocol", choices=PROTOCOLS, default="auto", help="how frames are drawn")
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser("demos", parents=[common], help="list demonstrations, or check one replays exactly")
    p.add_argument(
        "--verify", type=integer, metavar="ID", help="recompute demonstration ID from what is stored"
    )
    p.set_defaults(func=cmd_demos)

    p = sub.add_parser(
        "comparisons",
        parents=[common],
        help="list comparisons, or export/import them as JSONL",
        usage="primer comparisons [--source S] [--demo ID] [--json] | primer comparisons export|import FILE",
    )
    p.add_argument("action", nargs="?", choices=("list", "export", "import"), default="list")
    p.add_argument("file", nargs="?", metavar="FILE.jsonl")
    p.add_argument("--source", metavar="S", help=f"only these sources ({', '.join(SOURCES)})")
    p.add_argument("--demo", type=integer, metavar="ID", help="only this demonstration's")
    p.add_argument("--no-verify", action="store_true", help="import without replaying each segment")
    p.add_argument("--force", action="store_true", help="export: overwrite FILE if it exists")
    p.set_defaults(func=cmd_comparisons)
