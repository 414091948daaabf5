"""CLI commands for workspaces and episodes: init, record, episodes, frame, export, import."""

import argparse
import sys
import time
from pathlib import Path

from core.cli.output import bounded, emit_json, integer, plural, said_damaged, table, when
from core.common.paths import resolve_workspace
from core.common.progress import Progress
from core.common.text import path_text, shown
from core.envs.env import validate_env
from core.store.episode_import import import_episode
from core.store.episodes import (
    RECORD_EPISODES,
    EpisodeInfo,
    export_episode,
    get_episode,
    list_episodes,
    record,
)
from core.store.frames import FRAME_WIDTH, write_frame_png
from core.store.workspace import Workspace


def open_ws(args: argparse.Namespace) -> Workspace:
    return Workspace.open(resolve_workspace(args.workspace))


def cmd_init(args: argparse.Namespace) -> int:
    root = resolve_workspace(args.workspace)
    info = validate_env(args.env)
    ws = Workspace.create(root, info.env_id)
    ws.close()
    if args.json:
        emit_json({"workspace": str(root), "env_id": info.env_id})
    else:
        print(f"created workspace {root} for {info.env_id}")
    return 0


def record_with_progress(
    ws: Workspace,
    episodes: int,
    seed: int | None,
    quiet: bool = False,
    policy: str = "random",
    already: list[int] | None = None,
) -> list[EpisodeInfo]:
    chosen = None
    if policy != "random":
        from core.learn.over_policy import load_any_policy

        chosen = load_any_policy(ws, policy)
    with Progress(episodes, "recording", enabled=False if quiet else None) as bar:
        return record(
            ws,
            episodes,
            seed=seed,
            policy=chosen,
            on_episode=lambda e: bar.advance(note=f"episode {e.id}: {e.length} steps"),
            already=already,
        )


def _spans(numbers: list[int]) -> str:
    """`8..12, 15, 17..18`: runs of consecutive numbers."""
    runs: list[list[int]] = []
    for n in sorted(numbers):
        if runs and n == runs[-1][1] + 1:
            runs[-1][1] = n
        else:
            runs.append([n, n])
    return ", ".join(f"{a}" if a == b else f"{a}..{b}" for a, b in runs)


def cmd_record(args: argparse.Namespace) -> int:
    with open_ws(args) as ws:
        t0 = time.monotonic()
        already: list[int] = []
        infos = record_with_progress(
            ws, args.episodes, args.seed, quiet=args.json, policy=args.policy, already=already
        )
        dt = time.monotonic() - t0
    if args.json:
        emit_json([e.to_json() for e in infos])
    else:
        steps = sum(e.length for e in infos)
        numbers = [e.id for e in infos]  # another command recording at once may have taken some between
        ids = f"id {numbers[0]}" if len(numbers) == 1 else f"ids {_spans(numbers)}"
        said = f": {ids}" if numbers else ""
        print(f"recorded {plural(len(infos), 'episode')} ({plural(steps, 'step')}) in {dt:.1f}s{said}")
    if already:
        print(
            f"{plural(len(already), 'episode')} of these seeds and policy the workspace holds already"
            f" (ids {_spans(already)}): not stored again",
            file=sys.stderr,
        )
    return 0


def cmd_episodes(args: argparse.Namespace) -> int:
    damaged: list[str] = []  # a damaged row hides no other: the rest are listed, it is said
    with open_ws(args) as ws:
        infos = list_episodes(ws, damaged)
    said_damaged(damaged)
    if args.json:
        emit_json([e.to_json() for e in infos])
        return 1 if damaged else 0
    if not infos:
        print("no other episodes" if damaged else "no episodes yet: `primer record --episodes 20`")
        return 1 if damaged else 0
    rows = [
        (
            e.id,
            e.env_id,
            e.seed,
            e.length,
            e.ret,
            e.source,
            e.policy,
            "terminated" if e.terminated else "truncated" if e.truncated else "",
        )
        for e in infos
    ]
    print(table(rows, ["id", "env_id", "seed", "length", "return", "source", "policy", "end"]))
    return 1 if damaged else 0


def cmd_frame(args: argparse.Namespace) -> int:
    with open_ws(args) as ws:
        out = write_frame_png(ws, args.episode, args.step, args.out, width=args.width, force=args.force)
    if args.json:
        emit_json({"episode": args.episode, "step": args.step, "out": str(out)})
    else:
        print(f"wrote {path_text(out)}")
    return 0


def cmd_export_episode(args: argparse.Namespace) -> int:
    with open_ws(args) as ws:
        info = export_episode(ws, args.episode, args.out, force=args.force)
    if args.json:
        emit_json({"episode": info.id, "out": args.out})
    else:
        print(f"wrote episode {info.id} ({info.length} steps) to {path_text(args.out)}")
    return 0


def cmd_import_episode(args: argparse.Namespace) -> int:
    with open_ws(args) as ws:
        info = import_episode(ws, Path(args.file))
    if args.json:
        emit_json(info.to_json())
    else:
        print(f"imported {path_text(args.file)} as episode {info.id} ({info.length} steps)")
    return 0


def cmd_show_episode(args: argparse.Namespace) -> int:
    with open_ws(args) as ws:
        info = get_episode(ws, args.episode)
    if args.json:
        emit_json(info.to_json())
    else:
        fields = info.to_json() | {"return": round(info.ret, 2), "created_at": when(info.created_at)}
        for k, v in fields.items():
            print(f"{k:>11}: {shown(str(v))}")  # one line each, whatever a row holds
    return 0


def register(sub: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("init", parents=[common], help="create a workspace for an environment")
    p.add_argument("--env", required=True, metavar="ENV_ID", help="Gymnasium id, e.g. CartPole-v1")
    p.set_defaults(func=cmd_init)

    p = sub.add_parser("record", parents=[common], help="record episodes")
    bounded(p.add_argument("--episodes", type=integer, required=True, metavar="N"), RECORD_EPISODES)
    p.add_argument(
        "--seed", type=integer, metavar="S", help="first reset seed (default: after the last used)"
    )
    p.add_argument(
        "--policy", default="random", metavar="NAME", help="random (default) or a primitive's name"
    )
    p.set_defaults(func=cmd_record)

    p = sub.add_parser("episodes", parents=[common], help="list episodes")
    p.set_defaults(func=cmd_episodes)

    p = sub.add_parser("episode", parents=[common], help="show one episode")
    p.add_argument("episode", type=integer, metavar="ID")
    p.set_defaults(func=cmd_show_episode)

    p = sub.add_parser("frame", parents=[common], help="write one frame as a PNG (regenerated by replay)")
    p.add_argument("episode", type=integer, metavar="EPISODE")
    p.add_argument("step", type=integer, metavar="STEP")
    p.add_argument("--out", required=True, metavar="FILE.png")
    bounded(p.add_argument("--width", type=integer, metavar="PX", help="scale to this width"), FRAME_WIDTH)
    p.add_argument("--force", action="store_true", help="overwrite FILE if it exists")
    p.set_defaults(func=cmd_frame)

    p = sub.add_parser("export-episode", parents=[common], help="write an episode as .npz")
    p.add_argument("episode", type=integer, metavar="ID")
    p.add_argument("--out", required=True, metavar="FILE.npz")
    p.add_argument("--force", action="store_true", help="overwrite FILE if it exists")
    p.set_defaults(func=cmd_export_episode)

    p = sub.add_parser(
        "import-episode", parents=[common], help="read an exported episode, checking it replays"
    )
    p.add_argument("file", metavar="FILE.npz")
    p.set_defaults(func=cmd_import_episode)
