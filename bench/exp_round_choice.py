"""Which round of a finished reward job each keeping rule picks, against what every round does.

    python bench/exp_round_choice.py -w WS --job ID --reward NAME [--unseen 100]

For each saved round (`round-K` in the job's folder): its validation episodes both ways (the
reward job's 20 seeds), with their success (what a person watching them sees) and their learned
value under the reward model's latest version (what `select_by="reward"` judges, nobody
watching); and its landing on `--unseen` unseen seeds both ways (what the round really does).
Then the round each rule keeps and its unseen figures, beside the best round's. The
demonstrations' own learned value is printed as the target `enough` is a fraction of.
Every figure is recorded in docs/land.md.
"""

import argparse
import json
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from core.common.seeds import EVAL_SEED_BASE, VALIDATION_SEED_BASE
from core.feedback.learner_judge import success_rate
from core.feedback.selection import objective_of
from core.jobs.kinds.reward_primitive import demonstrations_value
from core.learn.evaluation import EvalConfig, run_episodes
from core.learn.policy_store import load_ppo
from core.learn.primitives import PrimitivePolicy
from core.learn.reward_model import load_reward_model
from core.store.workspace import Workspace

HORIZON = 1000


def episodes_both_ways(ws: Workspace, model: Any, cfg: EvalConfig) -> dict[str, list[dict[str, Any]]]:
    return {
        way: run_episodes(ws, PrimitivePolicy(model, "round", deterministic=det), cfg)
        for way, det in (("most_likely", True), ("sampled", False))
    }


def main() -> None:
    import torch

    torch.set_num_threads(1)
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("-w", "--workspace", required=True)
    ap.add_argument("--job", type=int, required=True)
    ap.add_argument("--reward", required=True)
    ap.add_argument("--unseen", type=int, default=100)
    ap.add_argument("--validation", type=int, default=20)
    a = ap.parse_args()
    ws = Workspace.open(Path(a.workspace))
    disc = load_reward_model(ws, a.reward)
    action = disc.features == "obs+action"
    target = demonstrations_value(ws, disc)
    print(json.dumps({"demonstrations_value": target}), flush=True)
    rows = []
    folder = ws.root / "jobs" / str(a.job)
    for path in sorted(folder.glob("round-*"), key=lambda p: int(p.name.split("-")[1])):
        model = load_ppo(path)
        val = episodes_both_ways(ws, model, EvalConfig(episodes=a.validation, seed=VALIDATION_SEED_BASE))
        test = episodes_both_ways(ws, model, EvalConfig(episodes=a.unseen, seed=EVAL_SEED_BASE))
        row: dict[str, float] = {"round": int(path.name.split("-")[1])}
        for way, runs in val.items():
            row[f"val_success_{way}"] = success_rate(runs)
            row[f"val_learned_{way}"] = objective_of(runs, disc, action, True, HORIZON)
            row[f"val_return_{way}"] = float(sum(e["return"] for e in runs) / len(runs))
        for way, runs in test.items():
            row[f"unseen_{way}"] = success_rate(runs)
        rows.append(row)
        print(json.dumps(row), flush=True)
    rules = {
        # As the reward job keeps rounds (`kept_by`): its key, then what breaks a tie.
        "watching": lambda r: (
            r["val_success_most_likely"],
            r["val_return_most_likely"],
        ),
        "reward, worse way": lambda r: (
            min(r["val_learned_most_likely"], r["val_learned_sampled"]),
            r["val_learned_most_likely"],
        ),
        "reward, most likely": lambda r: (r["val_learned_most_likely"], 0.0),
        "best unseen, worse way": lambda r: (min(r["unseen_most_likely"], r["unseen_sampled"]), 0.0),
    }
    for rule, key in rules.items():
        kept = max(rows, key=key)
        print(
            json.dumps(
                {
                    "rule": rule,
                    "round": kept["round"],
                    "unseen_most_likely": kept["unseen_most_likely"],
                    "unseen_sampled": kept["unseen_sampled"],
                }
            ),
            flush=True,
        )


if __name__ == "__main__":
    main()
