"""A case study's goal primitives alone, at settings other than the adopted ones, for one seed.

    python bench/exp_goal_primitives.py -w DIR --seed K [--study NAME] [--set FIELD=VALUE ...]
        [--ppo FIELD=VALUE ...] [--suggested all|GOAL,...] [--only PRIMITIVE,...] [--episodes 50]

Runs the first phases of `primer casestudy NAME` (random episodes, every stage's labels,
discriminators and goal primitives) on a fresh folder DIR, then evaluates each goal primitive
on unseen seeds both ways: its most likely actions and sampled ones. One JSON line per
primitive: hold rate with its 95% interval each way, PPO steps, train seconds, the candidates'
scores. Every attempt is recorded in docs/primitives.md.
"""

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from core.common.errors import PrimerError
from core.common.typed_json import dump
from core.jobs.settings import overridden
from core.learn.evaluation import EvalConfig, evaluate
from core.learn.ppo import PPOConfig
from core.learn.primitive_config import GoalConfig
from core.learn.primitives import get_primitive
from core.store.workspace import Workspace
from core.study.casestudy import CaseStudy, check_settings, find_study, parse_settings, study_config


def main() -> int:
    import torch

    torch.set_num_threads(1)
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("-w", "--workspace", required=True)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--study", default="lunarlander")
    p.add_argument("--episodes", type=int, default=50, help="evaluation episodes per primitive")
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE")
    p.add_argument("--suggested", default=None, help="'all' or the goals labelled by suggestion")
    p.add_argument("--ppo", action="append", default=[], metavar="FIELD=VALUE")
    p.add_argument("--only", default=None, help="these primitives (and the stages they need), e.g. stabilize")
    a = p.parse_args()
    study = find_study(a.study)
    if a.only:
        keep = {n: g for n, g in study.primitives.items() if n in a.only.split(",")}
        needed = set(keep.values()) | {s.on for s in study.stages if set(s.goals) & set(keep.values())}
        keep |= {n: g for n, g in study.primitives.items() if n in needed}
        stages = tuple(
            replace(s, goals=tuple(g for g in s.goals if g in keep.values()))
            for s in study.stages
            if set(s.goals) & set(keep.values())
        )
        study = replace(study, stages=stages, primitives=keep)
    try:
        cfg = study_config(study, **parse_settings(a.set), seed=a.seed)
    except PrimerError as exc:
        p.error(str(exc))
    ppo_fields = set(PPOConfig().to_json())
    for item in a.ppo:
        key, _, value = item.partition("=")
        if key not in ppo_fields:
            p.error(f"--ppo takes one of {', '.join(sorted(ppo_fields))}, not {key!r}")
        cfg = replace(cfg, ppo={**cfg.ppo, key: json.loads(value)})
    if a.suggested is not None:
        goals = study.goals if a.suggested == "all" else tuple(a.suggested.split(","))
        cfg = replace(cfg, suggested=goals)
    root = Path(a.workspace)
    ws = Workspace.open(root) if Workspace.exists(root) else Workspace.create(root, study.env_id)
    t0 = time.monotonic()
    with ws, overridden(slots=2):
        check_settings(ws, cfg, study)
        cs = CaseStudy(ws, cfg, lambda *_: None, study)
        cs.iterations()
        for name in study.primitives:
            both = {
                way: dump(evaluate(ws, name, EvalConfig(episodes=a.episodes, deterministic=det)).hold)
                for way, det in (("most_likely", True), ("sampled", False))
            }
            prim = get_primitive(ws, name)
            row = {
                "seed": a.seed,
                "primitive": name,
                "hold": round(both["most_likely"]["mean"], 3),
                "hold_ci95": both["most_likely"]["ci95"],
                "hold_sampled": round(both["sampled"]["mean"], 3),
                "hold_sampled_ci95": both["sampled"]["ci95"],
                "ppo_steps": prim.steps * prim.candidates,
                "train_seconds": round(prim.seconds),
                "candidates": dump(prim.config_as(GoalConfig).candidates),
            }
            print(json.dumps(row), flush=True)
        print(json.dumps({"seed": a.seed, "wall_seconds": round(time.monotonic() - t0)}), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
