"""The paper's iterations 1-3, headless with the scripted labeller.

random episodes -> `stable` (400 labels) -> primitive `stabilize`;
episodes of `stabilize` -> `left`, `right` (400 labels each; random episodes are
added only if the stabilize episodes lack positives) -> primitives `left`, `right`;
random episodes -> `off` (obs+action, 400 labels) -> primitive `drop`.
Each primitive is evaluated on 50 unseen seeds: its preset's hold rate over
steps 50-200, PPO steps and wall time. Usage:
    python bench/bench_primitives.py [--steps 300000] [--workspace DIR] [--jobs 2]
"""

import argparse
import json
import os
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from core.autolabel import candidates, label_auto
from core.discriminator import get_discriminator_info
from core.episodes import list_episodes, record
from core.evaluate import EvalConfig, evaluate
from core.goals import add_goal
from core.jobs import Job, submit, wait_job
from core.ppo import PPOConfig
from core.presets import load_preset
from core.primitives import get_primitive, load_policy
from core.workspace import Workspace

LABELS = 400


# "Fly left/right" does not depend on where the lander is, and flying off the side is its
# natural end: the person says so with `--ignore 0` and `--absorbing` (docs/primitives.md).
SIDEWAYS_IGNORE = [0]
# One 300k-step run of a sideways goal is a coin toss (seed spread in docs/primitives.md): train
# three seeds and keep the best by its own discriminator on validation seeds.
SIDEWAYS_CANDIDATES = 3


def disc(ws: Workspace, goal: str, ignore: list[int] | None = None) -> float:
    conf: dict[str, object] = {"goal": goal}
    if ignore:
        conf["discriminator"] = {"ignore": ignore}
    job = wait_job(ws, submit(ws, "discriminator", goal, conf, total=1).id)
    assert job.state == "done", job.error
    return float(get_discriminator_info(ws, goal).metrics["accuracy"])


def start_ppo(
    ws: Workspace, name: str, goal: str, steps: int, absorbing: bool | None = None, candidates: int = 1
) -> Job:
    info = get_discriminator_info(ws, goal)
    conf = {
        "primitive": name,
        "goal": goal,
        "disc_version": info.version,
        "steps": steps,
        "candidates": candidates,
        "ppo": replace(PPOConfig(), absorbing=absorbing).to_json(),
    }
    return submit(ws, "ppo", name, conf, total=steps * candidates)


def finish(ws: Workspace, job: Job) -> dict[str, object]:
    job = wait_job(ws, job.id)
    assert job.state == "done", job.error
    prim = get_primitive(ws, job.name)
    report = evaluate(ws, prim.name, EvalConfig(episodes=50))
    return {
        "primitive": prim.name,
        "goal": prim.goal,
        "ppo_steps": prim.steps * len(prim.config.get("candidates", [None])),
        "candidates": prim.config.get("candidates"),
        "chosen_seed": prim.config["ppo"]["seed"],
        "train_seconds": round(prim.seconds),
        "hold_rate": report["hold_rate"],
        "return": report["return"],
        "landing": report.get("landing"),
    }


def positives(ws: Workspace, goal: str, preset: str, episodes: range) -> int:
    return int(candidates(ws, goal, load_preset(preset), episodes).truth.sum())


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=300_000)
    ap.add_argument("--workspace", help="where to build it (default: a new temporary folder, kept)")
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args()
    os.environ["PRIMER_MAX_JOBS"] = str(args.jobs)
    root = Path(args.workspace) if args.workspace else Path(tempfile.mkdtemp(prefix="primer-bench-")) / "ws"
    if root.exists():
        raise SystemExit(f"{root} exists; remove it or pass --workspace")
    t0 = time.monotonic()
    out: dict[str, object] = {"steps": args.steps, "labels_per_goal": LABELS}
    ws = Workspace.create(root, "LunarLander-v3")
    record(ws, 50, seed=0)
    add_goal(ws, "stable")
    label_auto(ws, "stable", "lunarlander:stable", LABELS, seed=0)
    add_goal(ws, "off", features="obs+action")
    label_auto(ws, "off", "lunarlander:off", LABELS, seed=0)
    out["stable_accuracy"] = disc(ws, "stable")
    out["off_accuracy"] = disc(ws, "off")
    stabilize = start_ppo(ws, "stabilize", "stable", args.steps)
    drop = start_ppo(ws, "drop", "off", args.steps)
    results = [finish(ws, stabilize)]
    first_stab = len(list_episodes(ws)) + 1
    record(ws, 30, seed=200, policy=load_policy(ws, "stabilize"), source="record")
    out["stabilize_episodes"] = [first_stab, first_stab + 29]
    needed_random: dict[str, int] = {}
    for side in ("left", "right"):
        add_goal(ws, side)
        preset = f"lunarlander:{side}"
        stab = range(first_stab, first_stab + 30)
        pos = positives(ws, side, preset, stab)
        # Random episodes join only if the stabilize episodes lack positives.
        needed_random[side] = int(pos < LABELS // 4)
        label_auto(ws, side, preset, LABELS, seed=1, episodes=None if needed_random[side] else stab)
        out[f"{side}_positives_in_stabilize_episodes"] = pos
        out[f"{side}_accuracy"] = disc(ws, side, SIDEWAYS_IGNORE)
    out["random_episodes_added_for"] = needed_random
    left = start_ppo(ws, "left", "left", args.steps, absorbing=True, candidates=SIDEWAYS_CANDIDATES)
    right = start_ppo(ws, "right", "right", args.steps, absorbing=True, candidates=SIDEWAYS_CANDIDATES)
    results.append(finish(ws, drop))
    results += [finish(ws, left), finish(ws, right)]
    out["primitives"] = results
    out["wall_seconds"] = round(time.monotonic() - t0)
    out["workspace"] = str(root)
    print(json.dumps(out, indent=2))
    for r in results:
        h = r["hold_rate"]
        print(
            f"{r['primitive']:>10}: hold {h['mean']:.3f} [{h['ci95'][0]:.3f}, {h['ci95'][1]:.3f}]"  # type: ignore[index]
            f"  PPO steps {r['ppo_steps']}  train {r['train_seconds']}s"
        )


if __name__ == "__main__":
    main()
