"""How long a job takes to start: forked warm from the zygote against a fresh interpreter.

    python bench/bench_job_start.py [--jobs 5] [--steps 512]

In one workspace (LunarLander, 150 labels of `stable` and its discriminator), the same tiny
goal primitive is trained `--jobs` times one after another, first with every job a fresh
interpreter (`PRIMER_ZYGOTE=off`), then with warm starts (the first of those starts fresh while
the zygote loads; it is left out of the median). Prints the median seconds from submit to the
job's first progress event and to done, and their ratios.
"""

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from core.feedback.autolabel import label_auto
from core.jobs import queue, wait_job
from core.jobs.kinds.goal_primitive import goal_primitive_spec, submit_goal_primitive
from core.jobs.record import read_events
from core.jobs.zygote_client import VAR
from core.learn.discriminator import DiscriminatorConfig, train_discriminator
from core.store.episodes import record
from core.store.goals import add_goal_from_preset
from core.store.workspace import Workspace


def one_job(ws: Workspace, name: str, steps: int) -> dict[str, float]:
    spec = goal_primitive_spec(ws, name, "stable", steps)
    cfg = replace(spec.ppo, n_envs=2, n_steps=256, batch_size=64, n_epochs=1)
    t0 = time.time()
    job = submit_goal_primitive(ws, replace(spec, ppo=cfg, candidates=1))
    done = wait_job(ws, job.id, poll=0.02)
    if done.state != "done":
        raise SystemExit(f"job {done.id} {done.state}: {done.error}")
    first = read_events(ws, done.id)[0]["time"]
    return {"first_progress": first - t0, "done": (done.finished_at or time.time()) - t0}


def run(ws: Workspace, label: str, jobs: int, steps: int, skip_first: bool) -> dict[str, float]:
    queue._LAUNCHER = None  # a new launcher (and zygote) for each way
    times = [one_job(ws, f"{label}-{k}", steps) for k in range(jobs)]
    kept = times[1:] if skip_first else times
    return {m: round(statistics.median(t[m] for t in kept), 2) for m in ("first_progress", "done")}


def main() -> None:
    import torch

    torch.set_num_threads(1)
    ap = argparse.ArgumentParser()
    ap.add_argument("--jobs", type=int, default=5)
    ap.add_argument("--steps", type=int, default=512)
    args = ap.parse_args()
    root = Path(tempfile.mkdtemp(prefix="primer-bjs-")) / "ws"
    with Workspace.create(root, "LunarLander-v3") as ws:
        record(ws, 20, seed=0)
        add_goal_from_preset(ws, "stable", "lunarlander:stable")
        label_auto(ws, "stable", "lunarlander:stable", 150, seed=0)
        train_discriminator(ws, "stable", DiscriminatorConfig())
        os.environ[VAR] = "off"
        fresh = run(ws, "fresh", args.jobs, args.steps, skip_first=False)
        del os.environ[VAR]
        warm = run(ws, "warm", args.jobs + 1, args.steps, skip_first=True)
    report = {
        "fresh interpreter": fresh,
        "forked warm": warm,
        "ratio warm/fresh": {m: round(warm[m] / fresh[m], 3) for m in fresh},
    }
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
