"""The workspace's SQLite schema, in one place so its version is honest.

Bump `SCHEMA_VERSION` with every change and add its step to `MIGRATIONS`; a
workspace is created at version 1 and migrated forward, so new and upgraded
workspaces go through the same statements. A newer version is refused.
"""

import sqlite3
from functools import cache

SCHEMA_VERSION = 8
APP_ID = "primer-workspace"
TABLES = (
    "meta",
    "episodes",
    "goals",
    "labels",
    "effort",
    "discriminators",
    "jobs",
    "primitives",
    "demonstrations",
    "segments",
    "comparisons",
    "reward_models",
)
"""Every table a workspace of `SCHEMA_VERSION` has (checked on open)."""

SCHEMA = """
CREATE TABLE meta (
    key   TEXT PRIMARY KEY,
    value TEXT NOT NULL
);
CREATE TABLE episodes (
    id          INTEGER PRIMARY KEY,
    uid         TEXT NOT NULL UNIQUE,
    env_id      TEXT NOT NULL,
    seed        INTEGER NOT NULL,
    policy_seed INTEGER,
    length      INTEGER NOT NULL,
    return      REAL NOT NULL,
    terminated  INTEGER NOT NULL,
    truncated   INTEGER NOT NULL,
    source      TEXT NOT NULL,
    policy      TEXT NOT NULL,
    created_at  REAL NOT NULL,
    path        TEXT NOT NULL
);
CREATE TABLE goals (
    id          INTEGER PRIMARY KEY,
    name        TEXT NOT NULL UNIQUE,
    features    TEXT NOT NULL CHECK (features IN ('obs', 'obs+action')),
    description TEXT NOT NULL DEFAULT '',
    preset      TEXT,
    created_at  REAL NOT NULL
);
CREATE TABLE labels (
    goal_id    INTEGER NOT NULL REFERENCES goals(id) ON DELETE CASCADE,
    episode_id INTEGER NOT NULL REFERENCES episodes(id) ON DELETE CASCADE,
    step       INTEGER NOT NULL,
    positive   INTEGER NOT NULL CHECK (positive IN (0, 1)),
    source     TEXT NOT NULL,
    created_at REAL NOT NULL,
    PRIMARY KEY (goal_id, episode_id, step)
);
CREATE INDEX labels_by_episode ON labels (episode_id, goal_id);
CREATE TABLE effort (
    id         INTEGER PRIMARY KEY,
    kind       TEXT NOT NULL,
    source     TEXT NOT NULL,
    amount     REAL NOT NULL,
    context    TEXT NOT NULL DEFAULT '',
    created_at REAL NOT NULL
);
"""

# version -> statements that bring a workspace from version-1 to version.
BOOKKEEPING: dict[tuple[str, str], int | None] = {
    ("jobs", "pid"): None,
    ("jobs", "step"): 0,
    ("jobs", "total"): 0,
    ("jobs", "started_at"): None,
    ("jobs", "finished_at"): None,
    ("goals", "support_of"): None,
    ("goals", "gamma"): None,
}
"""Cells with the value a new row holds when nothing is said: a job's progress, which nothing is
derived from, and a goal's optional settings (NULL: the default). One changed to another type
is put back to that value (the row copied aside first) rather than the row set aside: a goal
that labels and discriminators refer to keeps them."""

MIGRATIONS: dict[int, str] = {
    2: """
CREATE TABLE discriminators (
    id         INTEGER PRIMARY KEY,
    goal_id    INTEGER NOT NULL REFERENCES goals(id) ON DELETE CASCADE,
    version    INTEGER NOT NULL,
    path       TEXT NOT NULL,
    config     TEXT NOT NULL,
    metrics    TEXT NOT NULL,
    created_at REAL NOT NULL,
    UNIQUE (goal_id, version)
);
CREATE TABLE jobs (
    id          INTEGER PRIMARY KEY,
    kind        TEXT NOT NULL,
    name        TEXT NOT NULL,
    state       TEXT NOT NULL CHECK (state IN ('queued', 'running', 'done', 'failed', 'cancelled')),
    config      TEXT NOT NULL,
    pid         INTEGER,
    step        INTEGER NOT NULL DEFAULT 0,
    total       INTEGER NOT NULL DEFAULT 0,
    metrics     TEXT NOT NULL DEFAULT '{}',
    result      TEXT NOT NULL DEFAULT '{}',
    error       TEXT NOT NULL DEFAULT '',
    created_at  REAL NOT NULL,
    started_at  REAL,
    finished_at REAL
);
CREATE TABLE primitives (
    id         INTEGER PRIMARY KEY,
    name       TEXT NOT NULL UNIQUE,
    kind       TEXT NOT NULL,
    goal_id    INTEGER REFERENCES goals(id),
    disc_id    INTEGER REFERENCES discriminators(id),
    job_id     INTEGER REFERENCES jobs(id),
    path       TEXT NOT NULL,
    config     TEXT NOT NULL,
    steps      INTEGER NOT NULL,
    seconds    REAL NOT NULL,
    created_at REAL NOT NULL
);
""",
    3: """
CREATE TABLE demonstrations (
    id           INTEGER PRIMARY KEY,
    env_id       TEXT NOT NULL,
    seed         INTEGER NOT NULL,
    start_episode INTEGER REFERENCES episodes(id),
    start_step   INTEGER NOT NULL,
    segment      INTEGER NOT NULL,
    menu         TEXT NOT NULL,
    policy_seed  INTEGER NOT NULL,
    who          TEXT NOT NULL,
    pid          INTEGER,
    state        TEXT NOT NULL CHECK (state IN ('open', 'ended', 'stopped')),
    episode_id   INTEGER REFERENCES episodes(id),
    choices      INTEGER NOT NULL DEFAULT 0,
    return       REAL NOT NULL DEFAULT 0,
    landed       INTEGER NOT NULL DEFAULT 0,
    seconds      REAL NOT NULL DEFAULT 0,
    created_at   REAL NOT NULL,
    ended_at     REAL
);
CREATE TABLE segments (
    id         INTEGER PRIMARY KEY,
    env_id     TEXT NOT NULL,
    seed       INTEGER NOT NULL,
    start_step INTEGER NOT NULL,
    length     INTEGER NOT NULL,
    terminated INTEGER NOT NULL,
    truncated  INTEGER NOT NULL,
    return     REAL NOT NULL,
    label      TEXT NOT NULL,
    rng_seed   INTEGER,
    demo_id    INTEGER REFERENCES demonstrations(id) ON DELETE CASCADE,
    decision   INTEGER,
    option     INTEGER,
    path       TEXT NOT NULL,
    key        TEXT NOT NULL,
    created_at REAL NOT NULL
);
CREATE INDEX segments_by_demo ON segments (demo_id, decision);
CREATE TABLE comparisons (
    id         INTEGER PRIMARY KEY,
    better_id  INTEGER NOT NULL REFERENCES segments(id) ON DELETE CASCADE,
    worse_id   INTEGER NOT NULL REFERENCES segments(id) ON DELETE CASCADE,
    source     TEXT NOT NULL CHECK (source IN ('demo', 'judge', 'rule')),
    who        TEXT NOT NULL,
    seconds    REAL,
    demo_id    INTEGER REFERENCES demonstrations(id) ON DELETE CASCADE,
    decision   INTEGER,
    created_at REAL NOT NULL
);
""",
    4: """
CREATE TABLE reward_models (
    id         INTEGER PRIMARY KEY,
    name       TEXT NOT NULL,
    version    INTEGER NOT NULL,
    path       TEXT NOT NULL,
    config     TEXT NOT NULL,
    metrics    TEXT NOT NULL,
    created_at REAL NOT NULL,
    UNIQUE (name, version)
);
""",
    5: """
ALTER TABLE goals ADD COLUMN ignored TEXT NOT NULL DEFAULT '[]';
ALTER TABLE goals ADD COLUMN absorbing INTEGER CHECK (absorbing IN (0, 1));
UPDATE goals SET ignored = COALESCE((
    SELECT json_extract(d.config, '$.ignore') FROM discriminators d
    WHERE d.goal_id = goals.id AND json_valid(d.config) AND json_type(d.config, '$.ignore') = 'array'
    ORDER BY d.version DESC LIMIT 1
), '[]');
UPDATE goals SET absorbing = (
    SELECT json_extract(p.config, '$.ppo.absorbing') FROM primitives p
    WHERE p.goal_id = goals.id AND json_valid(p.config)
        AND json_type(p.config, '$.ppo.absorbing') IN ('true', 'false')
    ORDER BY p.id DESC LIMIT 1
)
""",
    6: """
ALTER TABLE demonstrations RENAME COLUMN landed TO success
""",
    7: """
ALTER TABLE jobs ADD COLUMN backend TEXT NOT NULL DEFAULT 'local';
ALTER TABLE jobs ADD COLUMN place TEXT NOT NULL DEFAULT ''
""",
    # No CHECK on these: a value edited out of range is one goal's damaged setting, which
    # `primer goal set` mends; a failing CHECK makes SQLite's own check call the whole file damaged.
    8: """
ALTER TABLE goals ADD COLUMN support_of TEXT;
ALTER TABLE goals ADD COLUMN gamma REAL
""",
}


def tables_at(version: int) -> set[str]:
    """The tables a workspace at schema `version` has: those of the first schema and of every
    migration up to it (a later migration makes the rest)."""
    return set(columns_at(version))


@cache
def columns_at(version: int) -> dict[str, frozenset[str]]:
    """Every table's columns at schema `version`: the statements run on an empty database."""
    conn = sqlite3.connect(":memory:")
    try:
        conn.executescript(SCHEMA)
        for v in range(2, version + 1):
            conn.executescript(MIGRATIONS[v])
        tables = [
            r[0]
            for r in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")
            if not r[0].startswith("sqlite_")  # SQLite's own
        ]
        return {t: frozenset(r[1] for r in conn.execute(f"PRAGMA table_info({t})")) for t in tables}
    finally:
        conn.close()
