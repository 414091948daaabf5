"""Which candidate of each goal primitive's job each scoring rule keeps, against what every one does.

    python bench/exp_candidates.py -w WS [--primitives a,b] [--validation 20] [--unseen 50] [--out FILE]

For every goal primitive of workspace WS trained with candidates (the job's `checkpoint`,
`checkpoint-1`, ... folders), each candidate's validation episodes both ways (20 seeds from
750,000, as the job scores them) scored by the two rules, and its hold rate on `--unseen`
unseen seeds both ways (what it really does, by the goal's preset). The rules, each the worse
of the two ways:

- `limit`: the goal's discriminator as PPO was paid (its temperature) summed over each episode,
  with the absorbing end's tail, per step of the whole time limit (the rule before);
- `window`: its calibrated probability over the hold window's steps that exist, pooled
  (`core.feedback.selection.hold_score_of`, the rule now).

- `positives` (measured, not a rule yet): `window` with the discriminator's support the range
  of the frames labelled yes, not of every labelled frame (`train-discriminator --support-of`).

Each candidate is sharpened by the primitive's temperature first, as the job keeps it. Then the
candidate each rule keeps and its unseen figures beside the best candidate's (by the worse of
its two unseen hold rates). Every figure is recorded in docs/primitives.md.
"""

import argparse
import json
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from core.common.seeds import EVAL_SEED_BASE, VALIDATION_SEED_BASE
from core.envs.env import validate_env
from core.feedback.selection import hold_score_of, objective_of
from core.learn.discriminator import labelled_dataset, load_discriminator, mask_features
from core.learn.evaluation import EvalConfig, preset_hold, run_episodes
from core.learn.policy_store import load_ppo
from core.learn.primitive_config import GoalConfig
from core.learn.primitives import PrimitivePolicy, list_primitives
from core.learn.support import Support
from core.learn.temperature import sharpen
from core.store.goals import get_goal
from core.store.presets import load_preset
from core.store.workspace import Workspace

WAYS = (("most_likely", True), ("sampled", False))
RULES = ("limit", "window", "positives", "hold")


def candidate_row(
    ws: Workspace, model: Any, goal_name: str, config: GoalConfig, a: argparse.Namespace
) -> dict[str, Any]:
    goal = get_goal(ws, goal_name)
    with_action = goal.features == "obs+action"
    disc = load_discriminator(ws, goal_name, config.discriminator_version)
    paid = load_discriminator(ws, goal_name, config.discriminator_version)
    paid.temperature = config.ppo.reward_temperature
    positives = load_discriminator(ws, goal_name, config.discriminator_version)
    if positives.support is not None:
        x, y, _ = labelled_dataset(ws, goal)
        positives.support = Support.of(mask_features(x, positives.ignore)[y == 1], positives.support.decay)
    absorbing = config.ppo.absorbing_for(goal.features)
    horizon = validate_env(ws.env_id, ws.env_kwargs).max_episode_steps or 1000
    preset = load_preset(goal.preset) if goal.preset else None
    val_cfg = EvalConfig(episodes=a.validation, seed=VALIDATION_SEED_BASE)
    test_cfg = EvalConfig(episodes=a.unseen, seed=EVAL_SEED_BASE)
    row: dict[str, Any] = {}
    for way, det in WAYS:
        policy = PrimitivePolicy(model, "candidate", deterministic=det)
        val = run_episodes(ws, policy, val_cfg)
        row[f"limit_{way}"] = objective_of(val, paid, with_action, absorbing, horizon)
        row[f"window_{way}"] = hold_score_of(val, disc, val_cfg)
        row[f"positives_{way}"] = hold_score_of(val, positives, val_cfg)
        if preset is not None:
            row[f"hold_{way}"] = preset_hold(
                preset, run_episodes(ws, policy, test_cfg), test_cfg, with_action
            ).mean
    for rule in RULES:
        if f"{rule}_sampled" in row:
            row[rule] = min(row[f"{rule}_most_likely"], row[f"{rule}_sampled"])
    return row


def main() -> int:
    import torch

    torch.set_num_threads(1)
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("-w", "--workspace", required=True)
    ap.add_argument("--primitives", help="comma-separated (default: every goal primitive with candidates)")
    ap.add_argument("--validation", type=int, default=20)
    ap.add_argument("--unseen", type=int, default=50)
    ap.add_argument("--out", help="write the figures as JSON here too")
    a = ap.parse_args()
    ws = Workspace.open(Path(a.workspace))
    wanted = set(a.primitives.split(",")) if a.primitives else None
    report: dict[str, Any] = {}
    for p in list_primitives(ws, []):
        config = p.config
        if not isinstance(config, GoalConfig) or not config.candidates or p.job_id is None:
            continue
        if wanted is not None and p.name not in wanted:
            continue
        folder = ws.root / "jobs" / str(p.job_id)
        rows = []
        for i, cand in enumerate(config.candidates):
            model = sharpen(
                load_ppo(folder / ("checkpoint" if i == 0 else f"checkpoint-{i}")), config.temperature
            )
            row = {"seed": cand.seed, **candidate_row(ws, model, p.goal or "", config, a)}
            rows.append(row)
            print(json.dumps({"primitive": p.name, **row}), flush=True)
        kept = {rule: max(rows, key=lambda r: r[rule])["seed"] for rule in RULES if rule in rows[0]}
        report[p.name] = {"candidates": rows, "kept": kept, "kept_by_job": config.ppo.seed}
        print(json.dumps({"primitive": p.name, "kept": kept, "kept_by_job": config.ppo.seed}), flush=True)
    if a.out:
        Path(a.out).write_text(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
