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


MAX_AMOUNT = 1e12
"""More than any person gives (30,000 years in seconds): a larger amount is not one Primer wrote."""
SOUND_EFFORT = (
    "typeof(amount) IN ('integer', 'real') AND amount > 0 AND amount <= ?"
    " AND kind IN ('seconds', 'keystrokes', 'choices') AND typeof(source) = 'text'"
    " AND typeof(context) = 'text' AND length(context) <= 40 AND context NOT GLOB '*[^a-z_]*'"
)
"""An effort row as Primer writes it (the parameter: `MAX_AMOUNT`): the rows every count
counts; `damaged_effort` names the others."""
IDS_NAMED = 10


def damaged_effort(ws: Workspace) -> list[str]:
    """One line naming the effort rows Primer could not have written, if any."""
    rows = ws.query(f"SELECT id FROM effort WHERE NOT ({SOUND_EFFORT}) ORDER BY id", (MAX_AMOUNT,))
    if not rows:
        return []
    ids = ", ".join(str(r["id"]) for r in rows[:IDS_NAMED]) + (", …" if len(rows) > IDS_NAMED else "")
    return [
        f"{len(rows):,} effort row{'s' if len(rows) != 1 else ''} not as Primer writes them (an amount"
        " that is not a positive finite number, or a kind or context it does not write) count"
        f" nowhere: id {ids}"
    ]


def effort_summary(ws: Workspace, problems: list[str] | None = None) -> dict[str, Any]:
    """Labels by goal and source, and a person's seconds, keystrokes and choices by context;
    effort rows Primer could not have written count nowhere and are said in `problems`."""
    if problems is not None:
        problems += damaged_effort(ws)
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
        f"SELECT kind, context, SUM(amount) AS total FROM effort WHERE source = ? AND {SOUND_EFFORT}"
        " GROUP BY kind, context",
        (PERSON, MAX_AMOUNT),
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
