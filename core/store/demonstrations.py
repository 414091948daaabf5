"""Demonstrations as records: each one's menu, decisions and state, and its path as an episode.

A demonstration in progress is `core.feedback.demonstration.DemoSession`. Decisions are stored as
they happen (one file and one transaction each), so leaving or a crash keeps everything chosen so
far. When a demonstration ends or stops, its path is saved as an episode (source `demo`), rebuilt
by replay from the seed, so it can be browsed and labelled like any other.
"""

import math
import os
import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from gymnasium import spaces

from core.common.errors import Bound, PrimerError
from core.common.text import shown
from core.envs.env import action_space_of, as_actions
from core.store.comparisons import MAX_SEGMENT_STEPS, load_segment
from core.store.episodes import load_rollout, store_episode
from core.store.option_ends import GoalEnd
from core.store.replay import replay_rollout
from core.store.workspace import Workspace, checked_rows, stored_json, typed_row


@dataclass(frozen=True)
class MenuItem:
    """One choice of a demonstration: a primitive, or one action repeated."""

    kind: str
    name: str = ""
    action: int = 0
    action_name: str = field(default="", compare=False)  # for people ("main" for repeat:2); not stored
    ends: GoalEnd | None = None
    """A goal primitive run as an option: the rule it ended by (its own, or the menu's), kept
    with the demonstration so its previews recompute exactly whatever the primitive says later."""

    @property
    def label(self) -> str:
        return self.name if self.kind == "primitive" else f"repeat:{self.action}"

    @property
    def title(self) -> str:
        """The label with the repeated action's name: `repeat:2 (main)`."""
        return f"{self.label} ({self.action_name})" if self.action_name else self.label

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"kind": self.kind, "name": self.name, "action": self.action}
        return out | ({"ends": self.ends.to_json()} if self.ends else {})

    @classmethod
    def from_json(cls, raw: dict[str, Any]) -> "MenuItem":
        """A stored item, checked: a primitive by name, or one action repeated."""
        ok = isinstance(raw, dict) and raw.get("kind") in ("primitive", "repeat")
        name, action = (raw.get("name", ""), raw.get("action", 0)) if ok else ("", 0)
        ok = ok and isinstance(name, str) and len(name) <= 200 and name.isprintable()
        if not (ok and isinstance(action, int) and not isinstance(action, bool) and 0 <= action < 2**31):
            raise PrimerError(f"a stored menu item is malformed: {str(raw)[:80]}; run `primer doctor`")
        ends = None
        if raw.get("ends") is not None:
            try:
                ends = GoalEnd.from_json(raw["ends"])
            except PrimerError as exc:
                raise PrimerError(
                    f"a stored menu item's end is malformed ({exc}); run `primer doctor`"
                ) from None
        return cls(raw["kind"], name, action, ends=ends)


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


SEGMENT_STEPS = Bound(1, 1000, "steps a person watches per choice")
"""A demonstration's segment: the steps a menu item runs for a choice (one that does not end
at its goal), and a policy over primitives' fixed run."""
MAX_MENU = 9
"""The most items a menu holds: keys 1 to 9 choose them."""


def _info(ws: Workspace, r: Any) -> DemoInfo:
    return typed_row(r, lambda row: _info_of(ws, row), f"demonstration {r['id']}")


def _info_of(ws: Workspace, r: Any) -> DemoInfo:
    where = f"demonstration {r['id']}"
    counts = ("choices", "start_step")
    sound = (
        all(isinstance(r[c], int) and 0 <= r[c] <= 10**9 for c in counts)
        and isinstance(r["segment"], int)
        and 1 <= r["segment"] <= MAX_SEGMENT_STEPS
        and all(isinstance(r[c], int) and 0 <= r[c] < 2**32 for c in ("seed", "policy_seed"))
        and r["success"] in (0, 1)
        and all(isinstance(r[c], int | float) and math.isfinite(r[c]) for c in ("return", "seconds"))
        and r["seconds"] >= 0
    )
    if not sound:
        raise PrimerError(
            f"{where}: its seeds, counts, return or seconds in primer.sqlite are not what Primer"
            " writes; run `primer doctor`"
        )
    if r["env_id"] != ws.env_id:
        raise PrimerError(
            f"{where} is of {shown(r['env_id'], 80)}, not of the workspace's env {shown(ws.env_id, 80)};"
            " run `primer doctor`"
        )
    for column, found in (("episode_id", "episode_found"), ("start_episode", "start_found")):
        if not r[found]:
            raise PrimerError(
                f"{where}: primer.sqlite has no episode {shown(str(r[column]), 30)}, which it names"
                " as its path or its start; run `primer doctor`"
            )
    if r["episode_id"] is not None and r["episode_policy"] != f"demo:{r['id']}":
        raise PrimerError(
            f"{where}: episode {shown(str(r['episode_id']), 30)}, which it names as its path, is not"
            " its own (another demonstration's, or a recording); run `primer doctor`"
        )
    start_ok = (
        r["start_step"] == 0
        if r["start_episode"] is None
        else r["start_seed"] == r["seed"]
        and isinstance(r["start_length"], int)
        and r["start_step"] <= r["start_length"]
    )
    if not start_ok:
        raise PrimerError(
            f"{where}: its start (episode {shown(str(r['start_episode']), 30)}, step"
            f" {shown(str(r['start_step']), 30)}) is not a state of that episode; run `primer doctor`"
        )
    menu = [MenuItem.from_json(m) for m in stored_json(r["menu"], f"{where}: its menu", list)]
    _check_menu(ws, menu, where)
    return DemoInfo(
        id=r["id"],
        env_id=r["env_id"],
        seed=r["seed"],
        start_episode=r["start_episode"],
        start_step=r["start_step"],
        segment=r["segment"],
        menu=menu,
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


def _check_menu(ws: Workspace, menu: list[MenuItem], where: str) -> None:
    """A stored menu is one a demonstration could have: 1 to `MAX_MENU` distinct items, each
    repeated action one of the env's."""
    space = action_space_of(ws.env_id, ws.env_kwargs) if any(m.kind == "repeat" for m in menu) else None
    fits = all(
        m.kind != "repeat" or (isinstance(space, spaces.Discrete) and space.contains(m.action)) for m in menu
    )
    if space is not None and not isinstance(space, spaces.Discrete):  # the settings, not the row
        raise PrimerError(
            f"{where}: its menu repeats actions, and the env with the workspace's stored settings"
            f" acts in {shown(str(space), 80)}: the settings in primer.sqlite were changed outside"
            " Primer; run `primer doctor`"
        )
    if not (1 <= len(menu) <= MAX_MENU and len({m.label for m in menu}) == len(menu) and fits):
        raise PrimerError(
            f"{where}: its menu in primer.sqlite is not one a demonstration could have"
            f" ({shown(', '.join(m.label for m in menu), 80) or 'empty'}); run `primer doctor`"
        )


_SELECT = (
    "SELECT d.*,"
    " (d.episode_id IS NULL OR d.episode_id IN (SELECT id FROM episodes)) AS episode_found,"
    " (d.start_episode IS NULL OR d.start_episode IN (SELECT id FROM episodes)) AS start_found,"
    " (SELECT policy FROM episodes WHERE id = d.episode_id) AS episode_policy,"
    " (SELECT length FROM episodes WHERE id = d.start_episode) AS start_length,"
    " (SELECT seed FROM episodes WHERE id = d.start_episode) AS start_seed"
    " FROM demonstrations d"
)
"""Each row, and what it needs of the episodes it names: that they exist, that its path is its
own episode, that its start lies in its start episode (a row that fails was changed outside
Primer)."""


def list_demos(ws: Workspace, problems: list[str] | None = None) -> list[DemoInfo]:
    """Every demonstration; a damaged row is an error, or with `problems` left out and
    described there (`checked_rows`)."""
    return checked_rows(ws.query(f"{_SELECT} ORDER BY d.id"), lambda r: _info(ws, r), problems)


def get_demo(ws: Workspace, demo_id: int) -> DemoInfo:
    rows = ws.query(f"{_SELECT} WHERE d.id = ?", (demo_id,))
    if not rows:
        raise PrimerError(f"no demonstration {demo_id}: `primer demos` lists them")
    return _info(ws, rows[0])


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
