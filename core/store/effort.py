"""Human effort, counted by the engine for people and scripted users alike.

Labels count by their source; seconds and keystrokes are logged as effort events
by whatever front end a person used. Only sources that are people count as
human effort in reports.
"""

import time
from typing import Any

from core.store.labels import PERSON, SOUND_LABEL
from core.store.workspace import Workspace

SECONDS = "seconds"
KEYSTROKES = "keystrokes"
CHOICES = "choices"
"""One per demonstration choice."""


def log_effort(ws: Workspace, kind: str, amount: float, source: str = PERSON, context: str = "") -> None:
    if amount <= 0:
        return
    with ws.transaction() as db:
        db.execute(
            "INSERT INTO effort (kind, source, amount, context, created_at) VALUES (?,?,?,?,?)",
            (kind, source, float(amount), context, time.time()),
        )


def effort_summary(ws: Workspace) -> dict[str, Any]:
    labels: dict[str, dict[str, int]] = {}
    for r in ws.query(
        "SELECT g.name AS goal, l.source AS source, COUNT(*) AS n FROM labels l"
        f" JOIN goals g ON g.id = l.goal_id JOIN episodes e ON e.id = l.episode_id WHERE {SOUND_LABEL}"
        " GROUP BY g.name, l.source ORDER BY g.name, l.source",
        (ws.env_id,),
    ):
        labels.setdefault(r["goal"], {})[r["source"]] = int(r["n"])
    events: dict[str, dict[str, float]] = {}
    for r in ws.query(
        "SELECT kind, context, SUM(amount) AS total FROM effort WHERE source = ? GROUP BY kind, context",
        (PERSON,),
    ):
        events.setdefault(r["kind"], {})[r["context"] or "other"] = float(r["total"])
    human_labels = sum(by.get(PERSON, 0) for by in labels.values())
    return {
        "labels": labels,
        "human_labels": human_labels,
        "seconds": events.get(SECONDS, {}),
        "keystrokes": events.get(KEYSTROKES, {}),
        "choices": events.get(CHOICES, {}),
        "comparisons": _comparisons(ws),
    }


def _comparisons(ws: Workspace) -> dict[str, int]:
    """Comparisons by source; `human` counts demonstration choices and judgements, not rules."""
    by = {
        r["source"]: int(r["n"])
        for r in ws.query("SELECT source, COUNT(*) AS n FROM comparisons GROUP BY source")
    }
    return {**by, "human": by.get("demo", 0) + by.get("judge", 0)}
