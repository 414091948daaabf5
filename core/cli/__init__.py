"""The `primer` command: the headless twin of the TUI.

Every handler raises `PrimerError` for bad input; `main` prints it as one line
and exits 2, so users never see a traceback for a mistake of theirs.
"""

import argparse
import sys
from collections.abc import Sequence

from core import __version__
from core.cli import (
    casestudy_cmd,
    compare_cmd,
    demo_cmds,
    episodes_cmds,
    label_cmds,
    reward_cmds,
    train_cmds,
    tui_cmd,
)
from core.errors import PrimerError


def build_parser() -> argparse.ArgumentParser:
    # Subcommands take -w/--json too; SUPPRESS keeps them from overwriting the top-level value.
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument(
        "-w",
        "--workspace",
        metavar="DIR",
        default=argparse.SUPPRESS,
        help="workspace folder (default: $PRIMER_WORKSPACE, else data/workspace)",
    )
    common.add_argument(
        "--json", action="store_true", default=argparse.SUPPRESS, help="print machine-readable JSON"
    )
    parser = argparse.ArgumentParser(
        prog="primer",
        description="Design reinforcement-learning agents by interaction: record episodes, "
        "label goal states, train discriminators and PPO primitives from them, and demonstrate "
        "tasks with those primitives.",
    )
    parser.add_argument("--version", action="version", version=f"primer {__version__}")
    parser.add_argument(
        "-w",
        "--workspace",
        metavar="DIR",
        default=None,
        help="workspace folder (default: $PRIMER_WORKSPACE, else data/workspace)",
    )
    parser.add_argument("--json", action="store_true", default=False, help="print machine-readable JSON")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    episodes_cmds.register(sub, common)
    label_cmds.register(sub, common)
    train_cmds.register(sub, common)
    demo_cmds.register(sub, common)
    reward_cmds.register(sub, common)
    casestudy_cmd.register(sub, common)
    compare_cmd.register(sub, common)
    tui_cmd.register(sub, common)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        code: int = args.func(args)
        return code
    except PrimerError as exc:
        print(f"primer: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("primer: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    sys.exit(main())
