"""Sideways discriminators labelled four ways, judged on the frames the sideways primitives reach.

    python bench/exp_sideways_labels.py --runs DIR2,DIR3,DIR4 --seeds 2,3,4 --out-dir OUT

For each finished plain-path workspace DIRk (`bench/exp_plain_path.py --seed k`): a copy in
OUT/vk, in which `left` and `right` are labelled again, each under a new goal from the same
preset, the same count (400) and label seed (k + 1), in three more ways: (a) on the random and
the `stabilize` episodes, blind to x; (b) on the `stabilize` episodes, blind to x and y; (c) on
both, blind to x and y; and a discriminator trained for each. The test set is fixed across
ways and seeds: every step of 20 episodes on other unseen seeds (from 20,000 + 100 k) of each
run's kept `left` and `right`, both ways of acting. For each side, run and way: the accuracy
(p > 0.5 against the preset) and the mean probability where the preset holds / does not.
"""

import argparse
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from core.learn.discriminator import load_discriminator
from core.learn.evaluation import EvalConfig, run_episodes
from core.learn.primitives import load_policy
from core.store.episodes import list_episodes
from core.store.presets import load_preset
from core.store.workspace import Workspace

ROOT = Path(__file__).resolve().parent.parent
WAYS = {"": None, "a": ("0", "all"), "b": ("0,1", "stabilize"), "c": ("0,1", "all")}
"""Suffix of the goal's name -> (ignored components, episodes labelled); "" is the run's own."""


def primer(ws: Path, *args: str) -> None:
    cmd = [sys.executable, "-m", "core", *args, "-w", str(ws)]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(args)} failed: {done.stderr.strip()[-400:]}")


def label_ways(ws: Path, seed: int) -> None:
    with Workspace.open(ws) as w:
        eps = list_episodes(w)
    random_ids = [e.id for e in eps if e.policy == "random"]
    stab_ids = [e.id for e in eps if e.policy == "stabilize"]
    spans = {"all": f"{random_ids[0]}:{stab_ids[-1]}", "stabilize": f"{stab_ids[0]}:{stab_ids[-1]}"}
    for side in ("left", "right"):
        for suffix, way in WAYS.items():
            if way is None:
                continue
            ignore, on = way
            g = side + suffix
            primer(ws, "goal", "add", g, "--preset", f"lunarlander:{side}", "--ignore", ignore)
            primer(ws, "label-auto", g, "--count", "400", "--seed", str(seed + 1), "--episodes", spans[on])
            primer(ws, "train-discriminator", g)


def test_frames(runs: dict[int, Path], side: str) -> np.ndarray:
    frames = []
    for k, path in runs.items():
        with Workspace.open(path) as ws:
            for deterministic in (True, False):
                episodes = run_episodes(
                    ws, load_policy(ws, side, deterministic), EvalConfig(episodes=20, seed=20_000 + 100 * k)
                )
                frames += [np.asarray(e["obs"]) for e in episodes]
    return np.concatenate(frames)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--runs", required=True)
    p.add_argument("--seeds", required=True)
    p.add_argument("--out-dir", required=True)
    a = p.parse_args()
    runs = dict(zip((int(s) for s in a.seeds.split(",")), (Path(r) for r in a.runs.split(",")), strict=True))
    out = Path(a.out_dir)
    copies = {}
    for k, path in runs.items():
        copies[k] = out / f"v{k}"
        if copies[k].exists():
            raise SystemExit(f"{copies[k]} exists; start from a fresh folder")
        shutil.copytree(path, copies[k])
        label_ways(copies[k], k)
    for side in ("left", "right"):
        frames = test_frames(runs, side)
        truth = load_preset(f"lunarlander:{side}").holds(frames, None).astype(bool)
        print(f"{side}: {len(frames)} test steps, the preset holds at {truth.mean():.3f}")
        for k, path in copies.items():
            cells = []
            with Workspace.open(path) as ws:
                for suffix in WAYS:
                    q = load_discriminator(ws, side + suffix).prob(frames, None)
                    acc = ((q > 0.5) == truth).mean()
                    cells.append(
                        f"{suffix or 'own'}: {acc:.3f} ({q[truth].mean():.2f} / {q[~truth].mean():.2f})"
                    )
            print(f"  seed {k}: " + " | ".join(cells))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
