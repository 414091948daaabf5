"""The workspace's SQLite schema, in one place so its version is honest.

Bump `SCHEMA_VERSION` with every change and add a migration step; opening a
workspace with a newer version is refused rather than guessed at.
"""

SCHEMA_VERSION = 1
APP_ID = "primer-workspace"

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
