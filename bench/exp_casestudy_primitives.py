"""The case study's goal primitives, as `primer casestudy` makes them: what each holds both ways.

    python bench/exp_casestudy_primitives.py -w DIR [--seed K] [--set FIELD=VALUE ...] [--out FILE]

On a fresh folder DIR, the LunarLander case study at seed K runs its first phases exactly as
`primer casestudy lunarlander --seed K` does (its random episodes, labels, discriminators, the
goal primitives stage by stage, its 8 scripted demonstrations), and stops before the task; the
folder then resumes to the whole study with that command. Each goal primitive is then evaluated
on 50 unseen seeds both ways (`primer eval`, with and without `--stochastic`: hold rate over
steps 50-200), with the PPO seed and candidate scores its job kept. Writes the figures as JSON.
`--set` changes a budget as `primer casestudy --set` does (a quick look at small budgets).
"""

import argparse
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.exp_plain_path import evaluated, write_out
from core.cli.casestudy_cmd import PhaseProgress
from core.jobs.settings import command_cluster, job_settings, overridden
from core.store.demonstrations import list_demos
from core.store.workspace import Workspace
from core.study.casestudy import CaseStudy, check_settings, find_study, parse_settings, study_config


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("-w", "--workspace", required=True)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE")
    p.add_argument("--out")
    a = p.parse_args()
    root = Path(a.workspace)
    if root.exists():
        raise SystemExit(f"{root} exists; the case study starts from a fresh folder")
    study = find_study("lunarlander")
    cfg = study_config(study, **parse_settings(a.set), seed=a.seed)
    t0 = time.monotonic()
    with Workspace.create(root, study.env_id) as ws:
        check_settings(ws, cfg, study)  # stored, so `primer casestudy` resumes this run
        with overridden(slots=2), command_cluster(job_settings(ws)):
            cs = CaseStudy(ws, cfg, PhaseProgress(None), study)
            cs.iterations()
            cs.demonstrations()
        demos = [d for d in list_demos(ws) if d.who == study.demo_who and d.state == "ended"]
    out: dict[str, Any] = {"seed": a.seed, "phases": cs.phases, "primitives": {}}
    for name in study.primitives:
        out["primitives"][name] = evaluated(root, name)
    out["demonstrations"] = {
        "episodes": len(demos),
        "succeeded": sum(bool(d.success) for d in demos),
        "choices": sum(d.choices for d in demos),
    }
    out["wall_seconds"] = round(time.monotonic() - t0)
    write_out(out, a.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
