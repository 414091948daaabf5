"""Demonstrations: a person (or a scripted stand-in) picks, every N steps, which menu item runs next.

At each decision every menu item gets a preview of N steps from the exact
current state (`core.previews`). A choice appends the chosen preview's actions,
makes its last state the next start, and stores one comparison "chosen ≻
rejected" per rejected preview, with all the previews as segments. Decisions
are stored as they happen (one file and one transaction each), so leaving or
a crash keeps everything chosen so far. When a demonstration ends or stops,
its path is saved as an episode (source `demo`), rebuilt by replay from the
seed, so it can be browsed and labelled like any other.
"""

import json
import os
import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from core.comparisons import insert_comparison, insert_segment, load_segment, segment_arrays
from core.effort import CHOICES, SECONDS, log_effort
from core.envs import action_space_of, as_actions
from core.episodes import get_episode, load_rollout, next_seed, store_episode
from core.errors import PrimerError
from core.labels import PERSON
from core.previews import MenuItem, Previewer, PreviewRunner, Segment, rng_seed_for
from core.replay import replay_rollout
from core.seeds import check_data_seeds
from core.workspace import Workspace, stored_json, write_npz_atomic


@dataclass(frozen=True)
class DemoInfo:
    id: int
    env_id: str
    seed: int
    start_episode: int | None
    start_step: int
    segment: int
    menu: list[MenuItem]
    policy_seed: int
    who: str
    state: str
    episode_id: int | None
    choices: int
    ret: float
    success: bool
    seconds: float
    created_at: float

    def to_json(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "env_id": self.env_id,
            "seed": self.seed,
            "start_episode": self.start_episode,
            "start_step": self.start_step,
            "segment": self.segment,
            "menu": [m.label for m in self.menu],
            "who": self.who,
            "state": self.state,
            "episode": self.episode_id,
            "choices": self.choices,
            "return": self.ret,
            "success": self.success,
            "seconds": self.seconds,
        }


def _info(r: Any) -> DemoInfo:
    return DemoInfo(
        id=r["id"],
        env_id=r["env_id"],
        seed=r["seed"],
        start_episode=r["start_episode"],
        start_step=r["start_step"],
        segment=r["segment"],
        menu=[
            MenuItem.from_json(m) for m in stored_json(r["menu"], f"demonstration {r['id']}: its menu", list)
        ],
        policy_seed=r["policy_seed"],
        who=r["who"],
        state=r["state"],
        episode_id=r["episode_id"],
        choices=r["choices"],
        ret=r["return"],
        success=bool(r["success"]),
        seconds=r["seconds"],
        created_at=r["created_at"],
    )


def list_demos(ws: Workspace) -> list[DemoInfo]:
    return [_info(r) for r in ws.query("SELECT * FROM demonstrations ORDER BY id")]


def get_demo(ws: Workspace, demo_id: int) -> DemoInfo:
    rows = ws.query("SELECT * FROM demonstrations WHERE id = ?", (demo_id,))
    if not rows:
        raise PrimerError(f"no demonstration {demo_id}")
    return _info(rows[0])


class DemoSession:
    """One demonstration in progress. `previews()` then `choose(i)`, until `done`; `stop()` to leave."""

    def __init__(
        self,
        ws: Workspace,
        menu: list[MenuItem],
        segment: int = 20,
        seed: int | None = None,
        start: tuple[int, int] | None = None,
        who: str = PERSON,
        policy_seed: int | None = None,
        previewer: Previewer | None = None,
    ) -> None:
        if not 1 <= segment <= 1000:
            raise PrimerError("the segment length must be between 1 and 1000 steps")
        if not menu:
            raise PrimerError("the menu is empty")
        self.ws, self.menu, self.segment, self.who = ws, menu, segment, who
        space = action_space_of(ws.env_id, ws.env_kwargs)
        prefix = as_actions([], space)
        start_episode = None
        if start is not None:
            start_episode, step = start
            info = get_episode(ws, start_episode)
            if info.is_evaluation:
                raise PrimerError(
                    f"episode {start_episode} is an evaluation episode; demonstrate from another"
                )
            if not 0 <= step < info.length:
                raise PrimerError(f"step {step} is not a state to continue from in episode {start_episode}")
            ro = load_rollout(ws, start_episode)
            seed, prefix = ro.seed, as_actions(ro.actions[:step], space)
        if seed is None:
            seed = next_seed(ws)
        elif start is None:
            check_data_seeds(seed)
        self.seed = int(seed)
        self.policy_seed = int(policy_seed if policy_seed is not None else (self.seed * 7919 + 13) % 2**31)
        self.actions = prefix
        self.start_step = len(prefix)
        self.previewer = previewer or PreviewRunner(ws, menu)
        self._own_previewer = previewer is None
        self.decision = 0
        self.draw = 0
        self.ret = 0.0
        self.done = False
        self.success = False
        self.current: list[Segment] = []
        self.shown_at = 0.0
        self.seconds = 0.0
        with ws.transaction() as db:
            cur = db.execute(
                "INSERT INTO demonstrations (env_id, seed, start_episode, start_step, segment, menu,"
                " policy_seed, who, pid, state, created_at) VALUES (?,?,?,?,?,?,?,?,?,?,?)",
                (
                    ws.env_id,
                    self.seed,
                    start_episode,
                    self.start_step,
                    segment,
                    json.dumps([m.to_json() for m in menu]),
                    self.policy_seed,
                    who,
                    os.getpid(),
                    "open",
                    time.time(),
                ),
            )
            self.id = int(cur.lastrowid or 0)

    @property
    def step(self) -> int:
        return len(self.actions)

    def rng_seeds(self) -> list[int]:
        return [rng_seed_for(self.policy_seed, self.decision, i, self.draw) for i in range(len(self.menu))]

    def previews(self, thumb_width: int | None = None, prefetch: bool = True) -> list[Segment]:
        """One preview per menu item from the current state (recomputed on every call)."""
        if self.done:
            raise PrimerError("the demonstration has ended")
        self.current = self.previewer.run(
            self.seed, self.actions, self.segment, self.rng_seeds(), thumb_width
        )
        self.shown_at = time.monotonic()
        if prefetch:
            self.previewer.prefetch([(self.seed, s.end_prefix) for s in self.current if not s.ended])
        return self.current

    def resample(self, thumb_width: int | None = None) -> list[Segment]:
        """New samples of every preview from the same state."""
        self.draw += 1
        return self.previews(thumb_width)

    def choose(self, option: int, seconds: float | None = None) -> Segment:
        """Take preview `option`; store the previews and one comparison per rejected preview."""
        if not self.current:
            raise PrimerError("no previews to choose from yet")
        if not 0 <= option < len(self.current):
            raise PrimerError(f"choose 1-{len(self.current)}, not {option + 1}")
        if seconds is None:
            seconds = time.monotonic() - self.shown_at
        chosen = self.current[option]
        rel = f"demos/{self.id}/{self.decision:04d}.npz"
        arrays: dict[str, np.ndarray] = {}
        for i, seg in enumerate(self.current):
            arrays |= segment_arrays(f"o{i}_", seg)
        write_npz_atomic(self.ws.path(rel), arrays)
        self.ret += chosen.ret
        self.seconds += seconds
        self.done = chosen.ended
        self.success = chosen.success
        with self.ws.removed_on_failure(rel), self.ws.transaction() as db:
            ids = [
                insert_segment(db, seg, rel, f"o{i}_", self.id, self.decision, i)
                for i, seg in enumerate(self.current)
            ]
            for i, seg_id in enumerate(ids):
                if i != option:
                    insert_comparison(
                        db, ids[option], seg_id, "demo", self.who, seconds, self.id, self.decision
                    )
            db.execute(
                "UPDATE demonstrations SET choices = choices + 1, return = ?, seconds = ?, success = ?"
                " WHERE id = ?",
                (self.ret, self.seconds, int(self.success), self.id),
            )
        log_effort(self.ws, CHOICES, 1, source=self.who, context="demo")
        log_effort(self.ws, SECONDS, seconds, source=self.who, context="demo")
        self.actions = chosen.end_prefix
        self.decision += 1
        self.draw = 0
        self.current = []
        if self.done:
            self._finish("ended")
        return chosen

    def stop(self) -> DemoInfo:
        """Leave: everything chosen so far is kept, and saved as an episode if anything was chosen."""
        if not self.done:
            return self._finish("stopped")
        return get_demo(self.ws, self.id)

    def close(self) -> None:
        if self._own_previewer:
            self.previewer.close()

    def _finish(self, state: str) -> DemoInfo:
        self.done = True
        return finish_demo(self.ws, self.id, state)


def finish_demo(ws: Workspace, demo_id: int, state: str = "stopped") -> DemoInfo:
    """Close a demonstration: save its path as an episode (rebuilt by replay) and mark it.

    One in which nothing was chosen holds nothing and is removed (opening the screen and
    leaving must not pile up empty demonstrations); its last state is returned.
    """
    demo = get_demo(ws, demo_id)
    if demo.state != "open":
        return demo
    if demo.choices == 0:
        with ws.transaction() as db:
            db.execute("DELETE FROM demonstrations WHERE id = ? AND choices = 0", (demo_id,))
        return replace(demo, state=state)
    actions = demo_actions(ws, demo_id)
    episode_id = None
    if len(actions) > demo.start_step:
        ro = replay_rollout(ws.env_id, ws.env_kwargs, demo.seed, actions)
        episode_id = store_episode(
            ws, ro, source="demo", policy=f"demo:{demo_id}", policy_seed=demo.policy_seed
        ).id
    with ws.transaction() as db:
        db.execute(
            "UPDATE demonstrations SET state = ?, episode_id = ?, ended_at = ? WHERE id = ?",
            (state, episode_id, time.time(), demo_id),
        )
    return get_demo(ws, demo_id)


def close_stale_demos(ws: Workspace) -> list[int]:
    """Finish open demonstrations whose process is gone (a crash or a kill); their choices are kept."""
    closed = []
    for r in ws.query("SELECT id, pid FROM demonstrations WHERE state = 'open'"):
        if r["pid"] == os.getpid() or _alive(r["pid"]):
            continue
        finish_demo(ws, r["id"], "stopped")
        closed.append(int(r["id"]))
    return closed


def _alive(pid: int | None) -> bool:
    if not pid:
        return False
    try:
        os.kill(pid, 0)
    except (ProcessLookupError, OverflowError):  # gone, or no process could have that pid
        return False
    except PermissionError:
        return True
    return True


def _chosen(ws: Workspace, demo_id: int) -> list[Any]:
    """Per decision, the chosen segment's row (the one that is `better` in that decision's comparisons,
    or the only one for a one-item menu)."""
    rows = ws.query(
        "SELECT s.* FROM segments s WHERE s.demo_id = ? AND ("
        " s.id IN (SELECT better_id FROM comparisons WHERE demo_id = ?)"
        " OR (SELECT COUNT(*) FROM segments t WHERE t.demo_id = s.demo_id AND t.decision = s.decision) = 1)"
        " ORDER BY s.decision",
        (demo_id, demo_id),
    )
    return list(rows)


def demo_actions(ws: Workspace, demo_id: int) -> np.ndarray:
    """The demonstration's whole action sequence from the reset (start prefix included)."""
    chosen = _chosen(ws, demo_id)
    if not chosen:
        demo = get_demo(ws, demo_id)
        space = action_space_of(ws.env_id, ws.env_kwargs)
        if demo.start_episode is None:
            return as_actions([], space)
        return as_actions(load_rollout(ws, demo.start_episode).actions[: demo.start_step], space)
    return load_segment(ws, int(chosen[-1]["id"])).end_prefix


def verify_demo(ws: Workspace, demo_id: int) -> list[str]:
    """Recompute every stored preview from its start state and sampling seed, and the
    episode from the seed; return what differs (empty: the demonstration replays exactly)."""
    demo = get_demo(ws, demo_id)
    problems: list[str] = []
    runner = PreviewRunner(ws, demo.menu)
    try:
        for r in ws.query("SELECT * FROM segments WHERE demo_id = ? ORDER BY decision, option", (demo_id,)):
            stored = load_segment(ws, int(r["id"]))
            seeds = [0] * len(demo.menu)
            seeds[r["option"]] = int(r["rng_seed"] or 0)
            again = runner.preview(
                r["option"], stored.seed, stored.prefix, demo.segment, seeds[r["option"]], None
            )
            if not (
                np.array_equal(again.actions, stored.actions)
                and np.array_equal(again.observations, stored.observations)
            ):
                problems.append(f"decision {r['decision']} option {r['option'] + 1} ({r['label']}) differs")
    finally:
        runner.close()
    if demo.episode_id is not None:
        ro = load_rollout(ws, demo.episode_id)
        again_ro = replay_rollout(ws.env_id, ws.env_kwargs, demo.seed, demo_actions(ws, demo_id))
        if not np.array_equal(ro.observations, again_ro.observations):
            problems.append(f"episode {demo.episode_id} does not match its replay")
    return problems
