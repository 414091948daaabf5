"""Which frames the scripted labeller labels, and what the discriminator sees, for one goal.

    python bench/exp_labels.py --base WS --out DIR --goal stable --strategy suggest
        [--count 400] [--start 40] [--per-round 40] [--ignore 0,1]

Copies WS (without jobs and primitives), replaces the goal's labels by `count` scripted
labels chosen by `--strategy` — `random` (balanced random frames, as `primer label --auto`),
`suggest` (`start` balanced random ones, then rounds of `primer suggest`, as a person
following the tool's suggestions would) — and trains the goal's discriminator on them.
Prints what was labelled; then `bench/exp_primitive.py --base DIR --keep-disc` trains PPO
on it. Every attempt is recorded in docs/primitives.md.
"""

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np

from bench._workspace import copy_without_training
from core.feedback.autolabel import label_auto, label_suggested
from core.learn.discriminator import DiscriminatorConfig, labelled_dataset, train_discriminator
from core.store.episodes import list_episodes
from core.store.goals import get_goal
from core.store.presets import load_preset


def main() -> None:
    import torch

    torch.set_num_threads(1)
    ap = argparse.ArgumentParser()
    ap.add_argument("--base", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--goal", default="stable")
    ap.add_argument("--strategy", choices=["random", "suggest"], default="suggest")
    ap.add_argument("--count", type=int, default=400)
    ap.add_argument("--start", type=int, default=40)
    ap.add_argument("--per-round", type=int, default=40)
    ap.add_argument("--ignore", default="", help="observation components the discriminator ignores, e.g. 0,1")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--random-only", action="store_true", help="label frames of random episodes only")
    args = ap.parse_args()
    ignore = tuple(int(i) for i in args.ignore.split(",") if i)
    ws = copy_without_training(args.base, args.out)
    goal = get_goal(ws, args.goal)
    preset_name = goal.preset or f"lunarlander:{args.goal}"
    preset = load_preset(preset_name)
    with ws.transaction() as db:
        db.execute("DELETE FROM labels WHERE goal_id = ?", (goal.id,))
        db.execute("DELETE FROM discriminators WHERE goal_id = ?", (goal.id,))
    episodes = [e.id for e in list_episodes(ws) if e.policy == "random"] if args.random_only else None
    if args.strategy == "random":
        counts = label_auto(ws, args.goal, preset_name, args.count, seed=args.seed, episodes=episodes)
    else:
        counts = label_suggested(
            ws, args.goal, preset_name, args.count, args.seed, args.start, args.per_round, ignore, episodes
        )
    x, y, _ = labelled_dataset(ws, get_goal(ws, args.goal))
    info = train_discriminator(ws, args.goal, DiscriminatorConfig(ignore=ignore))
    neg = x[y < 0.5]
    fails = ~np.stack([c.holds(neg, np.zeros(len(neg), np.int64)) for c in preset.clauses], axis=1)
    near = fails.sum(axis=1) == 1
    report = {
        "args": vars(args),
        "labels": len(y),
        "positives": int(y.sum()),
        "rounds": counts.get("rounds", 0),
        "near_misses": int(near.sum()),
        "near_misses_by_clause": [int(v) for v in fails[near].sum(axis=0)],
        "accuracy": info.metrics["accuracy"],
    }
    print(json.dumps(report))


if __name__ == "__main__":
    main()
