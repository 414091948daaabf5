"""Demonstrations: a person (or a scripted stand-in) picks, every N steps, which menu item runs next.

At each decision every menu item gets a preview of N steps from the exact
current state (`core.feedback.previews`). A choice appends the chosen preview's actions,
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

import numpy as np

from core.common.errors import PrimerError
from core.common.numbers import is_int
from core.common.seeds import check_data_seeds
from core.common.text import shown
from core.envs.env import action_space_of, as_actions
from core.feedback.previews import Previewer, PreviewRunner, rng_seed_for
from core.store.comparisons import Segment, insert_comparison, insert_segment, load_segment, segment_arrays
from core.store.demonstrations import SEGMENT_STEPS, DemoInfo, MenuItem, demo_actions, finish_demo, get_demo
from core.store.effort import CHOICES, SECONDS, log_effort
from core.store.episodes import get_episode, load_rollout, reserve_seeds
from core.store.labels import PERSON
from core.store.replay import replay_rollout
from core.store.workspace import Workspace, write_npz_atomic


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
        SEGMENT_STEPS.check("the segment length", segment)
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
        if seed is None:  # claimed, so that demonstrations side by side never share a seed
            seed = reserve_seeds(ws, 1)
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
        # What the demonstration becomes once the choice is stored; a choice the workspace
        # refuses (busy, full) leaves it as it was.
        ret, total = self.ret + chosen.ret, self.seconds + seconds
        with self.ws.removed_on_failure(rel), self.ws.transaction() as db:
            if not db.execute(
                "SELECT 1 FROM demonstrations WHERE id = ? AND state = 'open'", (self.id,)
            ).fetchone():
                raise PrimerError(  # its row removed or ended by another program: nothing stored
                    f"demonstration {self.id} is no longer open in the workspace (another program"
                    " removed or ended it); nothing of this choice was stored"
                )
            ids = [
                insert_segment(db, seg, rel, f"o{i}_", self.id, self.decision, i)
                for i, seg in enumerate(self.current)
            ]
            for i, seg_id in enumerate(ids):
                # Another item that took the very same steps was not rejected: it was chosen too.
                if i != option and not np.array_equal(self.current[i].actions, chosen.actions):
                    insert_comparison(
                        db, ids[option], seg_id, "demo", self.who, seconds, self.id, self.decision
                    )
            db.execute(
                "UPDATE demonstrations SET choices = choices + 1, return = ?, seconds = ?, success = ?"
                " WHERE id = ?",
                (ret, total, int(chosen.success), self.id),
            )
        self.ret, self.seconds, self.done, self.success = ret, total, chosen.ended, chosen.success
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


def verify_demo(ws: Workspace, demo_id: int) -> list[str]:
    """Recompute every stored preview from its start state and sampling seed, and the
    episode from the seed; return what differs (empty: the demonstration replays exactly)."""
    demo = get_demo(ws, demo_id)
    problems: list[str] = []
    rows = ws.query("SELECT * FROM segments WHERE demo_id = ? ORDER BY decision, option", (demo_id,))
    # Numbers in order (10 after 9), and any crafted cell that is no number after them.
    decisions = sorted(
        {r["decision"] for r in rows}, key=lambda d: (0, d, "") if is_int(d) else (1, 0, str(d))
    )
    if decisions != list(range(len(decisions))):  # the path is read decision by decision
        problems.append(
            f"its segments' decisions are {shown(', '.join(map(str, decisions)), 80)}, not 0 to"
            f" {len(decisions) - 1}: segment rows were changed outside Primer"
        )
    for r in rows:
        if r["decision"] == 0 and (r["seed"], r["start_step"]) != (demo.seed, demo.start_step):
            problems.append(f"decision 0: segment {r['id']} does not start where the demonstration does")
    runner = PreviewRunner(ws, demo.menu)
    try:
        for r in rows:
            option = r["option"]
            if not (isinstance(option, int) and 0 <= option < len(demo.menu)):
                problems.append(f"decision {r['decision']}: segment {r['id']} is of no item of the menu")
                continue
            stored = load_segment(ws, int(r["id"]))
            again = runner.preview(
                option, stored.seed, stored.prefix, demo.segment, stored.rng_seed or 0, None
            )
            if not (
                np.array_equal(again.actions, stored.actions)
                and np.array_equal(again.observations, stored.observations)
            ):
                problems.append(f"decision {r['decision']} option {r['option'] + 1} ({r['label']}) differs")
            elif not np.array_equal(again.rewards, stored.rewards):  # what a reward model's baseline reads
                problems.append(
                    f"decision {r['decision']} option {r['option'] + 1} ({r['label']}): its rewards are"
                    " not what its replay gives"
                )
            elif (again.terminated, again.truncated) != (stored.terminated, stored.truncated):
                problems.append(
                    f"decision {r['decision']} option {r['option'] + 1} ({r['label']}): stored as"
                    f" terminated={stored.terminated}, truncated={stored.truncated}, its replay gives"
                    f" terminated={again.terminated}, truncated={again.truncated}"
                )
            elif again.at_goal != stored.at_goal:  # how the reward model holds its end depends on it
                problems.append(
                    f"decision {r['decision']} option {r['option'] + 1} ({r['label']}): stored as"
                    f" {_ended(stored.at_goal)}, but its replay is {_ended(again.at_goal)}"
                )
    finally:
        runner.close()
    if demo.episode_id is not None:
        ro = load_rollout(ws, demo.episode_id)
        again_ro = replay_rollout(ws.env_id, ws.env_kwargs, demo.seed, demo_actions(ws, demo_id))
        if not (
            np.array_equal(ro.observations, again_ro.observations)
            and np.array_equal(ro.rewards, again_ro.rewards)
        ):
            problems.append(f"episode {demo.episode_id} does not match its replay")
    return problems


def _ended(at_goal: bool | None) -> str:
    return {None: "a fixed run", True: "a run that reached its goal", False: "a run that did not"}[at_goal]
