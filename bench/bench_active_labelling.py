"""Labels the scripted labeller needs for 95% held-out accuracy: suggestions vs random frames.

Pool: 50 random LunarLander episodes. Test set: every frame of 20 other random
episodes, labelled by the preset (the states the discriminator will be asked
about, in their natural proportions). Both strategies start from the
same 20 random labels and add 10 per round; after each round a discriminator
(the `primer suggest` ensemble settings) is fitted and scored on the test set.
Goal: suggestions need at most half the labels of random choice, and at most
150 for `stable`. Usage: python bench/bench_active_labelling.py [--goal stable] [--seeds 3]
"""

import argparse
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np

from core.feedback.suggest import QUICK, suggest, unlabelled_frames
from core.learn.discriminator import ensemble_probs, fit_ensemble, labelled_dataset
from core.store.episodes import load_rollout, record
from core.store.goals import add_goal, get_goal
from core.store.labels import set_labels
from core.store.presets import load_preset
from core.store.workspace import Workspace

TARGET = 0.95
START, STEP, LIMIT = 20, 10, 600


def truth(ws: Workspace, preset_name: str, refs: np.ndarray) -> np.ndarray:
    preset = load_preset(preset_name)
    out = []
    for ep, step in refs:
        ro = load_rollout(ws, int(ep))
        out.append(bool(preset.holds(ro.observations[int(step)])[0]))
    return np.array(out)


def label(ws: Workspace, goal: str, preset: str, refs: np.ndarray) -> None:
    for (ep, step), value in zip(refs, truth(ws, preset, refs), strict=True):
        set_labels(ws, goal, int(ep), [int(step)], bool(value), source=f"preset:{preset}")


def test_set(preset_name: str, seed: int) -> tuple[np.ndarray, np.ndarray]:
    with tempfile.TemporaryDirectory() as tmp:
        ws = Workspace.create(Path(tmp) / "t", "LunarLander-v3")
        record(ws, 20, seed=10_000 + 100 * seed)
        obs = np.concatenate([load_rollout(ws, i).observations for i in range(1, 21)])
        ws.close()
    return obs, load_preset(preset_name).holds(obs).astype(float)


def run(strategy: str, goal: str, preset: str, seed: int, tx: np.ndarray, ty: np.ndarray) -> int:
    with tempfile.TemporaryDirectory() as tmp:
        ws = Workspace.create(Path(tmp) / "ws", "LunarLander-v3")
        record(ws, 50, seed=100 * seed)
        add_goal(ws, goal)
        rng = np.random.default_rng(seed)
        refs, _ = unlabelled_frames(ws, goal)
        label(ws, goal, preset, refs[rng.choice(len(refs), START, replace=False)])
        n = START
        while n <= LIMIT:
            x, y, _ = labelled_dataset(ws, get_goal(ws, goal))
            if 3 <= y.sum() <= len(y) - 3:
                members, _ = fit_ensemble(x, y, QUICK)
                acc = float(np.mean((ensemble_probs(members, tx).mean(axis=0) >= 0.5) == (ty >= 0.5)))
                if acc >= TARGET:
                    return n
            else:
                members = None
            if strategy == "suggest":
                picks = np.array(
                    [(s.episode, s.step) for s in suggest(ws, goal, STEP, seed=n, members=members)]
                )
            else:
                refs, _ = unlabelled_frames(ws, goal)
                picks = refs[rng.choice(len(refs), STEP, replace=False)]
            label(ws, goal, preset, picks)
            n += STEP
        return LIMIT + STEP  # did not reach the target


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--goal", default="stable")
    ap.add_argument("--seeds", type=int, default=3)
    args = ap.parse_args()
    preset = f"lunarlander:{args.goal}"
    results: dict[str, list[int]] = {"suggest": [], "random": []}
    for seed in range(args.seeds):
        tx, ty = test_set(preset, seed)
        for strategy in results:
            results[strategy].append(run(strategy, args.goal, preset, seed, tx, ty))
        print(f"seed {seed}: suggest {results['suggest'][-1]}, random {results['random'][-1]}", flush=True)
    s, r = statistics.median(results["suggest"]), statistics.median(results["random"])
    print(
        f"labels to reach {TARGET:.0%} held-out accuracy on `{args.goal}` (median of {args.seeds} seeds; "
        f">{LIMIT} means not reached)"
    )
    print(f"suggestions {s:6.0f}   {results['suggest']}")
    print(f"random      {r:6.0f}   {results['random']}")
    print(f"ratio suggest/random {s / r:.2f}   (goal <= 0.5, and suggestions <= 150)")


if __name__ == "__main__":
    main()
