"""Goal primitives' candidates with their action distribution sharpened by a temperature.

    python bench/exp_temperature.py -w WS [--temperatures 1,0.5,0.25] [--unseen 50] [--out FILE]
    python bench/exp_temperature.py -w WS --task land [--temperatures ...] [--unseen 100]

Hypothesis: a primitive's sampled actions hold its goal less than its most likely ones because
its action distribution is still spread where the most likely action is right. Dividing the
policy's logits by a temperature T < 1 (its last layer's weights and bias scaled by 1/T) keeps
every most likely action and moves sampled ones toward them. For every candidate of every goal
primitive trained with candidates in WS (the job's `checkpoint`, `checkpoint-1`, ... folders),
and every T: the hold rate on `--unseen` unseen seeds by the goal's preset, most likely and
sampled, and the window score (`core.feedback.selection.hold_score_of`, the goal's own
discriminator on 20 validation seeds) of its sampled actions, which a rule choosing T could use.
With `--task NAME`, a task primitive (one trained on a learned reward, like `land`) instead: its
success rate (the env kit's, as `primer eval` reports it) on `--unseen` unseen seeds, most
likely and sampled, at every T. Every figure is recorded in docs/primitives.md (goal primitives)
or docs/land.md (tasks).
"""

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from core.common.seeds import EVAL_SEED_BASE, VALIDATION_SEED_BASE
from core.feedback.selection import hold_score_of
from core.learn.discriminator import load_discriminator
from core.learn.evaluation import EvalConfig, preset_hold, run_episodes
from core.learn.policy_store import load_ppo
from core.learn.primitive_config import GoalConfig
from core.learn.primitives import PrimitivePolicy, get_primitive, list_primitives, load_model
from core.learn.temperature import sharpen
from core.store.goals import get_goal
from core.store.presets import load_preset
from core.store.workspace import Workspace


def main() -> int:
    torch.set_num_threads(1)
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("-w", "--workspace", required=True)
    ap.add_argument("--temperatures", default="1,0.5,0.25")
    ap.add_argument("--unseen", type=int, default=50)
    ap.add_argument("--task", metavar="NAME", help="a task primitive's success instead of goal primitives")
    ap.add_argument("--out", help="write the figures as JSON lines here too")
    a = ap.parse_args()
    ws = Workspace.open(Path(a.workspace))
    temps = [float(t) for t in a.temperatures.split(",")]
    if a.task:
        return task(ws, a.task, temps, a.unseen, a.out)
    val_cfg = EvalConfig(episodes=20, seed=VALIDATION_SEED_BASE)
    test_cfg = EvalConfig(episodes=a.unseen, seed=EVAL_SEED_BASE)
    lines: list[str] = []
    for p in list_primitives(ws, []):
        config = p.config
        if not isinstance(config, GoalConfig) or not config.candidates or p.job_id is None:
            continue
        goal = get_goal(ws, p.goal or "")
        if not goal.preset:
            continue
        with_action = goal.features == "obs+action"
        disc = load_discriminator(ws, goal.name, config.discriminator_version)
        preset = load_preset(goal.preset)
        folder = ws.root / "jobs" / str(p.job_id)
        for i, cand in enumerate(config.candidates):
            path = folder / ("checkpoint" if i == 0 else f"checkpoint-{i}")
            for t in temps:
                model = sharpen(load_ppo(path), t)
                kept = cand.seed == config.ppo.seed
                row: dict[str, Any] = {"primitive": p.name, "seed": cand.seed, "kept": kept, "T": t}
                for way, det in (("most_likely", True), ("sampled", False)):
                    if det and t != temps[0]:
                        continue  # the most likely action does not depend on T
                    policy = PrimitivePolicy(model, "candidate", deterministic=det)
                    row[f"hold_{way}"] = round(
                        preset_hold(preset, run_episodes(ws, policy, test_cfg), test_cfg, with_action).mean, 3
                    )
                    if not det:
                        row["window_sampled"] = round(
                            hold_score_of(run_episodes(ws, policy, val_cfg), disc, val_cfg), 3
                        )
                lines.append(json.dumps(row))
                print(lines[-1], flush=True)
    if a.out:
        Path(a.out).write_text("".join(line + "\n" for line in lines))
    return 0


def task(ws: Workspace, name: str, temps: list[float], unseen: int, out: str | None) -> int:
    info = get_primitive(ws, name)
    cfg = EvalConfig(episodes=unseen, seed=EVAL_SEED_BASE)
    lines = []
    for t in temps:
        row: dict[str, Any] = {"primitive": name, "T": t}
        for way, det in (("most_likely", True), ("sampled", False)):
            policy = PrimitivePolicy(sharpen(load_model(ws, info), t), name, deterministic=det)
            runs = run_episodes(ws, policy, cfg)
            row[f"success_{way}"] = round(sum(bool(e["success"]) for e in runs) / len(runs), 3)
        lines.append(json.dumps(row))
        print(lines[-1], flush=True)
    if out:
        Path(out).write_text("".join(line + "\n" for line in lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
