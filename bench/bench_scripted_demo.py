"""Scripted demonstrations with the case-study primitives: how many land, at which look-ahead depth.

Runs `--sets` sets of `--episodes` demonstrations (the plan `lunarlander:land`,
N = 20) at depth 1 and at depth 2 on the same reset seeds, on a copy of the
workspace, and prints landings, choices, comparisons and seconds per set, and
the ratio of landings depth 2 / depth 1. Issue target: >= 6 of 8 land, with
choices x 3 comparisons stored.
    python bench/bench_scripted_demo.py --workspace WS [--sets 3] [--episodes 8]
(WS: a workspace with stabilize, left, right, drop, e.g. from bench_primitives.py.)
"""

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from core.feedback.previews import parse_menu
from core.feedback.scripted_demonstrator import run_scripted
from core.store.comparisons import list_comparisons
from core.store.workspace import Workspace

MENU = "stabilize,left,right,drop"
FIRST_SEED = 5000


def main() -> None:
    import torch

    torch.set_num_threads(1)
    ap = argparse.ArgumentParser()
    ap.add_argument("--workspace", required=True)
    ap.add_argument("--sets", type=int, default=3)
    ap.add_argument("--episodes", type=int, default=8)
    ap.add_argument("--depths", default="1,2")
    args = ap.parse_args()
    totals: dict[int, list[int]] = {}
    for depth in (int(d) for d in args.depths.split(",")):
        copy = Path(tempfile.mkdtemp(prefix="primer-demo-")) / "ws"
        shutil.copytree(args.workspace, copy, ignore=shutil.ignore_patterns("jobs"))
        with Workspace.open(copy) as ws:
            menu = parse_menu(ws, MENU)
            for k in range(args.sets):
                seed = FIRST_SEED + 100 * k
                r = run_scripted(ws, "lunarlander:land", menu, args.episodes, seed=seed, depth=depth)
                stored = len(list_comparisons(ws))
                totals.setdefault(depth, []).append(r["succeeded"])
                print(
                    f"depth {depth} seeds {seed}-{seed + args.episodes - 1}:"
                    f" landed {r['succeeded']}/{args.episodes}"
                    f"  choices {r['choices']}  comparisons {r['comparisons']}"
                    f" (choices x {len(menu) - 1} = {r['choices'] * (len(menu) - 1)})"
                    f"  {r['seconds'] / args.episodes:.1f} s per demonstration",
                    flush=True,
                )
            print(f"depth {depth}: {stored} comparisons stored in {copy}")
    n = args.sets * args.episodes
    wins = {depth: int(np.sum(per_set)) for depth, per_set in totals.items()}
    for depth, per_set in totals.items():
        print(f"depth {depth}: landed {wins[depth]}/{n} ({wins[depth] / n:.0%}); per set {per_set}")
    if wins.get(1) and 2 in wins:
        print(f"ratio of landings depth 2 / depth 1: {wins[2] / wins[1]:.2f}")


if __name__ == "__main__":
    main()
