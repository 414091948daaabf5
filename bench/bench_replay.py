"""Exact-replay restore speed and episode disk size, against raw stepping.

Restore = reset with the seed and replay the action prefix (docs/method.md). The
baseline is stepping the same env with the same actions and no bookkeeping.
Goal: >= 15k steps/s restore on LunarLander; <= 5 MB per 1,000-step episode.
"""

import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np

from bench._policies import HoverPolicy
from core.envs.env import make_env
from core.store.episodes import load_rollout, record
from core.store.frames import FrameService
from core.store.replay import ReplayEnv, first_mismatch
from core.store.workspace import Workspace

ENV = "LunarLander-v3"


def raw_steps_per_s(seed: int, actions: np.ndarray, repeats: int) -> float:
    env = make_env(ENV)
    t0 = time.perf_counter()
    for _ in range(repeats):
        env.reset(seed=seed)
        for a in actions:
            env.step(int(a))
    dt = time.perf_counter() - t0
    env.close()
    return repeats * len(actions) / dt


def restore_steps_per_s(seed: int, actions: np.ndarray, repeats: int) -> float:
    r = ReplayEnv(ENV, {})
    t0 = time.perf_counter()
    for i in range(repeats):
        r.goto(i, seed, actions, len(actions))  # a new key each time: a full replay
    dt = time.perf_counter() - t0
    r.close()
    return repeats * len(actions) / dt


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        ws = Workspace.create(Path(tmp) / "ws", ENV)
        [info] = record(ws, 1, seed=0, policy=HoverPolicy(), source="bench")
        ro = load_rollout(ws, info.id)
        assert ro.length == 1000, ro.length
        assert first_mismatch(ENV, {}, ro) is None
        npz = ws.path(ws.query("SELECT path FROM episodes WHERE id = ?", (info.id,))[0]["path"])
        episode_bytes = npz.stat().st_size
        db_bytes = sum(p.stat().st_size for p in Path(ws.root).glob("primer.sqlite*"))

        raw = raw_steps_per_s(ro.seed, ro.actions, 10)
        restore = restore_steps_per_s(ro.seed, ro.actions, 10)

        svc = FrameService(ws)
        t0 = time.perf_counter()
        svc.frame(info.id, 999, (480, 320))
        jump_ms = 1000 * (time.perf_counter() - t0)
        t0 = time.perf_counter()
        svc.prefetch(info.id, range(0, 200), (480, 320))
        seq_ms = 1000 * (time.perf_counter() - t0) / 200
        svc.close()
        ws.close()

    print(f"episode: {ro.length} steps of {ENV} (hover controller), replay exact: yes")
    print(f"raw stepping      {raw:10,.0f} steps/s")
    print(f"restore by replay {restore:10,.0f} steps/s   (goal >= 15,000)")
    print(f"ratio restore/raw {restore / raw:10.2f}")
    print(
        f"episode on disk   {episode_bytes / 1024:10.1f} KiB   (+ {db_bytes / 1024:.0f} KiB SQLite for the"
        f" whole workspace; budget 5 MB, ratio {episode_bytes / 5e6:.4f})"
    )
    print(f"frame at step 999 from a cold env: {jump_ms:.0f} ms; sequential frames: {seq_ms:.1f} ms each")


if __name__ == "__main__":
    main()
