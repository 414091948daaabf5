"""`primer tui`: prepare the workspace, then hand over to the Textual app.

The app is imported only here, lazily, so the engine and every other command
stay free of textual. On first use the default workspace is created for
the default env (`data/defaults.json`) with 20 random episodes, so `make run` opens
something to label.
"""

import argparse
import importlib
import sys

from core.cli.config_cmd import add_job_options
from core.cli.episodes_cmds import record_with_progress
from core.cli.output import bounded, integer
from core.common.errors import PrimerError
from core.common.paths import DEFAULT_WORKSPACE, expand, resolve_workspace
from core.common.text import path_text
from core.envs.env import validate_env
from core.store.defaults import default_env
from core.store.demonstrations import SEGMENT_STEPS
from core.store.workspace import Workspace

DEFAULT_EPISODES = 20
PROTOCOLS = ("auto", "kitty", "sixel", "halfcell", "unicode")
SCREENS = ("episodes", "label", "goals", "jobs", "demo", "judge", "compare")
DEFAULT_COMPARE = "data/compare"


def ensure_default_workspace(root: object) -> None:
    if Workspace.exists(DEFAULT_WORKSPACE) or root != DEFAULT_WORKSPACE:
        return
    env_id = default_env()
    print(f"first run: creating {DEFAULT_WORKSPACE} for {env_id} with {DEFAULT_EPISODES} random episodes")
    info = validate_env(env_id)
    with Workspace.create(DEFAULT_WORKSPACE, info.env_id) as ws:
        record_with_progress(ws, DEFAULT_EPISODES, seed=0)


def check_terminal() -> None:
    """The app draws on a terminal and reads keys from it; without one it would wait forever."""
    # Textual draws on stderr: redirected to a file, the file would get the screen.
    ends = (("stdin", sys.stdin), ("stdout", sys.stdout), ("stderr", sys.stderr))
    missing = [name for name, f in ends if f is None or not f.isatty()]
    if missing:
        raise PrimerError(
            f"the app needs a terminal ({', '.join(missing)} {'is' if missing[1:] == [] else 'are'}"
            " not one); "
            "the headless commands (`primer --help`) work without"
        )


def cmd_tui(args: argparse.Namespace) -> int:
    root = resolve_workspace(args.workspace)
    ensure_default_workspace(root)
    ws = Workspace.open(root)  # fails clearly before the screen is taken over
    try:
        if args.screen == "label" and args.episode is None:
            from core.store.episodes import list_episodes

            eps = list_episodes(ws)
            if not eps:
                raise PrimerError("no episodes to label yet: `primer record --episodes 20`")
            args.episode = eps[0].id
        if args.episode is not None:
            from core.store.episodes import get_episode

            get_episode(ws, args.episode)
        if args.goal is not None:
            from core.store.goals import get_goal

            get_goal(ws, args.goal)
        primitives = None
        if args.screen == "demo":
            from core.feedback.previews import parse_menu
            from core.store.demonstrations import close_stale_demos

            primitives = [m.label for m in parse_menu(ws, args.primitives)]
            close_stale_demos(ws)
        if args.screen == "judge":
            from core.learn.primitives import get_primitive

            names = [n for n in (args.primitives or "").split(",") if n]
            if len(names) != 1:
                raise PrimerError(
                    "--screen judge needs the primitive whose behaviour to judge: --primitives NAME"
                )
            get_primitive(ws, names[0])
            primitives = names
    finally:
        ws.close()
    compare = expand(args.compare, "--compare")
    if (args.screen == "compare" or args.compare != DEFAULT_COMPARE) and not compare.is_dir():
        if compare.exists():
            raise PrimerError(
                f"--compare takes the folder of a comparison, and {path_text(compare)} is not one"
            )
        raise PrimerError(f"no comparison at {compare}: run `primer compare NAME -w {compare}` first")
    check_terminal()  # last: every mistake in the arguments is reported first
    launch = importlib.import_module("tui.launch")
    result: int = launch.run(
        root,
        screen=args.screen,
        goal=args.goal,
        episode=args.episode,
        image_protocol=args.image_protocol,
        primitives=primitives,
        segment=args.segment,
        seed=args.seed,
        compare=compare,
    )
    return result


def register(sub: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("tui", parents=[common], help="open the terminal app")
    p.add_argument("--screen", choices=SCREENS, default="episodes")
    p.add_argument("--goal", metavar="G", help="goal to label (label screen)")
    p.add_argument("--episode", type=integer, metavar="ID", help="episode to open")
    p.add_argument(
        "--primitives",
        metavar="A,B,C",
        help="demonstration menu (demo screen; default: every primitive), or the primitive to judge"
        " (judge screen)",
    )
    bounded(
        p.add_argument(
            "--segment", type=integer, default=20, metavar="N", help="steps per choice (demo screen)"
        ),
        SEGMENT_STEPS,
    )
    p.add_argument("--seed", type=integer, help="reset seed of the demonstration (demo screen)")
    p.add_argument(
        "--compare",
        metavar="DIR",
        default=DEFAULT_COMPARE,
        help="folder of a `primer compare` run to show (compare screen, C on the goals screen)",
    )
    p.add_argument(
        "--image-protocol",
        choices=PROTOCOLS,
        default="auto",
        help="how frames are drawn; auto detects the terminal (halfcell under tmux/SSH)",
    )
    add_job_options(p)
    p.set_defaults(func=cmd_tui)
