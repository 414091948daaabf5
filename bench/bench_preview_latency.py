"""Preview latency: 4 primitives x 20 steps with the frames the demonstration screen shows.

Measures one decision's previews, from the request to segments and thumbnails in
hand, at several depths into an episode (the replay to the current state grows
with it), four ways:
  local cold   in this process, every env replayed from the reset
  local warm   in this process, spare envs at the state built beforehand
  pool cold    two worker processes, replaying
  pool warm    two worker processes that built spare envs while idle, as they do
               while a person watches the previews (the screen's path)
Prints the medians and the ratios against the local cold baseline. Goal: <= 150 ms warm.
    python bench/bench_preview_latency.py --workspace WS [--menu stabilize,left,right,drop]
(WS: a workspace with the primitives, e.g. the one bench_primitives.py builds), or
    python bench/bench_preview_latency.py --env CartPole-v1
for any env: a new workspace with four untrained primitives (the same networks, so the same
cost per step) and the env's own renderer where its kit has no thumbnailer.
"""

import argparse
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench._workspace import untrained_primitives
from core.envs.env import make_env
from core.envs.thumbs import thumbnailer_for
from core.feedback.preview_worker import PreviewPool
from core.feedback.previews import PreviewRunner, parse_menu
from core.learn.primitives import load_policy
from core.store.episodes import load_rollout, record
from core.store.workspace import Workspace

STEPS = 20
WIDTH = 120  # half-block previews; 240 for image protocols
REPEATS = 7


def timed(fn: object, *args: object) -> float:
    t = time.perf_counter()
    fn(*args)  # type: ignore[operator]
    return (time.perf_counter() - t) * 1000


def main() -> None:
    import torch

    torch.set_num_threads(1)
    ap = argparse.ArgumentParser()
    ap.add_argument("--workspace")
    ap.add_argument("--env", help="instead of --workspace: this env with four untrained primitives")
    ap.add_argument("--menu", default="stabilize,left,right,drop")
    ap.add_argument("--width", type=int, default=WIDTH)
    args = ap.parse_args()
    if bool(args.workspace) == bool(args.env):
        ap.error("give --workspace or --env")
    copy = Path(tempfile.mkdtemp(prefix="primer-preview-")) / "ws"
    if args.env:
        ws = untrained_primitives(copy, args.env)
        args.menu = "u1,u2,u3,u4"
    else:
        # A copy, so that the episode recorded here does not join the workspace.
        shutil.copytree(args.workspace, copy, ignore=shutil.ignore_patterns("jobs"))
        ws = Workspace.open(copy)
    menu = parse_menu(ws, args.menu)
    # A long episode flown by the first primitive gives states deep into an episode.
    [info] = record(ws, 1, seed=424242, policy=load_policy(ws, menu[0].name), source="record")
    actions = load_rollout(ws, info.id).actions
    depths = [d for d in (0, 200, 400, 800) if d < len(actions)]
    seeds = list(range(11, 11 + len(menu)))
    local = PreviewRunner(ws, menu)
    pool = PreviewPool(ws.root, menu, workers=2)
    pool.run(info.seed, actions[:0], STEPS, seeds, args.width)  # warm-up: imports, first forward passes
    rows = []
    for d in depths:
        prefix = np.asarray(actions[:d])
        times: dict[str, list[float]] = {"local cold": [], "local warm": [], "pool cold": [], "pool warm": []}
        for r in range(REPEATS):
            s = [x + 1000 * r for x in seeds]
            times["local cold"].append(timed(local.run, info.seed, prefix, STEPS, s, args.width))
            for _ in menu:
                local.pool.fill(info.seed, prefix, len(menu))
            times["local warm"].append(timed(local.run, info.seed, prefix, STEPS, s, args.width))
            times["pool cold"].append(timed(pool.run, info.seed, prefix, STEPS, s, args.width))
            pool.prefetch([(info.seed, prefix)])
            time.sleep(0.05 + d / 10_000)  # idle time, as while a person looks at previews
            times["pool warm"].append(timed(pool.run, info.seed, prefix, STEPS, s, args.width))
        rows.append((d, {k: statistics.median(v) for k, v in times.items()}))
    pool.close()
    local.close()
    print(
        f"previews: {len(menu)} primitives x {STEPS} steps, {args.width}-px thumbnails, median of {REPEATS}"
    )
    print(f"{'step':>6} " + " ".join(f"{k:>11}" for k in rows[0][1]) + "   pool warm / local cold")
    for d, m in rows:
        print(
            f"{d:>6} "
            + " ".join(f"{v:>8.1f} ms" for v in m.values())
            + f"   {m['pool warm'] / m['local cold']:.2f}"
        )
    env = make_env(ws.env_id, ws.env_kwargs, render=True)
    env.reset(seed=1)
    t = time.perf_counter()
    for _ in range(40):
        env.step(env.action_space.sample())
        env.render()
    per_frame = (time.perf_counter() - t) * 1000 / 40
    th = thumbnailer_for(ws.env_id, args.width)
    env2 = make_env(ws.env_id, ws.env_kwargs, render=th.needs_render_mode)
    env2.reset(seed=1)
    t = time.perf_counter()
    for _ in range(40):
        a = env2.action_space.sample()
        env2.step(a)
        th.draw(env2, a)
    per_thumb = (time.perf_counter() - t) * 1000 / 40
    print(
        f"a frame: env render() + render-mode step {per_frame:.2f} ms,"
        f" thumbnail + plain step {per_thumb:.2f} ms"
        f" (x{len(menu) * STEPS} per decision: {per_frame * len(menu) * STEPS:.0f} vs "
        f"{per_thumb * len(menu) * STEPS:.0f} ms)"
    )
    worst = max(m["pool warm"] for _, m in rows)
    print(f"worst warm latency (the screen's path): {worst:.1f} ms (goal <= 150 ms)")


if __name__ == "__main__":
    main()
