"""The paper's iterations 1-3, headless with the scripted labeller (`core.study.casestudy`'s first phases).

random episodes -> `stable` (400 labels following `primer suggest`, its discriminator
blind to position) -> primitive `stabilize`;
episodes of `stabilize` -> `left`, `right` (400 labels each; random episodes are
added only if the stabilize episodes lack positives) -> primitives `left`,
`right`; random episodes -> `off` (obs+action, 400 labels) -> primitive `drop`;
each primitive from 3 PPO seeds, the best by its own discriminator kept.
Each primitive is evaluated on 50 unseen seeds: its preset's hold rate over
steps 50-200, PPO steps and wall time. Usage:
    python bench/bench_primitives.py [--steps 300000] [--workspace DIR] [--jobs 2]
"""

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from core.jobs.settings import override_settings
from core.store.workspace import Workspace
from core.study.casestudy import CaseStudy, CaseStudyConfig, find_study


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=300_000)
    ap.add_argument("--workspace", help="where to build it (default: a new temporary folder, kept)")
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args()
    override_settings(slots=args.jobs)
    root = Path(args.workspace) if args.workspace else Path(tempfile.mkdtemp(prefix="primer-bench-")) / "ws"
    if root.exists():
        raise SystemExit(f"{root} exists; remove it or pass --workspace")
    t0 = time.monotonic()
    ws = Workspace.create(root, "LunarLander-v3")
    cs = CaseStudy(
        ws, CaseStudyConfig(primitive_steps=args.steps), lambda *a: None, find_study("lunarlander")
    )
    cs.iterations()
    print(
        json.dumps(
            {"phases": cs.phases, "wall_seconds": round(time.monotonic() - t0), "workspace": str(root)},
            indent=2,
        )
    )
    for p in cs.phases:
        if "hold_rate" in p:
            lo, hi = p["hold_rate_ci95"]
            print(
                f"{p['primitive']:>10}: hold {p['hold_rate']:.3f} [{lo:.3f}, {hi:.3f}]"
                f"  PPO steps {p['ppo_steps']}  train {p['train_seconds']}s"
            )


if __name__ == "__main__":
    main()
