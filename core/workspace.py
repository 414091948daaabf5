"""A workspace is one folder: SQLite metadata plus array files beside it.

All metadata writes go through `transaction()` so that a process killed at any
point leaves either the old or the new state, never a mix. The connection is
shared between threads (the TUI renders frames in workers), guarded by a lock.
"""

import json
import os
import sqlite3
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from core.errors import PrimerError
from core.fileio import write_with
from core.schema import APP_ID, MIGRATIONS, SCHEMA, SCHEMA_VERSION

DB_NAME = "primer.sqlite"


class Workspace:
    """An open workspace. Create with `Workspace.create`, open with `Workspace.open`."""

    def __init__(self, root: Path, conn: sqlite3.Connection) -> None:
        self.root = root
        self._conn = conn
        self._lock = threading.RLock()
        meta = dict(conn.execute("SELECT key, value FROM meta").fetchall())
        self.env_id: str = meta["env_id"]
        self.env_kwargs: dict[str, Any] = json.loads(meta.get("env_kwargs", "{}"))

    # -- lifecycle -----------------------------------------------------------------

    @classmethod
    def create(cls, root: Path, env_id: str, env_kwargs: dict[str, Any] | None = None) -> "Workspace":
        root = Path(root)
        db = root / DB_NAME
        if db.exists():
            raise PrimerError(f"{root} is already a workspace (found {db}); use it, or pick another folder")
        root.mkdir(parents=True, exist_ok=True)
        (root / "episodes").mkdir(exist_ok=True)
        tmp = root / f".{DB_NAME}.creating"
        tmp.unlink(missing_ok=True)
        conn = _connect(tmp)
        with conn:
            conn.executescript(SCHEMA)
            rows = {
                "app": APP_ID,
                "schema_version": "1",
                "env_id": env_id,
                "env_kwargs": json.dumps(env_kwargs or {}, sort_keys=True),
                "created_at": repr(time.time()),
            }
            conn.executemany("INSERT INTO meta VALUES (?, ?)", rows.items())
        _migrate(conn, 1)
        conn.execute("PRAGMA wal_checkpoint(TRUNCATE)")
        conn.close()
        # The database appears under its real name only once complete.
        os.replace(tmp, db)
        for suffix in ("-wal", "-shm"):
            Path(f"{tmp}{suffix}").unlink(missing_ok=True)
        return cls.open(root)

    @classmethod
    def open(cls, root: Path) -> "Workspace":
        root = Path(root)
        db = root / DB_NAME
        if not db.exists():
            raise PrimerError(f"no workspace at {root}: create one with `primer init --env ENV_ID -w {root}`")
        try:
            conn = _connect(db)
            meta = dict(conn.execute("SELECT key, value FROM meta").fetchall())
        except sqlite3.DatabaseError as exc:
            raise PrimerError(f"{db} is not a Primer workspace database ({exc})") from None
        if meta.get("app") != APP_ID:
            conn.close()
            raise PrimerError(f"{db} is an SQLite file but not a Primer workspace")
        version = int(meta.get("schema_version", "0"))
        if version > SCHEMA_VERSION:
            conn.close()
            raise PrimerError(
                f"{root} was written by a newer Primer (schema {version}, this one reads "
                f"up to {SCHEMA_VERSION}); upgrade Primer to open it"
            )
        if version < 1:
            conn.close()
            raise PrimerError(f"{db} has an unknown schema version {version!r}")
        _migrate(conn, version)
        return cls(root, conn)

    @classmethod
    def exists(cls, root: Path) -> bool:
        return (Path(root) / DB_NAME).exists()

    def close(self) -> None:
        with self._lock:
            self._conn.close()

    def __enter__(self) -> "Workspace":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- access --------------------------------------------------------------------

    @contextmanager
    def transaction(self) -> Iterator[sqlite3.Connection]:
        """An IMMEDIATE transaction: all of it commits, or none of it."""
        with self._lock:
            self._conn.execute("BEGIN IMMEDIATE")
            try:
                yield self._conn
            except BaseException:
                self._conn.execute("ROLLBACK")
                raise
            self._conn.execute("COMMIT")

    def query(self, sql: str, params: tuple[Any, ...] | dict[str, Any] = ()) -> list[sqlite3.Row]:
        with self._lock:
            return self._conn.execute(sql, params).fetchall()

    def path(self, relative: str) -> Path:
        return self.root / relative


def _migrate(conn: sqlite3.Connection, version: int) -> None:
    """Apply every migration after `version`, each in one transaction."""
    for target in range(version + 1, SCHEMA_VERSION + 1):
        conn.execute("BEGIN IMMEDIATE")
        try:
            for statement in MIGRATIONS[target].split(";"):
                if statement.strip():
                    conn.execute(statement)
            conn.execute("UPDATE meta SET value = ? WHERE key = 'schema_version'", (str(target),))
        except BaseException:
            conn.execute("ROLLBACK")
            raise
        conn.execute("COMMIT")


def _connect(path: Path) -> sqlite3.Connection:
    conn = sqlite3.connect(path, isolation_level=None, check_same_thread=False, timeout=30.0)
    conn.row_factory = sqlite3.Row
    conn.execute("PRAGMA journal_mode=WAL")
    conn.execute("PRAGMA synchronous=NORMAL")
    conn.execute("PRAGMA foreign_keys=ON")
    return conn


def write_npz_atomic(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """Write a compressed .npz under a temporary name, fsync, then rename into place."""
    for name, arr in arrays.items():
        if arr.dtype == object:
            raise ValueError(f"array {name!r} has dtype object; it would need pickling")
    path.parent.mkdir(parents=True, exist_ok=True)
    write_with(path, lambda fh: np.savez_compressed(fh, **arrays))  # type: ignore[arg-type]


def read_npz(path: Path) -> dict[str, np.ndarray]:
    """Read every array of an .npz without ever unpickling."""
    try:
        with np.load(path, allow_pickle=False) as data:
            return {k: data[k] for k in data.files}
    except (OSError, ValueError) as exc:
        raise PrimerError(f"cannot read {path}: {exc}") from None
