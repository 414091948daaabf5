"""CLI commands for reward models learned from comparisons: train-reward, reward-models."""

import argparse
from dataclasses import replace

from core.cli.episodes_cmds import open_ws
from core.cli.output import bounded, emit_json, integer, said_damaged, table
from core.common.errors import PrimerError
from core.learn.limits import MEMBERS
from core.store.comparisons import SOURCES, parse_sources


def sources_of(args: argparse.Namespace) -> tuple[str, ...]:
    if args.from_demos and args.comparisons is not None:
        raise PrimerError("--from-demos and --comparisons exclude each other")
    if args.from_demos:
        return ("demo",)
    if args.comparisons is not None:  # "" too: said, not taken for every source
        return parse_sources(args.comparisons, "--comparisons")
    return SOURCES


def cmd_train_reward(args: argparse.Namespace) -> int:
    from core.learn.reward_model import RewardConfig, train_reward_model  # torch: only for this command

    cfg = replace(RewardConfig(), sources=sources_of(args), seed=args.seed)
    if args.members is not None:
        cfg = replace(cfg, members=args.members)
    with open_ws(args) as ws:
        info = train_reward_model(ws, args.name, cfg)
    if args.json:
        emit_json(info.to_json())
    else:
        m = info.metrics
        print(
            f"reward model {info.name} v{info.version}: held-out accuracy {m['accuracy']:.3f} on"
            f" {m['n_holdout']:.0f} comparisons (train {m['train_accuracy']:.3f}, {m['n_train']:.0f});"
            f" sources {', '.join(cfg.sources)}"
        )
    return 0


NO_MODELS = "no reward models yet: `primer train-reward NAME --from-demos`"


def _sources(config: dict[str, object]) -> str:
    """The comparison sources a model was trained on, as its config stores them ("?" if not)."""
    sources = config.get("sources")
    return ",".join(map(str, sources)) if isinstance(sources, list) else "?"


def cmd_reward_models(args: argparse.Namespace) -> int:
    from core.learn.reward_model import list_reward_models

    damaged: list[str] = []  # a damaged row hides no other: the rest are listed, it is said
    with open_ws(args) as ws:
        models = list_reward_models(ws, damaged)
    said_damaged(damaged)
    if args.json:
        emit_json([m.to_json() for m in models])
    elif not models:
        print(
            "no other reward models"
            if damaged
            else "no reward models yet: `primer train-reward NAME --from-demos`"
        )
    else:
        print(
            table(
                [
                    (
                        m.name,
                        f"v{m.version}",
                        f"{m.metrics['accuracy']:.3f}",
                        int(m.metrics["n_train"] + m.metrics["n_holdout"]),
                        ",".join(map(str, sources))
                        if isinstance(sources := m.config.get("sources"), list)
                        else "?",
                    )
                    for m in models
                ],
                ["name", "version", "accuracy", "comparisons", "sources"],
            )
        )
    return 1 if damaged else 0


def register(sub: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("train-reward", parents=[common], help="learn a reward model from comparisons")
    p.add_argument("name", metavar="NAME")
    p.add_argument("--from-demos", action="store_true", help="only comparisons from demonstration choices")
    p.add_argument("--comparisons", metavar="SOURCES", help=f"sources to learn from ({', '.join(SOURCES)})")
    bounded(
        p.add_argument("--members", type=integer, metavar="K", help="ensemble members (default 3)"), MEMBERS
    )
    p.add_argument("--seed", type=integer, default=0)
    p.set_defaults(func=cmd_train_reward)

    p = sub.add_parser("reward-models", parents=[common], help="list reward models")
    p.set_defaults(func=cmd_reward_models)
