"""CLI commands for goals and labels: goal add, goals, label, unlabel, labels, label-auto, effort."""

import argparse
from pathlib import Path

from core.cli.episodes_cmds import open_ws
from core.cli.output import bounded, emit_json, integer, said_damaged, table
from core.cli.train_cmds import parse_ignore
from core.common.errors import Bound, PrimerError
from core.common.text import path_text, shown
from core.feedback.autolabel import SUGGEST_ROUND, SUGGEST_START, label_auto, label_suggested
from core.store.effort import effort_summary
from core.store.episodes import get_episode
from core.store.goal_settings import SUPPORT_OF, parse_gamma
from core.store.goals import (
    FEATURES,
    Goal,
    add_goal,
    add_goal_from_preset,
    get_goal,
    goal_ignore,
    list_goals,
    set_goal_settings,
)
from core.store.labels import (
    export_labels,
    import_labels,
    label_counts,
    left_out_labels,
    list_labels,
    parse_steps,
    set_labels,
)


def cmd_goal_add(args: argparse.Namespace) -> int:
    from core.store.presets import Preset, load_preset, matching_preset

    with open_ws(args) as ws:
        if args.preset and args.no_preset:
            raise PrimerError("--preset and --no-preset contradict each other")
        # A shipped preset of the same name for this env proposes the settings the method needs.
        if args.preset:
            preset: Preset | None = load_preset(args.preset)
        else:
            preset = None if args.no_preset else matching_preset(ws.env_id, args.name)
        ignore = parse_ignore(ws, args.ignore)
        gamma = None if args.gamma is None else parse_gamma(args.gamma)
        given = {"absorbing": args.absorbing, "support_of": args.support_of, "gamma": gamma}
        if preset is not None:
            goal = add_goal_from_preset(
                ws, args.name, preset.name, args.features, args.description, ignore, **given
            )
        else:
            goal = add_goal(
                ws, args.name, args.features or "obs", args.description or "", ignore=ignore or (), **given
            )
    if args.json:
        emit_json(goal.to_json())
    else:
        origin = f" with the settings of preset {preset.name} (--no-preset: none)" if preset else ""
        settings = goal.settings_text()
        extra = f", {settings}" if settings != "-" else ""
        print(f"added goal {goal.name!r}{origin}: {goal.features}{extra}")
    return 0


def cmd_goal_set(args: argparse.Namespace) -> int:
    with open_ws(args) as ws:
        changes: dict[str, object] = {}
        ignore = parse_ignore(ws, args.ignore)
        if ignore is not None:
            changes["ignore"] = ignore
        if args.absorbing is not None:
            changes["absorbing"] = None if args.absorbing == "default" else args.absorbing == "on"
        if args.support_of is not None:
            changes["support_of"] = None if args.support_of == "default" else args.support_of
        if args.gamma is not None:
            changes["gamma"] = None if args.gamma == "default" else parse_gamma(args.gamma)
        if not changes:
            raise PrimerError(
                "nothing to change: give --ignore I,J|none, --absorbing on|off|default,"
                f" --support-of {'|'.join(SUPPORT_OF)}|default or --gamma G|default"
            )
        goal: Goal = set_goal_settings(ws, args.name, **changes)  # type: ignore[arg-type]
    if args.json:
        emit_json(goal.to_json())
    else:
        print(f"goal {goal.name!r}: {goal.settings_text()} (used by the next discriminator and primitive)")
    return 0


def cmd_goals(args: argparse.Namespace) -> int:
    rows_damaged: list[str] = []  # a damaged goal row hides no other: left out, and said
    with open_ws(args) as ws:
        goals = [(g, label_counts(ws, g.name)) for g in list_goals(ws, rows_damaged)]
        for g, _ in goals:  # a list edited in the database may name components the env lacks
            try:
                goal_ignore(ws, g.name)
            except PrimerError as exc:
                rows_damaged.append(str(exc))
    damaged = [*rows_damaged, *(left_out_labels(g.name, c["damaged"]) for g, c in goals if c["damaged"])]
    said_damaged(damaged)
    if args.json:
        emit_json([{**g.to_json(), "labels": c} for g, c in goals])
    elif not goals:
        print("no other goals" if damaged else "no goals yet: `primer goal add NAME`")
    else:
        rows = [
            (
                g.name,
                g.features,
                c["positive"],
                c["negative"],
                g.settings_text(),
                g.preset or "",
                g.description,
            )
            for g, c in goals
        ]
        print(table(rows, ["goal", "features", "positive", "negative", "settings", "preset", "description"]))
    return 1 if damaged else 0


def _label(args: argparse.Namespace, positive: bool | None) -> int:
    start, end = parse_steps(args.steps)
    with open_ws(args) as ws:
        length = get_episode(ws, args.episode).length
        if end > length:  # checked before the range is expanded into a list
            raise PrimerError(f"episode {args.episode} has steps 0..{length}; {end} is outside")
        steps = list(range(start, end + 1))
        set_labels(ws, args.goal, args.episode, steps, positive)
    verb = "unlabelled" if positive is None else "positive" if positive else "negative"
    if args.json:
        emit_json(
            {
                "goal": args.goal,
                "episode": args.episode,
                "steps": [start, end],
                "positive": positive,
                "count": len(steps),
            }
        )
    else:
        print(f"{args.goal}: episode {args.episode} steps {start}..{end} ({len(steps)}) {verb}")
    return 0


def cmd_label(args: argparse.Namespace) -> int:
    return _label(args, args.positive)


def cmd_unlabel(args: argparse.Namespace) -> int:
    return _label(args, None)


def cmd_labels(args: argparse.Namespace) -> int:
    what = args.what
    if what and what[0] == "import":
        if len(what) != 2:
            raise PrimerError("usage: primer labels import FILE.jsonl")
        with open_ws(args) as ws:
            n = import_labels(ws, Path(what[1]))
        if args.json:
            emit_json({"imported": n})
        else:
            already = "" if n else ": the workspace has every label in it already"
            print(f"imported {n} label{'' if n == 1 else 's'} from {path_text(what[1])}{already}")
        return 0
    if len(what) != 1:
        raise PrimerError("usage: primer labels GOAL [--json] [--export FILE] | primer labels import FILE")
    goal = what[0]
    with open_ws(args) as ws:
        if args.export:
            n = export_labels(ws, goal, args.export, force=args.force)
            if args.json:
                emit_json({"exported": n, "out": args.export})
            else:
                print(f"wrote {n} labels of {goal!r} to {path_text(args.export)}")
            return 0
        damaged: list[str] = []  # named, and the rest listed
        labels = list_labels(ws, goal, problems=damaged)
    said_damaged(damaged)
    if args.json:
        emit_json([lab.to_json() for lab in labels])
    elif not labels:
        print(f"no {'other ' if damaged else ''}labels for {goal!r} yet")
    else:
        print(
            table(
                [(lab.episode, lab.step, "+" if lab.positive else "-", lab.source) for lab in labels],
                ["episode", "step", "label", "source"],
            )
        )
    return 1 if damaged else 0


def cmd_label_auto(args: argparse.Namespace) -> int:
    with open_ws(args) as ws:
        episodes = None
        if args.episodes:
            lo, hi = parse_steps(args.episodes, "episode")
            last = ws.query("SELECT COALESCE(MAX(id), 0) AS n FROM episodes")[0]["n"]
            episodes = range(lo, min(hi, int(last)) + 1)
            if not ws.query("SELECT 1 FROM episodes WHERE id BETWEEN ? AND ? LIMIT 1", (lo, hi)):
                raise PrimerError(
                    f"no episodes {args.episodes} in this workspace: `primer episodes` lists them"
                )
        if sum((args.random, args.suggested, args.uniform)) > 1:
            raise PrimerError("--suggested, --random and --uniform are three ways to pick frames: give one")
        random = args.random or args.uniform
        only_suggested = (("--ignore", args.ignore), ("--start", args.start), ("--per-round", args.per_round))
        for flag, given in only_suggested:
            if given is not None and random:
                raise PrimerError(f"{flag} is for suggested frames (random frames do not depend on a model)")
        preset = args.preset or get_goal(ws, args.goal).preset
        if preset is None:
            raise PrimerError(
                f"goal {args.goal!r} has no preset to label by; pass --preset FILE:GOAL "
                "(e.g. cartpole:upright)"
            )
        if not random:
            counts = label_suggested(
                ws,
                args.goal,
                preset,
                args.count,
                args.seed,
                start=SUGGEST_START if args.start is None else args.start,
                per_round=SUGGEST_ROUND if args.per_round is None else args.per_round,
                ignore=parse_ignore(ws, args.ignore),
                episodes=episodes,
            )
        else:
            counts = label_auto(
                ws,
                args.goal,
                preset,
                args.count,
                seed=args.seed,
                episodes=episodes,
                balanced=not args.uniform,
            )
    if args.json:
        emit_json({"goal": args.goal, "preset": preset, **counts})
    else:
        print(
            f"{args.goal}: labelled {counts['total']} frames by {preset} "
            f"({counts['positive']} positive, {counts['negative']} negative"
            + (
                f"; {counts['new']} were unlabelled, the rest already labelled"
                if counts["new"] < counts["total"]
                else ""
            )
            + ")"
            + (f", {counts['rounds']} rounds of suggestions" if not random else "")
            + (
                f"; every frame is labelled now, {args.count - counts['total']:,} fewer than asked"
                if counts["total"] < args.count
                else ""
            )
        )
    return 0


LABEL_COUNT = Bound(
    1, 100_000, "each is a stored label, and every frame of a workspace is rendered to pick them"
)


def cmd_effort(args: argparse.Namespace) -> int:
    damaged: list[str] = []
    with open_ws(args) as ws:
        summary = effort_summary(ws, damaged)
    said_damaged(damaged)
    if args.json:
        emit_json({**summary, "damaged": damaged})
        return 1 if damaged else 0
    print(f"labels by a person: {summary['human_labels']}")
    for goal, by in summary["labels"].items():  # names and sources as stored: one line each
        print(f"  {shown(goal)}: " + ", ".join(f"{shown(src)} {n}" for src, n in by.items()))
    for kind in ("seconds", "keystrokes", "choices"):
        for ctx, total in summary[kind].items():
            print(f"{kind} ({shown(ctx)}): {total:.0f}")
    comps = summary["comparisons"]
    if len(comps) > 1:
        by = ", ".join(f"{s} {n}" for s, n in comps.items() if s != "human")
        print(f"comparisons: {by} (human effort: {comps['human']})")
    return 1 if damaged else 0


def register(sub: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:  # type: ignore[type-arg]
    goal = sub.add_parser("goal", parents=[common], help="manage goals")
    goal_sub = goal.add_subparsers(dest="goal_cmd", required=True, metavar="add|set")
    p = goal_sub.add_parser(
        "add",
        parents=[common],
        help="add a named goal state",
        description="Add a goal. A shipped preset of the same name for this env (or --preset) gives "
        "its features, description and settings; flags override them.",
    )
    p.add_argument("name", metavar="NAME")
    p.add_argument(
        "--features",
        default=None,
        choices=FEATURES,
        help="what the goal is about: what the agent sees, or also what it does (default: the "
        "preset's, else obs)",
    )
    p.add_argument("--description", metavar="TEXT")
    p.add_argument("--preset", metavar="FILE:GOAL", help="take features and settings from this preset")
    p.add_argument(
        "--no-preset", action="store_true", help="do not take a preset's settings even if one matches"
    )
    p.add_argument(
        "--ignore",
        metavar="I,J|none",
        help="observation components the goal does not depend on (its discriminator leaves them"
        " out), e.g. 0,1 or 0-191,193",
    )
    p.add_argument(
        "--absorbing",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="its primitive values an episode's end as staying there (for goals that end episodes)",
    )
    p.add_argument(
        "--support-of",
        choices=SUPPORT_OF,
        help="whose range its discriminator trusts: every labelled frame's (labels, the default) or"
        " the frames labelled yes (positives)",
    )
    p.add_argument(
        "--gamma",
        metavar="G",
        help="the discount its primitive's PPO uses, from 1e-06 to 1 (default: PPO's, 0.999)",
    )
    p.set_defaults(func=cmd_goal_add)

    p = goal_sub.add_parser("set", parents=[common], help="change a goal's settings")
    p.add_argument("name", metavar="NAME")
    p.add_argument(
        "--ignore",
        metavar="I,J|none",
        help="observation components the goal does not depend on, e.g. 0,1 or 0-191",
    )
    p.add_argument(
        "--absorbing",
        choices=("on", "off", "default"),
        help="absorbing end of its primitive's episodes (default: only for obs+action goals)",
    )
    p.add_argument(
        "--support-of",
        choices=(*SUPPORT_OF, "default"),
        help="whose range its discriminator trusts (default: every labelled frame's)",
    )
    p.add_argument(
        "--gamma", metavar="G|default", help="the discount its primitive's PPO uses (default: PPO's, 0.999)"
    )
    p.set_defaults(func=cmd_goal_set)

    p = sub.add_parser("goals", parents=[common], help="list goals with label counts")
    p.set_defaults(func=cmd_goals)

    for name, func, hlp in (
        ("label", cmd_label, "label frames of a goal"),
        ("unlabel", cmd_unlabel, "remove labels"),
    ):
        p = sub.add_parser(name, parents=[common], help=hlp)
        p.add_argument("goal", metavar="GOAL")
        p.add_argument("episode", type=integer, metavar="EPISODE")
        p.add_argument("steps", metavar="STEP[:END]", help="one step or an inclusive range")
        if name == "label":
            sign = p.add_mutually_exclusive_group(required=True)
            sign.add_argument("--positive", dest="positive", action="store_true")
            sign.add_argument("--negative", dest="positive", action="store_false")
        p.set_defaults(func=func)

    p = sub.add_parser(
        "labels",
        parents=[common],
        help="list, export or import labels",
        usage="primer labels GOAL [--json] [--export FILE] | primer labels import FILE",
    )
    p.add_argument("what", nargs="+", metavar="GOAL | import FILE")
    p.add_argument("--export", metavar="FILE.jsonl")
    p.add_argument("--force", action="store_true", help="with --export: overwrite FILE if it exists")
    p.set_defaults(func=cmd_labels)

    p = sub.add_parser("label-auto", parents=[common], help="label frames with a scripted labeller")
    p.add_argument("goal", metavar="GOAL")
    p.add_argument("--preset", metavar="FILE:GOAL", help="e.g. cartpole:upright (default: the goal's preset)")
    bounded(p.add_argument("--count", type=integer, required=True, metavar="N"), LABEL_COUNT)
    p.add_argument("--seed", type=integer, default=0, help="which frames are picked (default 0)")
    p.add_argument("--episodes", metavar="FIRST:LAST", help="label only frames of these episode ids")
    p.add_argument(
        "--suggested",
        action="store_true",
        help="label the frames `primer suggest` names, round by round, as a person following it "
        "would (the default)",
    )
    p.add_argument(
        "--random", action="store_true", help="label balanced random frames instead of suggested ones"
    )
    p.add_argument(
        "--uniform",
        action="store_true",
        help="label random frames as they come, not balanced between the classes (a random sample"
        " of a primitive's own frames shows what it does wrong, even where the discriminator is sure)",
    )
    bounded(
        p.add_argument(
            "--start",
            type=integer,
            metavar="N",
            help=f"suggested labelling: random frames first (default {SUGGEST_START})",
        ),
        Bound(0, LABEL_COUNT.hi, "at most the labels asked for"),
    )
    bounded(
        p.add_argument(
            "--per-round",
            type=integer,
            metavar="N",
            help=f"suggested labelling: frames per round (default {SUGGEST_ROUND})",
        ),
        Bound(1, LABEL_COUNT.hi, "a round trains the discriminator once, then picks this many"),
    )
    p.add_argument(
        "--ignore",
        metavar="I,J",
        help="observation components the suggestions ignore (default: the goal's own setting)",
    )
    p.set_defaults(func=cmd_label_auto)

    p = sub.add_parser("effort", parents=[common], help="human effort counted so far")
    p.set_defaults(func=cmd_effort)
