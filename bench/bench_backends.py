"""Wall time of the same jobs on the local backend and on Ray, as ratios in one run.

    python bench/bench_backends.py [--steps 40000] [--parts candidates,seeds,compare,overhead]
        [--out FILE.json]
    python bench/bench_backends.py --two-nodes [--steps 40000]

1. A primitive's 3 candidates (one goal-primitive job): local at 1 and 2 slots (one job
   holds one slot, so its candidates run one after another either way), Ray with 2 CPUs
   (the candidates as tasks side by side).
2. A 3-seed comparison's PPO runs (three PPO jobs on the env's own reward, one per seed): local
   at 1 and 2 slots, Ray with 2 CPUs and 3 slots (Ray runs two at a time on its 2 CPUs).
   `compare`: the same through `primer compare`'s own path (`run_compare`, method ppo-true,
   seeds 0-2, 2 rounds, 20 evaluation episodes): local with one seed at a time, local with
   the 3 seeds side by side, and Ray with the 3 seeds side by side on its 2 CPUs.
3. Ray's overhead per job: a tiny PPO job's wall time, time to its first progress event and
   the bytes of checkpoints it sent home, local against Ray (median of 3).

`--two-nodes` starts a head node and a second node on this machine (`ray start --head`, then
`ray start --address`), one CPU each, and runs the case study's four goal primitives (3
candidates each) on that cluster: the tasks' nodes show they ran on both.

Every job runs in a fresh copy of one workspace (LunarLander, 150 labels of `stable` and its
discriminator), so each measurement starts from the same state.
"""

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from core.feedback.autolabel import label_auto
from core.jobs import Job, wait_job
from core.jobs.kinds.goal_primitive import goal_primitive_spec, submit_goal_primitive
from core.jobs.kinds.reward_primitive import submit_reward_primitive, true_reward_primitive_spec
from core.jobs.record import read_events
from core.jobs.settings import JobSettings, save_settings
from core.learn.discriminator import DiscriminatorConfig, train_discriminator
from core.learn.ppo import task_ppo_config
from core.store.episodes import record
from core.store.goals import add_goal_from_preset
from core.store.workspace import Workspace


def base_workspace(root: Path) -> Path:
    ws = Workspace.create(root, "LunarLander-v3")
    record(ws, 20, seed=0)
    add_goal_from_preset(ws, "stable", "lunarlander:stable")
    label_auto(ws, "stable", "lunarlander:stable", 150, seed=0)
    train_discriminator(ws, "stable", DiscriminatorConfig())
    ws.close()
    return root


def timed(base: Path, settings: JobSettings, submit: Callable[[Workspace], list[Job]]) -> dict[str, Any]:
    """Wall time from submitting the jobs to the last one done, in a fresh copy of `base`."""
    root = Path(tempfile.mkdtemp(prefix="primer-bb-")) / "ws"
    shutil.copytree(base, root)
    with Workspace.open(root) as ws:
        save_settings(ws, settings)
        t0 = time.monotonic()
        jobs = [wait_job(ws, j.id, poll=0.05) for j in submit(ws)]
        wall = time.monotonic() - t0
        bad = [j for j in jobs if j.state != "done"]
        if bad:
            raise SystemExit(f"job {bad[0].id} {bad[0].state}: {bad[0].error}")
        first = []
        for j in jobs:
            events = read_events(ws, j.id)
            if events and j.started_at:
                first.append(events[0]["time"] - j.started_at)
        sent = sum(p.stat().st_size for p in root.joinpath("jobs").rglob("*") if p.is_file())
        out = {
            "wall": round(wall, 2),
            "first_progress": round(min(first), 2) if first else None,
            "job_files_bytes": sent,
            "where": [j.where for j in jobs],
        }
    shutil.rmtree(root.parent, ignore_errors=True)
    return out


def candidates_job(steps: int) -> Callable[[Workspace], list[Job]]:
    return lambda ws: [
        submit_goal_primitive(ws, replace(goal_primitive_spec(ws, "p", "stable", steps), candidates=3))
    ]


def seeds_jobs(steps: int) -> Callable[[Workspace], list[Job]]:
    def submit(ws: Workspace) -> list[Job]:
        cfg = task_ppo_config(ws.env_id)
        return [
            submit_reward_primitive(
                ws,
                replace(
                    true_reward_primitive_spec(ws, f"ppo-true-{s}", steps),
                    ppo=replace(cfg, seed=s, demo_starts=0.0),
                    validation_episodes=5,
                ),
            )
            for s in range(3)
        ]

    return submit


def tiny_job(ws: Workspace) -> list[Job]:
    return [submit_goal_primitive(ws, replace(goal_primitive_spec(ws, "t", "stable", 2048), candidates=1))]


def compare_runs(steps: int, address: str) -> dict[str, Any]:
    """`run_compare` with ppo-true on 3 seeds: wall time one seed at a time and side by side."""
    from core.jobs.settings import overridden
    from core.study.casestudy import CaseStudyConfig
    from core.study.compare.run import run_compare
    from core.study.compare.spec import CompareConfig

    cs = replace(CaseStudyConfig(), task_steps=steps, task_rounds=2, eval_episodes=20, validation_episodes=5)
    cfg = CompareConfig(seeds=(0, 1, 2), methods=("ppo-true",), casestudy=cs)
    runs: dict[str, Any] = {}
    for label, backend, at_once in (
        ("local, 1 seed at a time", "local", 1),
        ("local, 3 seeds side by side", "local", 3),
        ("ray 2 CPUs, 3 seeds side by side", "ray", 3),
    ):
        root = Path(tempfile.mkdtemp(prefix="primer-bb-cmp-")) / "cmp"
        t0 = time.monotonic()
        with overridden(backend=backend, ray_address=address if backend == "ray" else None):
            out = run_compare(root, cfg, lambda *a: None, slots=2, seeds_at_once=at_once)
        runs[label] = {
            "wall": round(time.monotonic() - t0, 2),
            "success": [r["success"] for r in out["rows"]],
        }
        shutil.rmtree(root.parent, ignore_errors=True)
    ref = runs["local, 1 seed at a time"]["wall"]
    for r in runs.values():
        r["ratio_to_one_at_a_time"] = round(r["wall"] / ref, 3)
    return runs


def single_node(
    base: Path, steps: int, parts: tuple[str, ...] = ("candidates", "seeds", "overhead")
) -> dict[str, Any]:
    import ray

    info = ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    address = info.address_info["address"]  # type: ignore[attr-defined]
    local1, local2 = JobSettings(slots=1), JobSettings(slots=2)
    ray2 = JobSettings(backend="ray", slots=3, options={"ray_address": address})
    report: dict[str, Any] = {"steps": steps}
    try:
        chosen = [
            (n, f)
            for k, n, f in (
                ("candidates", "3 candidates", candidates_job(steps)),
                ("seeds", "3 seeds", seeds_jobs(steps)),
            )
            if k in parts
        ]
        for name, submit in chosen:
            runs = {
                label: timed(base, s, submit)
                for label, s in (("local 1 slot", local1), ("local 2 slots", local2), ("ray 2 CPUs", ray2))
            }
            ref = runs["local 1 slot"]["wall"]
            for r in runs.values():
                r["ratio_to_local_1_slot"] = round(r["wall"] / ref, 3)
            report[name] = runs
            print(name, json.dumps(runs, indent=1), flush=True)
        if "compare" in parts:
            report["compare"] = compare_runs(steps, address)
            print("compare", json.dumps(report["compare"], indent=1), flush=True)
        if "overhead" not in parts:
            return report
        over: dict[str, list[dict[str, Any]]] = {"local": [], "ray": []}
        for _ in range(3):
            over["local"].append(timed(base, local1, tiny_job))
            over["ray"].append(
                timed(base, JobSettings(backend="ray", options={"ray_address": address}), tiny_job)
            )
        summary = {
            k: {m: statistics.median(r[m] for r in v) for m in ("wall", "first_progress", "job_files_bytes")}
            for k, v in over.items()
        }
        summary["ray_overhead_seconds"] = round(summary["ray"]["wall"] - summary["local"]["wall"], 2)
        report["tiny job"] = summary
        print("tiny job", json.dumps(summary, indent=1), flush=True)
    finally:
        ray.shutdown()
    return report


def two_nodes(base: Path, steps: int) -> dict[str, Any]:
    ray_bin = str(Path(sys.executable).with_name("ray"))
    port = 6391
    # Ray 2.60 clusters started by `ray start` check a token: every node and every process that
    # joins (the jobs' too, which inherit this process's environment) must use it.
    os.environ["RAY_AUTH_MODE"] = "token"
    env = {**os.environ, "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "1"}
    subprocess.run(
        [ray_bin, "start", "--head", f"--port={port}", "--num-cpus=1", "--include-dashboard=false"],
        check=True,
        env=env,
        capture_output=True,
    )
    try:
        subprocess.run(
            [ray_bin, "start", f"--address=127.0.0.1:{port}", "--num-cpus=1"],
            check=True,
            env=env,
            capture_output=True,
        )
        settings = JobSettings(backend="ray", slots=4, options={"ray_address": f"127.0.0.1:{port}"})
        goals = ("stabilize", "left", "right", "drop")

        def submit(ws: Workspace) -> list[Job]:
            return [
                submit_goal_primitive(ws, replace(goal_primitive_spec(ws, g, "stable", steps), candidates=3))
                for g in goals
            ]

        run = timed(base, settings, submit)
        local = timed(base, JobSettings(slots=2), submit)
        report = {
            "steps": steps,
            "two nodes, 1 CPU each": run,
            "local 2 slots": local,
            "ratio": round(run["wall"] / local["wall"], 3),
        }
        print(json.dumps(report, indent=1), flush=True)
        return report
    finally:
        subprocess.run([ray_bin, "stop", "--force"], env=env, capture_output=True)


def main() -> None:
    import torch

    torch.set_num_threads(1)
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=40_000)
    ap.add_argument("--two-nodes", action="store_true")
    ap.add_argument("--out")
    ap.add_argument(
        "--parts",
        default="candidates,seeds,compare,overhead",
        help="which of candidates,seeds,compare,overhead",
    )
    args = ap.parse_args()
    base = base_workspace(Path(tempfile.mkdtemp(prefix="primer-bb-base-")) / "ws")
    parts = tuple(p for p in args.parts.split(",") if p)
    report = two_nodes(base, args.steps) if args.two_nodes else single_node(base, args.steps, parts)
    if args.out:
        Path(args.out).write_text(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
