"""Named goal states that frames are labelled against.

A goal is about what the agent sees (`obs`) or also what it does
(`obs+action`, for goals like "engines off"). For an `obs+action` goal only
steps that have an action (all but the last frame) can be labelled.
"""

import re
import time
from dataclasses import dataclass
from typing import Any

from core.errors import PrimerError
from core.workspace import Workspace

FEATURES = ("obs", "obs+action")
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_.-]{0,63}$")


@dataclass(frozen=True)
class Goal:
    id: int
    name: str
    features: str
    description: str
    preset: str | None
    created_at: float

    def to_json(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "name": self.name,
            "features": self.features,
            "description": self.description,
            "preset": self.preset,
            "created_at": self.created_at,
        }


RESERVED = ("import",)  # `primer labels import FILE` reads a file


def check_name(name: str) -> str:
    if name in RESERVED:
        raise PrimerError(f"{name!r} is reserved; pick another goal name")
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise PrimerError(
            f"goal name {name!r} must start with a letter and use only letters, digits, "
            "'_', '-' or '.' (at most 64)"
        )
    return name


def check_text(text: str, what: str, limit: int = 1000) -> str:
    """Free text stored in the workspace and shown in tables: printable, one line."""
    if not isinstance(text, str) or len(text) > limit:
        raise PrimerError(f"{what} must be text of at most {limit} characters")
    if any(not ch.isprintable() for ch in text):
        raise PrimerError(f"{what} must not contain newlines or control characters: {text!r}")
    return text


def add_goal(
    ws: Workspace,
    name: str,
    features: str = "obs",
    description: str = "",
    preset: str | None = None,
) -> Goal:
    check_name(name)
    check_text(description, "the description")
    if features not in FEATURES:
        raise PrimerError(f"--features must be one of {', '.join(FEATURES)}, not {features!r}")
    with ws.transaction() as db:
        if db.execute("SELECT 1 FROM goals WHERE name = ?", (name,)).fetchone():
            raise PrimerError(f"goal {name!r} already exists")
        db.execute(
            "INSERT INTO goals (name, features, description, preset, created_at) VALUES (?,?,?,?,?)",
            (name, features, description, preset, time.time()),
        )
    return get_goal(ws, name)


def _goal(row: Any) -> Goal:
    return Goal(
        id=int(row["id"]),
        name=row["name"],
        features=row["features"],
        description=row["description"],
        preset=row["preset"],
        created_at=float(row["created_at"]),
    )


def get_goal(ws: Workspace, name: str) -> Goal:
    rows = ws.query("SELECT * FROM goals WHERE name = ?", (name,))
    if not rows:
        names = [g.name for g in list_goals(ws)]
        known = ", ".join(names) if names else "none yet"
        raise PrimerError(f"no goal {name!r} (goals: {known}); add it with `primer goal add {name}`")
    return _goal(rows[0])


def list_goals(ws: Workspace) -> list[Goal]:
    return [_goal(r) for r in ws.query("SELECT * FROM goals ORDER BY id")]


def set_preset(ws: Workspace, goal: Goal, preset: str) -> Goal:
    with ws.transaction() as db:
        db.execute("UPDATE goals SET preset = ? WHERE id = ?", (preset, goal.id))
    return get_goal(ws, goal.name)


def labelable_steps(goal: Goal, length: int) -> range:
    """Steps of an episode of `length` actions that can carry a label for `goal`."""
    return range(length) if goal.features == "obs+action" else range(length + 1)


LAST_GOAL = "last_goal"  # the meta key of the goal a person last worked on


def remember_goal(ws: Workspace, name: str) -> None:
    """Keep the goal a person picked, so the next start opens with it."""
    get_goal(ws, name)
    with ws.transaction() as db:
        db.execute("INSERT OR REPLACE INTO meta (key, value) VALUES (?, ?)", (LAST_GOAL, name))


def remembered_goal(ws: Workspace) -> str | None:
    """The goal last picked, if it still exists."""
    rows = ws.query("SELECT value FROM meta WHERE key = ?", (LAST_GOAL,))
    if not rows:
        return None
    name = str(rows[0]["value"])
    return name if any(g.name == name for g in list_goals(ws)) else None
