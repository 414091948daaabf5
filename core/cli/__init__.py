"""The `primer` command: the headless twin of the TUI.

Every handler raises `PrimerError` for bad input; `main` prints it as one line
and exits 2, so users never see a traceback for a mistake of theirs.
"""

import argparse
import errno
import os
import re
import sqlite3
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

from core import __version__
from core.cli import (
    casestudy_cmd,
    compare_cmd,
    config_cmd,
    demo_cmds,
    doctor_cmd,
    episodes_cmds,
    label_cmds,
    reward_cmds,
    train_cmds,
    tui_cmd,
)
from core.cli.output import OutputError, TerminalSafe
from core.common.errors import Bound, PrimerError
from core.common.paths import DEFAULT_WORKSPACE, resolve_workspace
from core.common.text import shown
from core.feedback.scripted_demonstrator import DEPTH
from core.learn.ppo import CANDIDATES, PPO_STEPS
from core.store.workspace import DB_NAME, SET_ASIDE, explain

MAX_INT = 2**62
MAX_SEED = 2**32 - 1

WORKSPACE_HELP = f"workspace folder (default: $PRIMER_WORKSPACE, else {DEFAULT_WORKSPACE})".replace("%", "%%")


class Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line (its subcommands are made of this class too)."""

    def error(self, message: str) -> NoReturn:
        print(f"primer: error: {shown(message, MAX_ERROR)} (see `{self.prog} --help`)", file=sys.stderr)
        raise SystemExit(2)

    _intermixing = False

    def parse_known_args(  # type: ignore[override]
        self, args: Sequence[str] | None = None, namespace: argparse.Namespace | None = None
    ) -> tuple[argparse.Namespace, list[str]]:
        # Options may come between positionals (`comparisons import --no-verify FILE`): plain
        # argparse takes all positionals at their first run and refuses the rest. Intermixed
        # parsing cannot hold subcommands, so the top level parses as usual.
        args = _numbers_as_values(list(sys.argv[1:] if args is None else args))
        for arg in args:
            # argparse takes `-3:-1` for an option (it is no negative number) and then reports a
            # missing positional; no option of Primer's starts with a digit.
            if isinstance(arg, str) and re.fullmatch(r"-\d+:-?\d+", arg):
                self.error(f"bad range {arg!r}: steps and episode ids are never negative")
        nested = any(a.nargs in (argparse.PARSER, argparse.REMAINDER) for a in self._actions)
        if self._intermixing or nested:
            return super().parse_known_args(args, namespace)
        self._intermixing = True
        try:
            return self.parse_known_intermixed_args(args, namespace)
        finally:
            self._intermixing = False


NUMBER_LIKE = re.compile(r"-(inf(inity)?|nan|(\d+\.?\d*|\.\d+)e[+-]?\d+)", re.IGNORECASE)
"""A negative number argparse takes for an option (it knows only `-5` and `-.5`): `-inf`, `-1e5`."""


def _numbers_as_values(args: list[Any]) -> list[Any]:
    """`--end-prob -inf` as `--end-prob=-inf`: no option of Primer's looks like a number, so
    such a word is the value of the option before it (which then checks its range and says
    why it is refused), not an unknown option that leaves that one "expecting one argument"."""
    out: list[Any] = []
    for arg in args:
        prev = out[-1] if out else None
        if (
            isinstance(arg, str)
            and NUMBER_LIKE.fullmatch(arg)
            and isinstance(prev, str)
            and prev.startswith("--")
            and "=" not in prev
        ):
            out[-1] = f"{prev}={arg}"
        else:
            out.append(arg)
    return out


STORED = Bound(0, MAX_INT - 1, "the largest whole number Primer stores")
SEEDS = Bound(0, MAX_SEED, "Gymnasium's seeds are 32-bit")
NAMED = {"steps": PPO_STEPS, "candidates": CANDIDATES, "depth": DEPTH}
"""Flags whose bound is the same in every command; the rest are checked by what they set."""


def check_numbers(args: argparse.Namespace, parser: argparse.ArgumentParser) -> None:
    """No number on the command line is out of its range: a flag's own where it has one, else
    no negative number and none past what SQLite holds (seeds: Gymnasium's 32 bits)."""
    actions = _actions_of(parser, args.command)
    for key, value in vars(args).items():
        if not isinstance(value, int) or isinstance(value, bool):
            continue
        action = actions.get(key)
        bound = getattr(action, "bound", None) or NAMED.get(key) or (SEEDS if "seed" in key else STORED)
        bound.check(_named(action, key), value)


def _actions_of(parser: argparse.ArgumentParser, command: str) -> dict[str, argparse.Action]:
    """The arguments of `command`'s parser, by where they are stored."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction) and command in action.choices:
            return {a.dest: a for a in action.choices[command]._actions}
    return {}


def _named(action: argparse.Action | None, key: str) -> str:
    """A flag as the user typed it (`--episodes`), a positional as its help shows it (`ID`)."""
    if action is None:
        return f"--{key.replace('_', '-')}"
    if action.option_strings:
        return max(action.option_strings, key=len)
    shown_as = str(action.metavar or key.upper())
    return shown_as if shown_as.lower() == key.lower() else f"{key.replace('_', ' ')} {shown_as}"


PATHS = {"workspace", "out", "file", "export", "compare", "preset", "scripted", "what"}
"""Arguments that are (or may be) file names: a file system takes any bytes there."""


def check_text(args: argparse.Namespace) -> None:
    """No name or other text on the command line is anything but UTF-8: a byte that is not
    (argv's surrogate escapes) could be neither stored nor looked up. No file name is empty."""
    for key, value in vars(args).items():
        values = value if isinstance(value, list) else [value]
        for text in values:
            if key in PATHS and text == "":  # Path("") is the current folder
                raise PrimerError(f"the {key.replace('_', ' ')} name given is empty")
            if key not in PATHS and isinstance(text, str) and not _is_utf8(text):
                raise PrimerError(f"the {key.replace('_', ' ')} '{shown(text)}' is not valid UTF-8 text")


def _is_utf8(text: str) -> bool:
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        return False
    return True


def build_parser() -> argparse.ArgumentParser:
    # Subcommands take -w/--json too; SUPPRESS keeps them from overwriting the top-level value.
    common = Parser(add_help=False)
    common.add_argument(
        "-w",
        "--workspace",
        metavar="DIR",
        default=argparse.SUPPRESS,
        help=WORKSPACE_HELP,
    )
    common.add_argument(
        "--json", action="store_true", default=argparse.SUPPRESS, help="print machine-readable JSON"
    )
    parser = Parser(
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
        help=WORKSPACE_HELP,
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
    config_cmd.register(sub, common)
    doctor_cmd.register(sub, common)
    tui_cmd.register(sub, common)
    return parser


_COLOURS = re.compile(r"\x1b\[[0-9;]*m")


def _said_warning(message: Warning | str, category: type[Warning], *_: Any, **__: Any) -> None:
    """A library's warning (an env's checker on odd settings) in one line, its colours taken
    out and every other escape written out: never raw escapes, nor a library's source line."""
    text = " ".join(_COLOURS.sub("", str(message)).split())
    print(f"primer: warning: {shown(text, 300)}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, or a usage error already printed
        return exc.code if isinstance(exc.code, int) else 2
    if sys.stdout is None:  # started with stdout closed (`>&-`): the output goes nowhere
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115  # for the whole process
    out = sys.stdout
    if args.command != "tui":  # the app draws with escapes of its own
        sys.stdout = TerminalSafe(out)
    SET_ASIDE.clear()  # what this command moves (an earlier `main` in this process said its own)
    warnings.showwarning = _said_warning
    try:
        check_numbers(args, parser)
        check_text(args)
        config_cmd.apply_job_options(args)
        code: int = args.func(args)
        sys.stdout.flush()  # here, so a failing write is told as one (not at exit)
        if args.command != "doctor":  # doctor says what it moved in its report
            for moved, to in SET_ASIDE:
                note = f"{shown(moved)} held files no row refers to: moved to {shown(to)}"
                print(f"primer: {note}", file=sys.stderr)
        return code
    except OutputError as exc:
        return _fail(f"cannot write the output ({exc}); what the command did is kept")
    except PrimerError as exc:
        return _fail(str(exc))
    except BrokenPipeError:
        return 0
    except sqlite3.DatabaseError as exc:
        # Found mid-command (the checks on open passed): a refusing file system, or damage.
        return _fail(explain(exc, _database_of(args)))
    except OSError as exc:
        # The file system refused (permissions, a full disk): the user's to fix, not a bug.
        where = f": {exc.filename}" if exc.filename else ""
        advice = {
            errno.ENOSPC: "; the disk is full: free some space and run it again (what is stored stays)",
            errno.EROFS: "; the file system is read-only: reading commands still work",
            errno.EACCES: "; check the permissions of the workspace and its folders",
        }.get(exc.errno or 0, "")
        return _fail(f"{exc.strerror or exc}{where}{advice}")
    except UnicodeEncodeError as exc:  # a file name that is not UTF-8, used as text
        text = str(exc.object[max(0, exc.start - 20) : exc.end + 20])
        return _fail(f"'{shown(text)}' is not valid UTF-8 text")
    except MemoryError:
        return _fail("out of memory")
    except KeyboardInterrupt as exc:
        # A command that was following jobs says what became of them (they run on).
        note = f"; {shown(str(exc), MAX_ERROR)}" if str(exc) else ""
        print(f"primer: interrupted{note}", file=sys.stderr)
        return 130
    finally:
        sys.stdout = out


def _database_of(args: argparse.Namespace) -> Path:
    try:
        return resolve_workspace(getattr(args, "workspace", None)) / DB_NAME
    except PrimerError:
        return Path(DB_NAME)


MAX_ERROR = 2000
"""Characters of an error line: a name read from a file may be millions long."""


def _fail(message: str) -> int:
    # One line: line breaks fold into spaces (other runs of spaces may be part of a name).
    line = shown(re.sub(r"\s*[\r\n]+\s*", " ", message).strip(), MAX_ERROR) or "failed"
    print(f"primer: error: {line}", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
