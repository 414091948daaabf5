"""A workspace is one folder: SQLite metadata plus array files beside it.

All metadata writes go through `transaction()` so that a process killed at any
point leaves either the old or the new state, never a mix. The connection is
shared between threads (the TUI renders frames in workers), guarded by a lock.
"""

import hashlib
import json
import math
import os
import shutil
import sqlite3
import stat
import threading
import time
import uuid
import warnings
import zipfile
import zlib
from collections.abc import Callable, Collection, Iterable, Iterator
from contextlib import contextmanager, suppress
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import Any, TypeVar

import numpy as np

from core.common.errors import PrimerError
from core.common.fileio import (
    WORKSPACE_DB,
    check_regular,
    links_under,
    refusals,
    stale_temporaries,
    write_with,
)
from core.common.jsonl import stored_loads
from core.common.numbers import is_number
from core.common.text import path_text, quoted, shown
from core.envs.env import check_env_id
from core.store.schema import (
    APP_ID,
    MIGRATIONS,
    SCHEMA,
    SCHEMA_VERSION,
    TABLES,
    columns_at,
    tables_at,
)

T = TypeVar("T")

DB_NAME = WORKSPACE_DB


class Workspace:
    """An open workspace. Create with `Workspace.create`, open with `Workspace.open`."""

    def __init__(self, root: Path, conn: sqlite3.Connection) -> None:
        self.root = root
        self.swept: list[Path] = []
        """Temporary files of dead writers removed when this workspace was opened."""
        self.read_only = False
        """Opened without write permission: every read works, the first write says why it cannot."""
        self._conn = conn
        self._busy_wait_ms = 30_000  # as `_connect` sets it
        self._busy_at = -math.inf  # when a write was last refused as busy
        self._lock = threading.RLock()
        self._identity = _file_id(root / DB_NAME)
        """The database file this connection has open: one moved into its place since is another."""
        self._gone = False
        """Its file was replaced: its connection is closed, and every use says why."""
        meta = dict(conn.execute("SELECT key, value FROM meta").fetchall())
        self.env_id: str = meta.get("env_id", "")
        try:
            try:
                self.env_kwargs: dict[str, Any] = json.loads(meta.get("env_kwargs", "{}"))
            except (TypeError, ValueError, RecursionError):
                raise PrimerError("env settings are not JSON") from None
            check_env_id(self.env_id, self.env_kwargs)
        except PrimerError as exc:
            conn.close()
            raise PrimerError(f"{root / DB_NAME}: its stored environment is unusable: {exc}") from None

    # -- lifecycle -----------------------------------------------------------------

    @classmethod
    def create(cls, root: Path, env_id: str, env_kwargs: dict[str, Any] | None = None) -> "Workspace":
        root = Path(root)
        db = root / DB_NAME
        if db.exists() or db.is_symlink():
            if db.is_symlink():
                raise PrimerError(f"{db} is a symbolic link, not a workspace's database; pick another folder")
            try:  # what is there, in the words every command would use for it
                check_header(db)
                read_meta(db)
            except PrimerError as exc:
                raise PrimerError(
                    f"{str(exc).rstrip('.')}; nothing was made there: pick another folder"
                ) from None
            raise PrimerError(f"{root} is already a workspace (found {db}); use it, or pick another folder")
        if root.exists() and not root.is_dir():
            raise PrimerError(f"{root} is a file, not a workspace folder; pick another path")
        try:
            root.mkdir(parents=True, exist_ok=True)
            (root / "episodes").mkdir(exist_ok=True)
        except OSError as exc:  # a file where a parent folder should be, no permission, ...
            raise PrimerError(f"cannot make the workspace folder {root}: {exc.strerror or exc}") from exc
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
    def open(cls, root: Path, check_types: bool = True) -> "Workspace":
        """The workspace at `root`, checked before use. A cell of another type than its column's
        refuses it, naming the row (`check_types=False`: for `primer doctor`, which sets such
        rows aside)."""
        root = Path(root)
        db = root / DB_NAME
        if root.exists() and not root.is_dir():
            what = "the database of the workspace in its folder" if root.name == DB_NAME else "a file"
            raise PrimerError(f"{path_text(root)} is {what}; -w takes a workspace's folder")
        if db.is_symlink():
            # A workspace's files lie beside its database: through a link, its rows name another folder's.
            where = "open the workspace folder it belongs to instead" if db.exists() else "it leads nowhere"
            raise PrimerError(f"{db} is a symbolic link; {where}")
        check_sides(db)
        if not db.exists():
            at = path_text(root)
            if why := _no_folder_there(root):
                raise PrimerError(f"no workspace at {at}, and none can be made there: {why}")
            raise PrimerError(f"no workspace at {at}: create one with `primer init --env ENV_ID -w {at}`")
        check_header(db)
        meta, tables = read_meta(db)  # read-only: nothing is written to a file that is not Primer's
        writable = os.access(db, os.W_OK) and os.access(root, os.W_OK | os.X_OK)
        version = schema_version(meta.get("schema_version", ""))
        if version > SCHEMA_VERSION:
            raise PrimerError(
                f"{root} was written by a newer Primer (schema {version}, this one reads "
                f"up to {SCHEMA_VERSION}); upgrade Primer to open it"
            )
        if version < 1:
            said = meta.get("schema_version")
            what = "no schema version" if said is None else f"an unknown schema version {quoted(said, 40)}"
            fits = _reading(db, lambda conn: version_of_tables(conn, 1))
            fix = f"if nothing else was changed, {set_version(fits)}" if fits else RECOVER
            raise PrimerError(f"{db} has {what}; {fix}")
        if version < SCHEMA_VERSION and not writable:
            raise PrimerError(f"{db} needs upgrading (schema {version}), which needs write permission to it")
        # A table its version has that is missing is damage, said before anything is written to
        # the file (opening it for writing sets WAL mode in its header).
        missing = sorted(tables_at(version) - tables)
        if missing:
            raise PrimerError(f"{db} lacks the tables {', '.join(missing)}; {RECOVER}")
        # With no log beside it the file is the whole database: checked as it stands, before any
        # connection that would make `-wal` and `-shm` beside a damaged one, and only once.
        checked = not _logged(db) and _check_frozen(db)
        try:
            try:
                conn = _connect(db, writable)
            except sqlite3.OperationalError:
                if not (writable and _full(db) and _log_empty(db)):
                    raise
                # A full disk: SQLite cannot make its shared memory, even to read. With nothing in
                # its log the file alone is the whole database: read it as it is, write nothing.
                conn, writable = _connect_frozen(db), False
            damage = "" if checked else quick_check(conn)
            if damage:
                conn.close()
                raise PrimerError(f"{db} is damaged ({damage}); {RECOVER}")
            cells = mistyped_cells(conn, 2) if check_types else []
            if cells:
                conn.close()
                more = " (and more)" if len(cells) > 1 else ""
                raise PrimerError(f"{db}: {cells[0]}{more}; {mistyped_advice(cells[0])}")
        except sqlite3.DatabaseError as exc:
            raise PrimerError(explain(exc, db)) from None
        try:
            check_not_later(conn, db, version)  # before a step runs again over what it made
            _migrate(conn, version)
            check_columns(conn, db)
        except PrimerError:
            conn.close()
            raise
        swept = sweep_temporaries(root, _named_files(conn)) if writable else []
        ws = cls(root, conn)
        ws.swept = swept
        ws.read_only = not writable
        return ws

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

    def why_read_only(self) -> str:
        """Why this workspace was opened for reading alone, in words that say what to do."""
        db = self.root / DB_NAME
        if _full(db):  # opened for reading alone because the disk had no room
            return f"the disk holding {db} is full; free some space and run it again"
        return _read_only(db, "opened without write permission")

    @contextmanager
    def transaction(self) -> Iterator[sqlite3.Connection]:
        """An IMMEDIATE transaction: all of it commits, or none of it. A file system that
        refuses the write (read-only, full, busy) raises a `PrimerError` that says so."""
        db = self.root / DB_NAME
        self._check_same_file("nothing more is written")
        if self.read_only and not self._writable_again():
            raise PrimerError(self.why_read_only())
        with self._lock:
            # Just refused as busy: the next write asks once, without waiting again (keys
            # pressed meanwhile are refused at once, not each after a wait of its own).
            retry = time.monotonic() - self._busy_at < BUSY_AGAIN
            try:
                if retry:
                    self._conn.execute("PRAGMA busy_timeout = 0")
                try:
                    self._conn.execute("BEGIN IMMEDIATE")
                finally:
                    if retry:
                        self._conn.execute(f"PRAGMA busy_timeout = {self._busy_wait_ms}")
            except sqlite3.OperationalError as exc:
                if "locked" in str(exc) or "busy" in str(exc):
                    self._busy_at = time.monotonic()
                self._reconnect_if_read_only(exc)
                raise PrimerError(explain(exc, db)) from None
            self._busy_at = -math.inf
            try:
                yield self._conn
            except sqlite3.OperationalError as exc:
                self._rollback()
                raise PrimerError(explain(exc, db)) from None
            except BaseException:
                self._rollback()
                raise
            try:
                self._conn.execute("COMMIT")
            except sqlite3.OperationalError as exc:
                self._rollback()
                self._reconnect_if_read_only(exc)
                raise PrimerError(explain(exc, db)) from None

    def _writable_again(self) -> bool:
        """A workspace opened for reading alone whose file can be written now (permission given
        back, space freed): its connection is opened again for writing, and True."""
        db = self.root / DB_NAME
        if not (os.access(db, os.W_OK) and os.access(self.root, os.W_OK | os.X_OK)) or _full(db):
            return False
        with self._lock:
            try:
                conn = _connect(db, True)
            except sqlite3.Error:
                return False
            self._replace_connection(conn)
            self.read_only = False
        return True

    def _reconnect_if_read_only(self, exc: sqlite3.OperationalError) -> None:
        """SQLite opens a file it may not write for reading alone, and that connection stays so
        after the permission is back: a write refused as read-only opens it again, so the next
        write (after the permission is given back) is not refused too."""
        if "readonly" not in str(exc).replace("-", "").replace(" ", ""):
            return
        with suppress(sqlite3.Error):
            self._replace_connection(_connect(self.root / DB_NAME, True))

    def _replace_connection(self, conn: sqlite3.Connection) -> None:
        with self._lock:
            old, self._conn = self._conn, conn
            conn.execute(f"PRAGMA busy_timeout = {self._busy_wait_ms}")
            old.close()

    def _rollback(self) -> None:
        # SQLite may already have rolled back (a full disk ends the transaction itself).
        if self._conn.in_transaction:
            self._conn.execute("ROLLBACK")

    @contextmanager
    def removed_on_failure(self, relative: str) -> Iterator[None]:
        """A file written for rows that fail to be stored is removed (nothing would refer to it)."""
        try:
            yield
        except BaseException:
            self.path(relative).unlink(missing_ok=True)
            raise

    def query(self, sql: str, params: tuple[Any, ...] | dict[str, Any] = ()) -> list[sqlite3.Row]:
        self._check_same_file("what it holds now was not read")
        with self._lock:
            return self._conn.execute(sql, params).fetchall()

    def _check_same_file(self, what: str) -> None:
        """The database file is still the one this connection opened: another moved into its place
        (or its removal) leaves this one reading a file that is gone, beside the new one's log."""
        if self._gone or _file_id(self.root / DB_NAME) != self._identity:
            self._let_go()
            raise PrimerError(
                f"{self.root / DB_NAME} was replaced or removed by another program since it was opened"
                f" here, so {what} (what this program wrote before went to the old file); open the"
                " workspace again"
            )

    def _let_go(self) -> None:
        """Empty the write-ahead log into the old file and close: the log lies beside the new
        file under the name it reads its own log by, and would be applied to it when opened."""
        with self._lock:
            if self._gone:
                return
            self._gone = True
            with suppress(sqlite3.Error):
                self._conn.execute("PRAGMA wal_checkpoint(TRUNCATE)")
            with suppress(sqlite3.Error):
                self._conn.close()

    def wait_for_writers(self, seconds: float) -> None:
        """How long a write waits for another process's to end before it is refused as busy
        (30 s by default; an app waits less, its keys and signals being handled meanwhile)."""
        with self._lock:
            self._busy_wait_ms = int(seconds * 1000)
            self._conn.execute(f"PRAGMA busy_timeout = {self._busy_wait_ms}")

    def mistyped(self, limit: int = 1000) -> "list[Mistyped]":
        """Cells of another type than their column's (`mistyped_cells`)."""
        with self._lock:
            return mistyped_cells(self._conn, limit)

    def mistyped_rows(self) -> int:
        """How many rows hold such a cell (`mistyped_row_count`)."""
        with self._lock:
            return mistyped_row_count(self._conn)

    def path(self, relative: str) -> Path:
        """`relative`, a path a row stores, inside this workspace; refused (as damage) if it
        could lead out of it, so nothing outside is ever read, written or removed through
        a workspace's rows (`outside_reason`)."""
        why = self.outside_reason(relative)
        if why:
            # A row's path, or one about to be written (an episode's new file in a linked folder).
            raise PrimerError(f"{self.root}: the path {relative[:200]!r} {why}; run `primer doctor`")
        return self.root / relative

    def folder(self, relative: str) -> Path:
        """A stored folder (a model's, a job's) to read files from: `path`, and no symbolic link
        inside it either, so no file in it is read through a link to somewhere else."""
        path = self.path(relative)
        links = links_under(path) if path.is_dir() else []
        if links:
            raise PrimerError(
                f"{shown(str(links[0]))} is a symbolic link, which Primer does not follow inside a"
                " workspace; run `primer doctor`"
            )
        return path

    def set_aside(self, path: Path) -> str | None:
        """Move `path` (a file or folder in this workspace) under `ORPHANS`, keeping its place
        (a name taken gets a number); its new relative path, or None, and nothing moved, where a
        link lies on the way there (it could lead anywhere); '' if it is gone meanwhile (another
        command set it aside first)."""
        rel = path.relative_to(self.root)
        if self.outside_reason(str(PurePosixPath(ORPHANS) / rel.parent)):
            return None
        dest = self.root / ORPHANS / rel
        n = 1
        while dest.exists() or dest.is_symlink():
            dest = self.root / ORPHANS / rel.with_name(f"{rel.stem}.{n}{rel.suffix}")
            n += 1
        dest.parent.mkdir(parents=True, exist_ok=True)
        try:
            os.replace(path, dest)
        except FileNotFoundError:
            return ""
        SET_ASIDE.append((str(rel), str(dest.relative_to(self.root))))
        return str(dest.relative_to(self.root))

    @contextmanager
    def staged_folder(self) -> Iterator["Staged"]:
        """A new empty folder to write a model into, placed at its own path by `Staged.place`
        inside the transaction that stores its row; removed if anything fails before that
        commits, so a model's folder is never seen half-written nor without its row."""
        staged = Staged(self, self.path(STAGING) / uuid.uuid4().hex)
        staged.path.mkdir(parents=True)
        try:
            yield staged
        except BaseException:
            shutil.rmtree(staged.path, ignore_errors=True)
            raise

    def outside_reason(self, relative: str) -> str:
        """Why `relative` could lead out of the workspace ('' if it cannot): it is absolute,
        climbs with `..`, or passes through a symbolic link (a linked subfolder may be shared
        with another workspace, whose files would then look like this one's orphans)."""
        if not isinstance(relative, str) or "\0" in relative:
            return "is not a path"
        parts = PurePosixPath(relative).parts
        if relative.startswith("/") or ".." in parts:
            return "leads outside the workspace"
        at = self.root
        for part in parts:
            at = at / part
            if at.is_symlink():
                return (
                    f"passes through a symbolic link ({at}), which Primer does not follow inside a workspace"
                )
        return ""


class Staged:
    """A model's folder being written (see `Workspace.staged_folder`)."""

    def __init__(self, ws: Workspace, path: Path) -> None:
        self.ws, self.path = ws, path

    def place(self, relative: str) -> None:
        """Move the folder to `relative`, inside the write transaction that stores the row
        naming it. A folder already there belongs to no row (one written by an older Primer
        that died before its row, or a row deleted outside Primer): it is set aside under
        `ORPHANS`, never written into, so no stale file of it mixes with the model."""
        why = self.ws.outside_reason(relative)
        if why:  # not a stored path yet: the folder this model was to be written to
            raise PrimerError(
                f"{self.ws.root / relative} {why}; a model is written only inside its workspace's own"
                " folders, never through a link"
            )
        target = self.ws.path(relative)
        if (target.exists() or target.is_symlink()) and self.ws.set_aside(target) is None:
            raise PrimerError(
                f"{target} holds files no row refers to, and {self.ws.root / ORPHANS} holds a"
                " symbolic link, so they cannot be set aside; run `primer doctor`"
            )
        target.parent.mkdir(parents=True, exist_ok=True)
        os.replace(self.path, target)
        self.path = target


STAGING = "models/staging"
"""Where models are written before their rows are stored (see `Workspace.staged_folder`)."""

SET_ASIDE: list[tuple[str, str]] = []
"""What this process moved under `ORPHANS` (from, to), for the command to say."""

ORPHANS = "orphans"
"""Where files no row refers to are moved: never deleted, as a row changed outside Primer may
name its own file wrongly, and that file may be its data's only copy."""


def _no_folder_there(root: Path) -> str:
    """Why no workspace folder can be made at `root` ('' when one can): a link on the way that
    leads nowhere or in a loop, or a file where a folder would have to be."""
    try:
        for path in (root, *root.parents):
            if path.is_symlink() and not path.exists():
                return f"{path_text(path)} is a symbolic link that leads nowhere (or in a loop)"
            if path.exists():
                return "" if path.is_dir() else f"{path_text(path)} is a file, not a folder"
    except OSError:  # not allowed to look: `init` says what it meets
        pass
    return ""


def stored_json(text: Any, where: str, kind: type = dict) -> Any:
    """A row's JSON column as a `kind` (dict or list), or a `PrimerError` naming `where`: rows
    can be changed outside Primer, and a column that is not what Primer wrote is damage."""
    try:
        value = stored_loads(text)
    except (TypeError, ValueError, RecursionError) as exc:
        raise PrimerError(
            f"{where} in primer.sqlite is not JSON ({str(exc)[:80]}); run `primer doctor`"
        ) from None
    if not isinstance(value, kind):
        raise PrimerError(f"{where} in primer.sqlite is not a JSON {kind.__name__}; run `primer doctor`")
    return value


def stored_folder(path: Any, own: str, where: str) -> str:
    """A model row's folder, which is always `own` (named by its kind, name and version): a row
    pointing anywhere else, even at another model's files, was changed outside Primer."""
    if path != own:
        raise PrimerError(
            f"{where}: its folder in primer.sqlite is {quoted(str(path), 80)}, not its own {own!r};"
            " run `primer doctor`"
        )
    return own


def typed_row(row: Any, read: Callable[[Any], T], what: str | Callable[[], str]) -> T:
    """`read(row)`; a cell of another type than Primer writes there (text in a number's column,
    written outside Primer) is said as damage of that row, `what` (or what it gives: named only
    when needed), not as Python's error."""
    try:
        return read(row)
    except (TypeError, ValueError, OverflowError):
        what = what if isinstance(what, str) else what()
        raise PrimerError(
            f"{what}: a cell of its row in primer.sqlite is not what Primer wrote; remove the row"
            " or restore the workspace from a backup (`primer doctor` names it)"
        ) from None


BUSY_AGAIN = 5.0
"""Seconds after a write refused as busy in which the next one does not wait again."""
MAX_TIME = 1e11
"""The latest time a row may hold, in seconds since 1970 (the year 5138): one later, or before
1970, was written outside Primer."""


def stored_time(value: Any, where: str) -> float:
    """A row's time (seconds since 1970), or a `PrimerError` naming `where`: a time of -1e308
    would show a duration of 309 digits."""
    if not is_number(value) or not 0 <= value <= MAX_TIME:
        raise PrimerError(
            f"{where} in primer.sqlite is not a time from 1970 to {MAX_TIME:g} s after it"
            f" ({shown(str(value), 30)});"
            " the row was changed outside Primer: run `primer doctor`"
        )
    return float(value)


def checked_rows(rows: Iterable[Any], read: Callable[[Any], T], problems: list[str] | None) -> list[T]:
    """`read` of each row. A damaged row (`read` raises `PrimerError`) is an error, or with
    `problems` it is left out and what is wrong with it appended there: a screen showing a
    table shows every other row, and `primer doctor` names each damaged one."""
    out = []
    for r in rows:
        try:
            out.append(read(r))
        except PrimerError as exc:
            if problems is None:
                raise
            problems.append(str(exc))
    return out


COUNTS = ("n_train", "n_holdout", "positives", "negatives")
"""Metrics that count something: shown and compared as whole numbers."""
RATES = ("accuracy", "precision", "recall", "brier", "ece")
"""Metrics that are shares or mean squared probabilities: from 0 to 1."""


def stored_metrics(text: Any, where: str, required: tuple[str, ...]) -> dict[str, float]:
    """A row's metrics column: a JSON object of numbers holding every key in `required`, its
    counts whole and not negative (what Primer writes), or a `PrimerError` naming `where`."""
    metrics: dict[str, float] = stored_json(text, f"{where}: its metrics")
    for key, value in metrics.items():
        number = is_number(value)
        whole = number and key in COUNTS and math.isfinite(value) and value >= 0 and value == int(value)
        rate = number and key in RATES and (math.isnan(value) or 0 <= value <= 1)  # NaN: none held out
        if not number or (key in COUNTS and not whole) or (key in RATES and not rate):
            kind = "a count" if key in COUNTS else "a rate from 0 to 1" if key in RATES else "a number"
            raise PrimerError(
                f"{where}: its metric {quoted(key, 40)} in primer.sqlite is not {kind}; run `primer doctor`"
            )
    for key in required:
        if key not in metrics:
            raise PrimerError(f"{where}: its metrics in primer.sqlite lack {key!r}; run `primer doctor`")
    return metrics


@dataclass(frozen=True)
class Mistyped:
    """A cell holding another type than its column's: SQLite stores any value in any column,
    so a row changed outside Primer can hold text where a number belongs."""

    table: str
    rowid: int
    column: str
    holds: str  # SQLite's typeof()
    declared: str

    def __str__(self) -> str:
        return (
            f"row {self.rowid} of {self.table} holds {self.holds} in {self.column}, where Primer"
            f" writes {self.declared.lower()} (changed outside Primer)"
        )


def mistyped_advice(cell: Mistyped) -> str:
    if cell.table == "meta":
        return "set that value back to text with sqlite3, or restore primer.sqlite from a backup"
    return (
        "`primer doctor` lists every such row and how each is mended: `primer doctor --repair`"
        f" sets aside in {ORPHANS}/ (a file of JSON lines) those no other row refers to, and"
        " puts a job's progress and a goal's optional settings back"
    )


def _type_tests(conn: sqlite3.Connection, table: str) -> list[tuple[str, str, str]]:
    """(column, declared type, SQL true where a cell is not of that type) of each typed column;
    NULL passes only where the column allows it."""
    allowed = {"INTEGER": ("integer",), "REAL": ("real", "integer"), "TEXT": ("text",), "BLOB": ("blob",)}
    tests = []
    for col in conn.execute(f"PRAGMA table_info({table})").fetchall():
        name, declared, notnull = str(col[1]), str(col[2]).upper(), bool(col[3])
        if kinds := allowed.get(declared):
            ok = ", ".join(f"'{k}'" for k in (*kinds, *(() if notnull else ("null",))))
            tests.append((name, declared, f'typeof("{name}") NOT IN ({ok})'))
    return tests


def mistyped_cells(conn: sqlite3.Connection, limit: int = 1000) -> list[Mistyped]:
    """Up to `limit` cells whose value has another type than the column's declared one: one
    scan of each table, like the quick check every open runs."""
    found: list[Mistyped] = []
    for table in TABLES:
        for name, declared, test in _type_tests(conn, table):
            if len(found) >= limit:
                break
            rows = conn.execute(
                f'SELECT rowid, typeof("{name}") FROM {table} WHERE {test} ORDER BY rowid LIMIT ?',
                (limit - len(found),),
            ).fetchall()
            found.extend(Mistyped(table, int(r[0]), name, str(r[1]), declared) for r in rows)
    return sorted(found, key=lambda c: (TABLES.index(c.table), c.rowid))[:limit]


def mistyped_row_count(conn: sqlite3.Connection) -> int:
    """How many rows hold a cell of the wrong type (`mistyped_cells`), counted by SQLite."""
    total = 0
    for table in TABLES:
        if tests := _type_tests(conn, table):
            where = " OR ".join(t for _, _, t in tests)
            total += int(conn.execute(f"SELECT COUNT(*) FROM {table} WHERE {where}").fetchone()[0])
    return total


RECOVER = (
    "restore primer.sqlite from a backup, or salvage what is left with "
    "`sqlite3 primer.sqlite .recover | sqlite3 recovered.sqlite`; `primer doctor` checks a workspace"
)


def sweep_temporaries(root: Path, named: Collection[str] = ()) -> list[Path]:
    """Remove the temporary files of writers that died (kill -9 mid-write); returns them. A
    file a row names (`named`, relative paths) is never one, whatever its name looks like."""
    removed = []
    for path in stale_temporaries(root):
        if str(path.relative_to(root)) in named:
            continue
        try:
            path.unlink()
            removed.append(path)
        except OSError:
            pass  # a read-only workspace keeps them; `primer doctor` reports them
    return removed


def _named_files(conn: sqlite3.Connection) -> set[str]:
    """Every file a row names (episodes' and segments' files)."""
    rows = conn.execute("SELECT path FROM episodes UNION SELECT path FROM segments").fetchall()
    return {str(r[0]) for r in rows}


def check_header(db: Path) -> None:
    """Refuse, before SQLite touches it, an empty file (SQLite would silently turn it into a
    new, empty database). Only `stat`: opening and closing the file here would drop the
    POSIX locks of any connection this process has to it, and let writers corrupt it.
    A file that is not SQLite at all SQLite refuses itself, before writing anything."""
    try:
        st = db.stat()
    except OSError as exc:
        raise PrimerError(f"cannot read {db}: {exc.strerror or exc}") from None
    if not stat.S_ISREG(st.st_mode):  # SQLite would call a folder an I/O error, a FIFO empty
        kind = "a folder" if stat.S_ISDIR(st.st_mode) else "not a regular file"
        raise PrimerError(
            f"{db} is {kind}, where a workspace keeps its database file; move it away, then "
            "restore primer.sqlite from a backup"
        )
    size = st.st_size
    if size == 0:
        raise PrimerError(f"{db} is empty (0 bytes), not a workspace database; {RECOVER}")
    if st.st_nlink > 1:  # the same database in two folders: each would add rows naming its own files
        raise PrimerError(
            f"{db} is a hard link to a database file elsewhere too, so two folders would share one"
            " database; give this folder a copy of its own (`cp`), or open the other folder"
        )


def quick_check(conn: sqlite3.Connection) -> str:
    """'' if SQLite's quick check finds the database sound, else its first complaint."""
    rows = [r[0] for r in conn.execute("PRAGMA quick_check(5)").fetchall()]
    return "" if rows == ["ok"] else "; ".join(str(r) for r in rows)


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


def _columns(conn: sqlite3.Connection, table: str) -> set[str]:
    return {str(r[1]) for r in conn.execute(f"PRAGMA table_info({table})")}


def _later_parts(conn: sqlite3.Connection, version: int) -> list[str]:
    """The tables and columns of Primer's schema that `conn` holds but a workspace at `version`
    would not have yet."""
    at, found = columns_at(version), []
    for table, columns in sorted(columns_at(SCHEMA_VERSION).items()):
        have = _columns(conn, table)
        if have and table not in at:
            found.append(table)
        elif have:
            found += [f"{table}.{c}" for c in sorted((have & columns) - at[table])]
    return found


def check_not_later(conn: sqlite3.Connection, db: Path, version: int) -> None:
    """A version lower than what the tables already hold is refused before any step runs: a step
    run again over what it made rewrites rows (step 5 fills the goals' settings from their
    models) or fails halfway. Said with the version the tables are at, where one fits."""
    if version >= SCHEMA_VERSION:
        return  # nothing is later than the newest: every open skips the tables' read
    found = _later_parts(conn, version)
    if not found:
        return
    fits = version_of_tables(conn, version + 1)
    more = f" (and {len(found) - 4} more)" if len(found) > 4 else ""
    fix = (
        f"if nothing else was changed, {set_version(fits)}" if fits else "restore primer.sqlite from a backup"
    )
    raise PrimerError(
        f"{db}: its schema version reads {version}, but it holds {', '.join(found[:4])}{more} of a"
        f" later one (the version or the tables were changed outside Primer); nothing was changed."
        f" {fix[0].upper()}{fix[1:]} (`primer doctor` checks a workspace)"
    )


def version_of_tables(conn: sqlite3.Connection, lowest: int) -> int | None:
    """The schema version from `lowest` up whose tables and columns `conn` holds exactly (of
    Primer's own), or None when none does."""
    return next(
        (
            v
            for v in range(max(lowest, 1), SCHEMA_VERSION + 1)
            if not _later_parts(conn, v)
            and all(columns <= _columns(conn, t) for t, columns in columns_at(v).items())
        ),
        None,
    )


def set_version(version: int) -> str:
    return f"set it with sqlite3: UPDATE meta SET value = '{version}' WHERE key = 'schema_version'"


def _reading(db: Path, read: Callable[[sqlite3.Connection], T]) -> T | None:
    """What `read` finds through a read-only connection to `db`, or None if it cannot be read."""
    try:
        conn = read_connection(db)
    except sqlite3.Error:
        return None
    try:
        return read(conn)
    except sqlite3.Error:
        return None
    finally:
        conn.close()


def check_columns(conn: sqlite3.Connection, db: Path) -> None:
    """Every column the schema's version has is there: a row read without one would fail deep
    in a command (a column dropped by hand, with the version left as it was)."""
    missing = [
        f"{table}.{column}"
        for table, columns in sorted(columns_at(SCHEMA_VERSION).items())
        for column in sorted(columns - _columns(conn, table))
    ]
    if missing:
        more = f" (and {len(missing) - 4} more)" if len(missing) > 4 else ""
        raise PrimerError(
            f"{db} lacks the columns {', '.join(missing[:4])}{more} of its schema version"
            f" ({SCHEMA_VERSION}), removed outside Primer: restore primer.sqlite from a backup, or"
            " add them back with sqlite3 as Primer's schema makes them (`primer doctor` checks a workspace)"
        )


def schema_version(text: str) -> int:
    """The schema version `text` spells as Primer writes it (plain ASCII digits, no sign, space or
    leading zero), or 0: `int()` would also take ' 8', '+8' and other scripts' digits."""
    if text.isascii() and text.isdigit() and (text == "0" or not text.startswith("0")) and len(text) < 10:
        return int(text)
    return 0


def read_meta(db: Path) -> tuple[dict[str, str], set[str]]:
    """The meta table and the table names of `db`, read through a read-only connection, or a
    `PrimerError` saying what the file is instead: opening it for writing first would already
    change another program's database (SQLite sets WAL mode in its header)."""
    if foreign_database(db):
        raise PrimerError(f"{db} is an SQLite file but not a Primer workspace")
    try:
        conn = read_connection(db)
        try:
            kind = conn.execute("SELECT type FROM sqlite_master WHERE name = 'meta'").fetchone()
            if kind is None or kind[0] != "table":  # a view named meta could run anything
                raise PrimerError(f"{db} is an SQLite file but not a Primer workspace")
            rows = conn.execute("SELECT key, value FROM meta").fetchall()
            if dict(rows).get("app") == APP_ID:
                _refuse_planted_sql(conn, db)
            tables = {str(r[0]) for r in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        finally:
            conn.close()
    except sqlite3.DatabaseError as exc:
        if "no such table" in str(exc) or "no such column" in str(exc):
            raise PrimerError(f"{db} is an SQLite file but not a Primer workspace") from None
        raise PrimerError(explain(exc, db)) from None
    meta = {str(k): str(v) for k, v in rows}
    if meta.get("app") != APP_ID:
        raise PrimerError(f"{db} is an SQLite file but not a Primer workspace")
    return meta, tables


def _check_frozen(db: Path) -> bool:
    """Whether `db`, read as it stands (no log beside it), was found sound; damaged, the refusal,
    with no file made beside it. False: another process opened it meanwhile, so the check is the
    ordinary connection's."""
    refusal = ""
    try:
        frozen = _connect_frozen(db)
        try:
            if damage := quick_check(frozen):
                refusal = f"{db} is damaged ({damage}); {RECOVER}"
        finally:
            frozen.close()
    except sqlite3.DatabaseError as exc:
        refusal = explain(exc, db)
    # Another process that opened it meanwhile may have been writing under the read: then the
    # ordinary connection, which sees its log, decides.
    if not refusal:
        return True
    if not _logged(db):
        raise PrimerError(refusal)
    return False


def _logged(db: Path) -> bool:
    """Whether SQLite's log or shared memory lies beside `db` (else the file is the whole database)."""
    return db.with_name(DB_NAME + "-wal").exists() or db.with_name(DB_NAME + "-shm").exists()


def read_connection(db: Path) -> sqlite3.Connection:
    """A read-only connection that makes no file beside `db` where none is needed: with no log
    beside it the file is the whole database, read as it stands (a WAL database would get
    `-wal` and `-shm` otherwise, left behind by a refusal); with a log, SQLite's own reader."""
    if not _logged(db):
        conn = _connect_frozen(db)
        try:
            conn.execute("SELECT 1 FROM sqlite_master LIMIT 1").fetchall()
            return conn
        except sqlite3.DatabaseError:
            conn.close()
            if not _logged(db):  # still the whole database: damaged, said with no file made beside it
                raise
            # written meanwhile by a process that opened it: the ordinary reader sees its log
    return connect_read_only(db)


def foreign_database(db: Path) -> bool:
    """Whether `db` is plainly another program's SQLite file, seen without a file made beside it:
    even a read-only connection to a WAL database makes `-shm` (and `-wal`) there. The file is
    read as it stands (immutable). With no log beside it, that is the whole database. With a
    log, only a file that holds tables but no Primer `meta` is plainly foreign (Primer's first
    transaction makes all its tables, so a checkpoint that brought any brought `meta`); one
    without tables may be a new workspace whose log was never copied in, and anything unclear
    (an unreadable file) is left to the ordinary read-only open."""
    try:
        if not stat.S_ISREG(os.stat(db).st_mode):  # a FIFO would block the open: `check_header` says
            return False
    except OSError:
        return False
    logged = _logged(db)
    try:
        conn = _connect_frozen(db)
        try:
            tables = {str(r[0]) for r in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
            if "meta" not in tables:
                return bool(tables) or not logged
            app = conn.execute("SELECT value FROM meta WHERE key = 'app'").fetchone()
        finally:
            conn.close()
    except sqlite3.DatabaseError:
        return False
    return app is None or app[0] != APP_ID


def _refuse_planted_sql(conn: sqlite3.Connection, db: Path) -> None:
    """Primer makes no view and no trigger: either runs SQL of its own on reads or writes (a
    recursive one never ends), so one is refused before any statement could run it."""
    planted = conn.execute(
        "SELECT type, name FROM sqlite_master WHERE type IN ('view', 'trigger') LIMIT 1"
    ).fetchone()
    if planted:
        name = shown(str(planted[1]), 60)
        raise PrimerError(
            f"{db} holds a {planted[0]} ({name!r}) Primer never makes; it was changed outside Primer"
            f" and is not run: {RECOVER}"
        )


def explain(exc: sqlite3.DatabaseError, db: Path) -> str:
    """What an SQLite error means for the person: a file that is not a database, a damaged
    one, or a file system that refuses (permissions, a full disk, a lock), which is theirs to
    fix and leaves what is stored intact."""
    name = getattr(exc, "sqlite_errorname", "") or ""
    text = str(exc)
    full = name.startswith(("SQLITE_IOERR", "SQLITE_READONLY")) and _full(db)
    if name == "SQLITE_FULL" or "disk is full" in text or full:
        return (
            f"the disk holding {db} is full ({text}); free some space and run it again (what is stored stays)"
        )
    if name.startswith("SQLITE_READONLY") or "readonly" in text:
        return _read_only(db, text)
    if name.startswith("SQLITE_IOERR"):
        return f"the file system failed reading or writing {db} ({text}); check the disk (`df`, `dmesg`)"
    if name.startswith(("SQLITE_BUSY", "SQLITE_LOCKED")) or "locked" in text:
        return f"{db} is busy ({text}): another Primer process holds it; wait for it, or end it"
    if name.startswith("SQLITE_CANTOPEN"):
        return f"cannot open {db} ({text}): check that it and its folder exist and can be read"
    if name == "SQLITE_NOTADB":
        return f"{db} is not a Primer workspace database, nor SQLite at all ({text}); {RECOVER}"
    return f"{db} is damaged ({text}); {RECOVER}"


def _full(db: Path) -> bool:
    """Whether the disk holding `db` has no room left: SQLite's shared memory then fails to grow,
    which it reports as an I/O error even for a read."""
    try:
        return shutil.disk_usage(db.parent).free < 2**20
    except OSError:
        return False


def _read_only(db: Path, why: str) -> str:
    return (
        f"{db} cannot be written ({why}): it or its folder is read-only; reading still works, "
        "changes need write permission"
    )


def check_sides(db: Path) -> None:
    """SQLite's own files beside the database (its log, shared memory and rollback journal) are
    plain files of its own: never links, FIFOs (SQLite would block opening one) or folders."""
    for side in (db.with_name(DB_NAME + x) for x in ("-wal", "-shm", "-journal")):
        if side.is_symlink():
            raise PrimerError(f"{side} is a symbolic link; remove it (SQLite keeps its own file there)")
        if side.exists() and not side.is_file():  # a FIFO or a folder: SQLite would call it a disk error
            raise PrimerError(f"{side} is not a regular file; remove it (SQLite keeps its own file there)")
        if side.exists() and side.stat().st_nlink > 1:  # SQLite would write to the other file too
            raise PrimerError(
                f"{side} is a hard link to a file elsewhere too; remove it (SQLite keeps its own there)"
            )


def connect_read_only(db: Path, **kwargs: Any) -> sqlite3.Connection:
    """A connection that cannot write `db`. A WAL database whose `-shm` file is gone (SQLite
    removes it on the last close) opens read-only only if the file may be created beside it;
    on a read-only folder it is opened as immutable, which nothing can then change anyway."""
    uri = f"{db.resolve().as_uri()}?mode=ro"
    conn: sqlite3.Connection = sqlite3.connect(uri, uri=True, timeout=30.0, **kwargs)
    try:
        conn.execute("SELECT 1 FROM sqlite_master LIMIT 1").fetchall()
        return conn
    except sqlite3.OperationalError as exc:
        conn.close()
        # A full disk fails the same way (no room for `-shm`); with nothing in the log the file
        # alone is the whole database.
        stuck = "unable to open" in str(exc) and not os.access(db.parent, os.W_OK)
        if not (stuck or (_full(db) and _log_empty(db))):
            raise
    frozen: sqlite3.Connection = sqlite3.connect(f"{uri}&immutable=1", uri=True, timeout=30.0, **kwargs)
    return frozen


def _log_empty(db: Path) -> bool:
    wal = db.with_name(DB_NAME + "-wal")
    try:
        return not wal.exists() or wal.stat().st_size == 0
    except OSError:
        return False


def _connect_frozen(db: Path) -> sqlite3.Connection:
    uri = f"{db.resolve().as_uri()}?mode=ro&immutable=1"
    conn = sqlite3.connect(uri, uri=True, isolation_level=None, check_same_thread=False, timeout=30.0)
    conn.row_factory, conn.text_factory = sqlite3.Row, stored_text
    conn.execute("PRAGMA foreign_keys=ON")
    return conn


def stored_text(raw: bytes) -> str:
    """A text cell as Python reads it: bytes that are not UTF-8 (written outside Primer) are
    shown as U+FFFD, instead of SQLite's decoding error hiding every row of the table."""
    return raw.decode("utf-8", errors="replace")


def _file_id(path: Path) -> tuple[int, int] | None:
    """The device and inode of `path` (None: nothing there)."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    return (st.st_dev, st.st_ino)


def _connect(path: Path, writable: bool = True) -> sqlite3.Connection:
    if writable:
        conn = sqlite3.connect(path, isolation_level=None, check_same_thread=False, timeout=30.0)
    else:
        conn = connect_read_only(path, isolation_level=None, check_same_thread=False)
    conn.row_factory, conn.text_factory = sqlite3.Row, stored_text
    if writable:
        conn.execute("PRAGMA journal_mode=WAL")
    conn.execute("PRAGMA synchronous=NORMAL")
    conn.execute("PRAGMA foreign_keys=ON")
    return conn


CHECKSUM = "_sha256"


def arrays_digest(arrays: dict[str, np.ndarray]) -> str:
    """A checksum of arrays' names, types, shapes and contents (not of their compressed bytes)."""
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}\0{a.dtype.str}\0{a.shape}\0".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def write_npz_atomic(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """Write a compressed .npz, with a checksum of its arrays inside, under a temporary name,
    fsync, then rename into place."""
    for name, arr in arrays.items():
        if arr.dtype == object:
            raise ValueError(f"array {name!r} has dtype object; it would need pickling")
    stored = {**arrays, CHECKSUM: np.asarray(arrays_digest(arrays))}
    with refusals(path.parent):
        path.parent.mkdir(parents=True, exist_ok=True)
    write_with(path, lambda fh: np.savez_compressed(fh, **stored))  # type: ignore[arg-type]


MAX_NPZ_BYTES = 256 * 2**20
"""The most array data Primer reads from one .npz: 200 times its longest episodes (100k steps
of 300 numbers), and far less than memory, so a small file that inflates to gigabytes is
refused before it is decompressed."""


def _check_declared(data: Any) -> None:
    """Refuse an open .npz whose arrays' headers alone declare more than `MAX_NPZ_BYTES` (numpy
    then reads no more than they declare from the compressed stream)."""
    total = 0
    for name in data.zip.namelist():
        with data.zip.open(name) as member, warnings.catch_warnings():
            warnings.simplefilter("ignore")  # numpy's advice on a header it finds odd: refused below
            version = np.lib.format.read_magic(member)
            if version == (1, 0):
                shape, _, dtype = np.lib.format.read_array_header_1_0(member)
            elif version == (2, 0):
                shape, _, dtype = np.lib.format.read_array_header_2_0(member)
            else:
                raise ValueError(f"array {name} has an unknown format version {version}")
        if any(int(n) < 0 for n in shape):
            raise ValueError(f"array {name} declares a negative length (shape {shape})")
        if any(int(n) > MAX_NPZ_BYTES for n in shape):  # beside a 0 its total is 0, yet numpy overflows
            raise ValueError(f"array {name} declares a length out of range (shape {str(shape)[:80]})")
        count = 1
        for n in shape:
            count *= int(n)
        total += count * dtype.itemsize
        if total > MAX_NPZ_BYTES:
            raise ValueError(
                f"it declares more than the {MAX_NPZ_BYTES // 2**20} MiB of arrays Primer reads "
                f"from one file (array {name}: shape {shape})"
            )


ZIP_MAGIC = (b"PK\x03\x04", b"PK\x05\x06")
"""An .npz is a zip archive: its first four bytes say so (an empty one starts with the second)."""


def read_npz(
    path: Path, advice: str = "run `primer doctor`", max_members: int | None = None
) -> dict[str, np.ndarray]:
    """Read every array of an .npz without ever unpickling and within `MAX_NPZ_BYTES`; its
    checksum, if it has one (files of older versions do not), must match. `advice` ends
    every refusal: what to do about a workspace file differs from a file a person gave. With
    `max_members`, a file of more arrays is refused before any is read (each costs a read)."""
    try:
        check_regular(path)
        with open(path, "rb") as fh:
            head = fh.read(4)
        if head not in ZIP_MAGIC:
            raise ValueError(f"it is not an .npz archive (those start with 'PK', this with {head!r})")
        with np.load(path, allow_pickle=False) as data:
            if max_members is not None and len(data.files) > max_members:
                raise ValueError(f"it holds {len(data.files):,} arrays, where at most {max_members} belong")
            _check_declared(data)
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError, OverflowError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as exc:
        raise PrimerError(f"cannot read {path}: {_reason(exc)}; {advice}") from None
    except (NotImplementedError, RuntimeError) as exc:  # zipfile: an unknown compression, encryption
        raise PrimerError(
            f"cannot read {path}: {str(exc)[:120]} (not an archive numpy writes); {advice}"
        ) from None
    digest = arrays.pop(CHECKSUM, None)
    if digest is not None and str(digest) != arrays_digest(arrays):
        raise PrimerError(f"{path} is damaged (its checksum does not match); {advice}")
    return arrays


def _reason(exc: BaseException) -> str:
    """Why numpy could not read a file, without its advice to allow pickles (never taken here)."""
    text = str(exc) or type(exc).__name__
    if "max_header_size" in text:  # its advice names pickles too
        return "an array's header is larger than any plain array needs"
    if "allow_pickle" in text or "pickled" in text:
        return "it is not an .npz archive of plain arrays (numpy would need to unpickle it)"
    if "magic string" in text:  # numpy's words for a member that is no .npy array
        return "one of its members is not an array (.npy) numpy writes"
    return text
