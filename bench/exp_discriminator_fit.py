"""A goal discriminator fitted with the default settings beside one with other settings, on the
same labels and the same held-out splits: does fitting longer change what it learns?

    python bench/exp_discriminator_fit.py -w WS --goals key,near [--fit patience=400 --fit max_epochs=4000]
        [--splits 3]

For each goal of the workspace, both fits on `--splits` stratified splits (seeds 0, 1, ...), each
ignoring what the goal ignores; prints held-out accuracy (mean and range), Brier score,
calibration error and epochs, and the fit's accuracy beside the default's. Nothing is stored in
the workspace. docs/doorkey.md, attempt 20, has what it measured on DoorKey and LunarLander.
"""

import argparse
import dataclasses
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np

from core.cli.train_cmds import fit_settings
from core.learn.discriminator import DiscriminatorConfig, fit_discriminator, training_data
from core.store.goals import goal_ignore
from core.store.workspace import Workspace


def measure(ws: Workspace, goal: str, cfg: DiscriminatorConfig, splits: int) -> dict[str, float]:
    rows = []
    for seed in range(splits):
        run = dataclasses.replace(cfg, seed=seed)
        _, x, y = training_data(ws, goal, run)
        t0 = time.monotonic()
        _, m, _ = fit_discriminator(x, y, run)
        rows.append((m["accuracy"], m["brier"], m["ece"], m["epochs"], time.monotonic() - t0))
    a = np.array(rows)
    return {
        "accuracy": float(a[:, 0].mean()),
        "lowest": float(a[:, 0].min()),
        "highest": float(a[:, 0].max()),
        "brier": float(a[:, 1].mean()),
        "ece": float(a[:, 2].mean()),
        "epochs": float(a[:, 3].mean()),
        "seconds": float(a[:, 4].mean()),
    }


def main() -> None:
    import torch

    torch.set_num_threads(1)
    ap = argparse.ArgumentParser()
    ap.add_argument("-w", "--workspace", required=True)
    ap.add_argument("--goals", required=True, help="comma-separated goal names")
    ap.add_argument("--fit", action="append", default=None, metavar="FIELD=VALUE")
    ap.add_argument("--splits", type=int, default=3)
    args = ap.parse_args()
    fit = args.fit or ["patience=400", "max_epochs=4000"]
    with Workspace.open(Path(args.workspace)) as ws:
        for goal in args.goals.split(","):
            default = DiscriminatorConfig(ignore=goal_ignore(ws, goal))
            other = fit_settings(default, fit)
            base = measure(ws, goal, default, args.splits)
            for name, m in (("default", base), (" ".join(fit), measure(ws, goal, other, args.splits))):
                ratio = m["accuracy"] / max(base["accuracy"], 1e-9)
                print(
                    f"{goal:10s} {name:32s} accuracy {m['accuracy']:.3f}"
                    f" ({m['lowest']:.3f}-{m['highest']:.3f})  Brier {m['brier']:.4f}"
                    f"  ECE {m['ece']:.3f}  epochs {m['epochs']:.0f}  {m['seconds']:.1f}s"
                    f"  ratio to default {ratio:.3f}",
                    flush=True,
                )


if __name__ == "__main__":
    main()
