"""`primer doctor`: check a whole workspace, and repair what can be repaired safely.

It checks the database in full (`PRAGMA integrity_check`, not the quick check
every open does), then every file a row refers to: that it exists, reads,
matches its checksum and, for episodes, its row and a replay from its seed under the
workspace's env settings (`Replays`). Files no row refers to
(orphans, from a write that failed before its row was stored) and temporary
files of dead writers are leftovers. With `repair` it removes the temporary files
and moves the orphans to `orphans/` (never deleting one: a row changed outside Primer may
name its own file wrongly), once old enough that no live command can still be writing
them, and converts
primitives stored as SB3 zips by an older Primer into the pickle-free form.
Damaged files and a damaged database are reported with what to do; they are
never "repaired" by guessing.
"""

import contextlib
import errno
import json
import math
import os
import sqlite3
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from core.common.errors import PrimerError
from core.common.fileio import (
    TMP_SUFFIX,
    check_regular,
    links_under,
    odd_under,
    shared_under,
    stale_temporaries,
)
from core.common.text import path_text, quoted, shown
from core.envs.env import usable_env
from core.jobs.record import stored_object
from core.jobs.registry import kind_of
from core.jobs.settings import stored_settings
from core.store.comparisons import load_segment, replay_problem
from core.store.episodes import KIT_CHANGED
from core.store.replay import replay_difference
from core.store.schema import BOOKKEEPING, TABLES
from core.store.workspace import (
    CHECKSUM,
    DB_NAME,
    ORPHANS,
    RECOVER,
    STAGING,
    Mistyped,
    Workspace,
    check_header,
    check_sides,
    explain,
    foreign_database,
    mistyped_advice,
    read_connection,
)

EPISODE_TODO = (
    "; its actions are kept only in this file, so nothing can rebuild it: put the file back from a"
    " backup (an `export-episode` copy of it will do)"
)
ORPHAN_AGE = 600.0
"""Seconds an unreferenced file must be old before it counts as an orphan (a live command
writes its file just before the row that refers to it)."""


@dataclass
class Finding:
    kind: str  # "database", "damaged", "missing", "outside", "orphan", "leftover", "legacy", or "note"
    path: str
    problem: str
    repaired: bool = False

    def __post_init__(self) -> None:
        # Readers' messages send the person here; here that advice is already taken.
        for advice in (
            "; run `primer doctor`",
            ": run `primer doctor`",
            "; `primer doctor` checks a workspace",
            " (`primer doctor` names it)",
        ):
            self.problem = self.problem.replace(advice, "")

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class Report:
    workspace: str
    checked: int
    findings: list[Finding]

    @property
    def problems(self) -> list[Finding]:
        """What is still wrong after any repair."""
        return [f for f in self.findings if not f.repaired and f.kind != "note"]

    def to_json(self) -> dict[str, Any]:
        return {
            "workspace": self.workspace,
            "checked": self.checked,
            "ok": not self.problems,
            "findings": [f.to_json() for f in self.findings],
        }


def doctor(root: Path, repair: bool = False) -> Report:
    root = Path(root)
    db = root / DB_NAME
    if not db.exists():  # why there is none, as every command says it (a file, a link to nowhere)
        Workspace.open(root).close()
        raise PrimerError(f"no workspace at {path_text(root)}")
    report = Report(str(root), 0, [])
    try:
        check_sides(db)
    except PrimerError as exc:  # a link or FIFO where SQLite keeps its files: said, nothing opened
        report.findings.append(Finding("outside", DB_NAME, str(exc)))
        return report
    try:  # an empty file is said as empty, before SQLite would take it for a database
        check_header(db)
        foreign = foreign_database(db)
    except PrimerError as exc:
        foreign, broken = False, str(exc)
    else:
        broken = f"{db} is an SQLite file but not a Primer workspace" if foreign else _database(db)
    if broken:
        report.findings.append(Finding("database", DB_NAME, broken))
        return report
    try:
        ws = Workspace.open(root, check_types=False)
    except PrimerError as exc:
        report.findings.append(Finding("database", DB_NAME, str(exc)))
        return report
    with ws:
        if repair and ws.read_only:
            ws.close()
            raise PrimerError(f"{ws.why_read_only()} (`primer doctor` without --repair checks it)")
        if not _mistyped(ws, report, repair):
            return report  # every other check reads those rows
        for path in ws.swept:
            rel = str(path.relative_to(root))
            report.findings.append(Finding("leftover", rel, "temporary file of a dead writer", repaired=True))
        try:
            usable_env(ws.env_id, ws.env_kwargs).close()
        except PrimerError as exc:
            report.findings.append(Finding("damaged", DB_NAME, f"the stored environment: {exc}"))
        _dangling(ws, report, repair)
        from core.learn.evaluation import FOLDER as EVALUATIONS

        for rel in (*FOLDERS, EVALUATIONS):
            _not_a_folder(ws, rel, report, repair)
        referenced = _referenced_files(ws, report)
        for rel in ("models", "jobs"):  # a link no row names, planted beside the models and jobs
            if not ws.outside_reason(rel) and ws.path(rel).is_dir():
                for link in links_under(ws.path(rel)):
                    where = shown(str(link.relative_to(ws.root)), 200)
                    report.findings.append(Finding("outside", where, LINK_LEFT))
        _leftovers(ws, referenced, report, repair)
    # One row can be refused by two checks in the same words (a job's config by its listing and
    # by its settings): said once.
    unique: dict[tuple[str, str, str], Finding] = {}
    for f in report.findings:
        unique.setdefault((f.kind, f.path, f.problem), f)
    report.findings = list(unique.values())
    return report


def _database(db: Path) -> str:
    """'' if the database is sound, else what is wrong with it."""
    try:
        check_header(db)
        conn = read_connection(db)  # makes no file beside a database it may refuse
        try:
            rows = [str(r[0]) for r in conn.execute("PRAGMA integrity_check(20)").fetchall()]
        finally:
            conn.close()
    except PrimerError as exc:
        return str(exc)  # with its own advice
    except sqlite3.DatabaseError as exc:
        return explain(exc, db)  # with its own advice
    return "" if rows == ["ok"] else "integrity check: " + "; ".join(rows[:5]) + f"; {RECOVER}"


def _dangling(ws: Workspace, report: Report, repair: bool) -> None:
    """Rows that refer to a row no longer there (deleted outside Primer, which keeps foreign
    keys): a new row given the old id would inherit them. With `repair`, those the schema
    deletes with their parent (labels of a goal, comparisons of a segment) are copied to a file
    under `ORPHANS` and deleted, as deleting the parent would have; the rest are reported and
    left for a person to decide."""
    aside = RowsAside(ws) if repair else None
    found: dict[tuple[str, str, int], list[int]] = {}
    for r in ws.query("PRAGMA foreign_key_check"):
        table, rowid, parent, fkid = str(r[0]), r[1], str(r[2]), int(r[3])
        if table in TABLES and rowid is not None:
            found.setdefault((table, parent, fkid), []).append(int(rowid))
    for (table, parent, fkid), rowids in sorted(found.items()):
        keys = {int(k[0]): k for k in ws.query(f'PRAGMA foreign_key_list("{table}")')}
        column, on_delete = (str(keys[fkid][3]), str(keys[fkid][6])) if fkid in keys else ("?", "")
        rows = f"{len(rowids)} row{'s' if len(rowids) != 1 else ''} of {table}"
        f = Finding("damaged", DB_NAME, f"{rows} refer through {column} to {parent} that are gone")
        report.findings.append(f)
        if on_delete.upper() != "CASCADE":
            f.problem += "; left as they are (decide what they should refer to)"
        elif aside is not None:
            batch = [(table, rowid, Finding("damaged", DB_NAME, "")) for rowid in rowids]
            try:
                moved = aside.move(batch)
            except sqlite3.IntegrityError:  # other rows refer to these (a primitive to its discriminator)
                f.problem += "; not deleted: other rows refer to them (decide what those should refer to)"
                continue
            if not moved:
                f.problem += f"; not deleted: {aside.why}"
                continue
            f.problem += f"; copied to {aside.rel}, then deleted, as deleting what they refer to would have"
            f.repaired = True
        else:
            f.problem += (
                f"; `primer doctor --repair` deletes them (copied to {ORPHANS}/ first) unless other"
                " rows refer to them"
            )


MISTYPED_LISTED = 1000
"""Rows of the wrong type listed one by one; more are counted in one line."""
MAX_ROW_SET_ASIDE = 2**20
"""Bytes of one row `--repair` copies out: a bigger one (a 100 MB blob) is left for a person."""


def _mistyped(ws: Workspace, report: Report, repair: bool) -> bool:
    """Rows holding a cell of another type than Primer writes there (`mistyped_cells`); with
    `repair`, each is copied to a file of this run under `ORPHANS` and then deleted, unless
    other rows refer to it (deleting it would take them along), it is a `meta` row (the
    workspace's own settings) or too big to copy. A row others refer to whose wrong cells are
    all `BOOKKEEPING` is copied the same way and those cells put back to a new row's values.
    True if none is left."""
    left: set[tuple[str, int]] = set()  # rows said and not deleted
    listed = {True: 0, False: 0}  # rows said, by whether they are kept
    aside = RowsAside(ws) if repair else None
    referrers = _referrers(ws)
    while True:
        rows: dict[tuple[str, int], list[Mistyped]] = {}
        for cell in ws.mistyped(MISTYPED_LISTED + len(left)):
            if (cell.table, cell.rowid) not in left:
                rows.setdefault((cell.table, cell.rowid), []).append(cell)
        if not rows:
            break
        batch, resets = [], []
        for (table, rowid), of_row in rows.items():
            f = Finding("damaged", DB_NAME, "; ".join(str(c) for c in of_row))
            bookkeeping = all((c.table, c.column) in BOOKKEEPING for c in of_row)
            if table == "meta":
                f.problem += f"; {mistyped_advice(of_row[0])}"
            elif aside is None:
                f.problem += (
                    f"; `primer doctor --repair` puts {_neutral(table, [c.column for c in of_row])}"
                    f" (the row copied to {ORPHANS}/ first)"
                    if bookkeeping
                    else f"; `primer doctor --repair` sets it aside in {ORPHANS}/"
                )
            elif (size := _row_bytes(ws, table, rowid)) > MAX_ROW_SET_ASIDE:
                f.problem += f"; not set aside: it holds {size:,} bytes (delete it with sqlite3 if unwanted)"
            elif bookkeeping:
                resets.append((table, rowid, f, [c.column for c in of_row]))
            elif referring := _referring(ws, referrers.get(table, []), table, rowid):
                f.problem += f"; not set aside: {referring} refer to it (set its cell right with sqlite3)"
            else:
                batch.append((table, rowid, f))
            kept = not any(f is b[2] for b in (*batch, *resets))
            if kept:
                left.add((table, rowid))
            # Rows left for a person are listed before those set aside, each up to the bound.
            if listed[kept] < MISTYPED_LISTED:
                report.findings.append(f)
            listed[kept] += 1
        if aside is None or not (batch or resets):
            break
        if not aside.move(batch) or not aside.reset(resets):  # nowhere to copy them: they stay, and say why
            aside = None
            listed = {True: listed[True] + listed[False], False: 0}
            break
    if aside is None and sum(listed.values()) >= MISTYPED_LISTED:  # counted, not all listed
        listed[True] = ws.mistyped_rows()
    for kept, n in listed.items():
        if n > MISTYPED_LISTED:
            more = n - MISTYPED_LISTED
            these = f"{more:,} more such row{'s' if more != 1 else ''}"
            said = (
                f"{these} left as they are"
                if kept
                else f"{these} set aside in {aside.rel if aside else ORPHANS}"
            )
            report.findings.append(Finding("damaged", DB_NAME, said, repaired=not kept))
    return not any(f.kind == "damaged" and not f.repaired for f in report.findings)


def _neutral(table: str, columns: list[str]) -> str:
    """What `--repair` puts in bookkeeping cells, in words: "step back to 0"."""
    values = [BOOKKEEPING[table, c] for c in columns]
    return ", ".join(
        f"{c} back to {'nothing' if v is None else v}" for c, v in zip(columns, values, strict=True)
    )


class RowsAside:
    """Rows `--repair` takes out of the database, kept in `ORPHANS/rows-TIME.jsonl`: a file of
    this run alone, created exclusively, so nothing in its place (a link, a FIFO, another
    run's file) is ever written into."""

    def __init__(self, ws: Workspace) -> None:
        self.ws = ws
        self.rel = f"{ORPHANS}/rows-{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}.jsonl"
        self.fd: int | None = None
        self.why = ""

    def _open(self) -> bool:
        if self.fd is not None or self.why:
            return not self.why
        folder = self.ws.root / ORPHANS
        if self.ws.outside_reason(ORPHANS):
            self.why = f"{ORPHANS}/ is a symbolic link; remove it first"
        elif folder.exists() and not folder.is_dir():
            self.why = f"{ORPHANS} is not a folder; move it away first"
        else:
            try:
                folder.mkdir(exist_ok=True)
                flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW
                self.fd = os.open(self.ws.root / self.rel, flags, 0o644)
            except OSError as exc:
                self.why = f"cannot make {self.rel}: {exc.strerror or exc}"
        return not self.why

    def move(self, batch: list[tuple[str, int, Finding]]) -> bool:
        """Copy each row as one JSON line, written whole and synced, then delete them, all in
        one write transaction (another `--repair` at once waits, then finds them gone); False,
        the rows kept and each finding saying why, if they cannot be copied."""
        return self._copy_then(
            batch,
            lambda db, table, rowid, _: db.execute(f'DELETE FROM "{table}" WHERE rowid = ?', (rowid,)),
            "set aside (copied to {}, then deleted)",
        )

    def reset(self, resets: list[tuple[str, int, Finding, list[str]]]) -> bool:
        """As `move`, but each row is kept with its `BOOKKEEPING` cells put back."""
        columns = {(t, r): cols for t, r, _, cols in resets}

        def put_back(db: sqlite3.Connection, table: str, rowid: int, _: Finding) -> None:
            cols = columns[table, rowid]
            sets = ", ".join(f'"{c}" = ?' for c in cols)
            db.execute(
                f'UPDATE "{table}" SET {sets} WHERE rowid = ?',
                (*(BOOKKEEPING[table, c] for c in cols), rowid),
            )

        for table, _, f, cols in resets:
            f.problem += f"; put {_neutral(table, cols)}"
        return self._copy_then([(t, r, f) for t, r, f, _ in resets], put_back, "the row copied to {} first")

    def _copy_then(
        self,
        batch: list[tuple[str, int, Finding]],
        change: Callable[[sqlite3.Connection, str, int, Finding], object],
        done: str,
    ) -> bool:
        if not batch:
            return True
        if not self._open():
            for _, _, f in batch:
                f.problem += f"; not set aside: {self.why}"
            return False
        assert self.fd is not None
        gone = []
        start = os.lseek(self.fd, 0, os.SEEK_CUR)
        try:
            with self.ws.transaction() as db:
                lines = []
                for table, rowid, f in batch:
                    row = db.execute(f'SELECT * FROM "{table}" WHERE rowid = ?', (rowid,)).fetchone()
                    if row is None:
                        gone.append(f)
                        continue
                    cells = {k: _json_cell(v) for k, v in zip(row.keys(), tuple(row), strict=True)}
                    lines.append(
                        json.dumps({"table": table, "rowid": rowid, "row": cells, "at": time.time()})
                    )
                _write_all(self.fd, "".join(line + "\n" for line in lines).encode())
                for table, rowid, f in batch:
                    if f not in gone:
                        change(db, table, rowid, f)
        except sqlite3.IntegrityError:  # other rows refer to these: kept, and so is no line of them
            with contextlib.suppress(OSError):
                os.ftruncate(self.fd, start)
                os.lseek(self.fd, start, os.SEEK_SET)
            raise
        except (OSError, PrimerError) as exc:  # a full disk, a file size limit: nothing deleted
            with contextlib.suppress(OSError):
                os.ftruncate(self.fd, start)  # no half line left of rows that were kept
                os.lseek(self.fd, start, os.SEEK_SET)
            why = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
            for _, _, f in batch:
                f.problem += f"; not set aside: {self.rel} could not be written ({why}); the row is kept"
            self.why = why
            return False
        for _, _, f in batch:
            f.problem += (
                "; gone meanwhile (another command set it aside)"
                if f in gone
                else f"; {done.format(self.rel)}"
            )
            f.repaired = True
        return True


def _write_all(fd: int, data: bytes) -> None:
    """All of `data`, synced: `os.write` may write less than it is given (a file size limit)."""
    view = memoryview(data)
    while view:
        n = os.write(fd, view)
        if n <= 0:
            raise OSError(errno.ENOSPC, "nothing more could be written")
        view = view[n:]
    os.fsync(fd)


def _row_bytes(ws: Workspace, table: str, rowid: int) -> int:
    columns = [str(c[1]) for c in ws.query(f'PRAGMA table_info("{table}")')]
    total = " + ".join(f'IFNULL(length(CAST("{c}" AS BLOB)), 0)' for c in columns)
    rows = ws.query(f'SELECT {total} FROM "{table}" WHERE rowid = ?', (rowid,))
    return int(rows[0][0]) if rows else 0  # gone meanwhile: `move` says so


def _referrers(ws: Workspace) -> dict[str, list[tuple[str, str, str]]]:
    """table -> the (table, column, referred column) of every foreign key naming it."""
    out: dict[str, list[tuple[str, str, str]]] = {}
    for other in TABLES:
        for key in ws.query(f'PRAGMA foreign_key_list("{other}")'):
            out.setdefault(str(key[2]), []).append((other, str(key[3]), str(key[4]) if key[4] else "rowid"))
    return out


def _referring(ws: Workspace, keys: list[tuple[str, str, str]], table: str, rowid: int) -> str:
    """The rows whose foreign keys (`keys`, of `_referrers`) name this row, in words."""
    counts = []
    for other, column, to in keys:
        found = ws.query(f'SELECT "{to}" FROM "{table}" WHERE rowid = ?', (rowid,))
        if not found:
            return ""  # gone meanwhile: `move` says so
        value = found[0][0]
        n = ws.query(f'SELECT count(*) FROM "{other}" WHERE "{column}" = ?', (value,))[0][0]
        if n:
            counts.append(f"{n} row{'s' if n != 1 else ''} of {other}")
    return ", ".join(counts)


def _json_cell(value: Any) -> Any:
    """A cell as JSON: a blob as its hex, a number JSON cannot hold as its text."""
    if isinstance(value, bytes):
        return {"blob_hex": value.hex()}
    if isinstance(value, float) and not math.isfinite(value):
        return {"real": repr(value)}
    return value


REPLAY_STEPS = 300_000
"""Env steps `primer doctor` replays episodes for (about 15 s of LunarLander); past them the
rest are read and checked against their rows only, and the report says how many were replayed."""
SAID_REPLAYS = 3
"""Episodes that do not replay named one by one; past them, counted in one finding."""


class Replays:
    """Each stored episode replayed from its seed under the workspace's env settings: what it
    holds must be exactly what its actions make. The settings are one meta row, and an edit of
    it (`continuous` set, wind turned on) leaves every stored episode a record of another env."""

    def __init__(self, ws: Workspace) -> None:
        self.ws = ws
        self.steps = 0
        self.replayed = self.skipped = 0
        self.failed: list[tuple[int, str]] = []
        self.segments_replayed = self.segments_skipped = 0
        self.segments_failed: list[str] = []

    def check(self, episode_id: int, ro: Any) -> None:
        if self.steps + ro.length > REPLAY_STEPS:
            self.skipped += 1
            return
        self.steps += ro.length
        self.replayed += 1
        try:
            difference = replay_difference(self.ws.env_id, self.ws.env_kwargs, ro)
        except PrimerError as exc:
            difference = str(exc)
        if difference is not None:
            self.failed.append((episode_id, difference))

    def check_segment(self, ws: Workspace, segment_id: int, seg: Any) -> None:
        """A stored segment replayed from its seed and prefix, on the same budget of env steps:
        its start, every observation and reward, and its end flags."""
        steps = len(seg.prefix) + len(seg.actions)
        if self.steps + steps > REPLAY_STEPS:
            self.segments_skipped += 1
            return
        self.steps += steps
        self.segments_replayed += 1
        problem = replay_problem(ws, seg, f"segment {segment_id}")
        if problem is not None:
            self.segments_failed.append(problem)

    def findings(self) -> list[Finding]:
        cause = "the env settings in meta, or the episode's file, were changed outside Primer"
        out = [
            Finding(
                "damaged",
                DB_NAME,
                f"episode {i} does not replay under the workspace's env settings: {shown(d, 400)}"
                + ("" if KIT_CHANGED in d else f" ({cause})"),
            )
            for i, d in self.failed[:SAID_REPLAYS]
        ]
        if len(self.failed) > SAID_REPLAYS:
            more = len(self.failed) - SAID_REPLAYS
            out.append(Finding("damaged", DB_NAME, f"{more:,} more episodes do not replay either"))
        why = (
            "(imported with `comparisons import --no-verify`, or the env settings in meta or the"
            " segments' file were changed outside Primer)"
        )
        out += [
            Finding("damaged", DB_NAME, f"{shown(d, 300)}: it does not replay {why}")
            for d in self.segments_failed[:SAID_REPLAYS]
        ]
        if len(self.segments_failed) > SAID_REPLAYS:
            more = len(self.segments_failed) - SAID_REPLAYS
            out.append(Finding("damaged", DB_NAME, f"{more:,} more segments do not replay either"))
        if self.skipped or self.segments_skipped:
            done, rest = f"{self.replayed:,} episodes", f"{self.skipped:,} more"
            if self.segments_replayed or self.segments_skipped:
                done += f" and {self.segments_replayed:,} segments"
                rest += f" episodes and {self.segments_skipped:,} more segments"
            out.append(
                Finding(
                    "note",
                    DB_NAME,
                    f"{done} replayed ({REPLAY_STEPS:,} env steps); {rest} were checked against their"
                    " rows only",
                )
            )
        return out


def _referenced_files(ws: Workspace, report: Report) -> set[Path]:
    """Check every file a row refers to; returns them all (resolved)."""
    from core.store.episodes import load_rollout

    seen: set[Path] = set()

    def check(rel: str, what: str, read: Any, beside: tuple[str, ...] = (), todo: str = "") -> None:
        """`beside`: other files of its folder the reader checks too; a problem naming one of
        them is reported at that file, not at `rel`. `todo`: what to do if it is gone or damaged."""
        report.checked += 1
        if _outside(ws, rel, what, report):
            return
        path = ws.path(rel)
        seen.add(path.resolve())
        if not path.exists():
            report.findings.append(Finding("missing", rel, f"{what} refers to it, but it is gone{todo}"))
            return
        try:
            read()
        except PrimerError as exc:
            said = str(exc)
            at = next((b for b in beside if str(path.parent / Path(b).name) in said), rel)
            report.findings.append(Finding("damaged", at, f"{what}: {said.removeprefix(what + ': ')}{todo}"))

    replays = Replays(ws)
    for r in ws.query("SELECT id, path FROM episodes ORDER BY id"):
        check(
            r["path"],
            f"episode {r['id']}",
            lambda r=r: replays.check(int(r["id"]), load_rollout(ws, int(r["id"]))),
            todo=EPISODE_TODO,
        )
    for r in ws.query(
        "SELECT env_id, COUNT(*) FROM episodes WHERE env_id != ? GROUP BY env_id", (ws.env_id,)
    ):
        n = int(r[1])
        report.findings.append(
            Finding(
                "damaged",
                DB_NAME,
                f"{n:,} episode{'s' if n != 1 else ''} of {quoted(str(r[0]), 80)}, not of the workspace's"
                f" env {quoted(ws.env_id, 80)} (the env in meta, or the rows, were changed outside Primer)",
            )
        )
    for rel in ("episodes", "segments", "demos"):  # their links are reported where rows name them
        if not ws.outside_reason(rel) and ws.path(rel).is_dir():
            _shared_or_odd(ws, rel, report)
    for r in ws.query("SELECT DISTINCT path FROM segments ORDER BY path"):
        check(r["path"], "segments", lambda r=r: _segments(ws, r["path"], replays))
    report.findings.extend(replays.findings())
    for table, what in (("discriminators", "discriminator"), ("reward_models", "reward model")):
        for r in ws.query(f"SELECT id, path FROM {table} ORDER BY id"):
            if not ws.outside_reason(r["path"]):
                seen.update(p.resolve() for p in ws.path(r["path"]).glob("*"))
                if _linked(ws, r["path"], report):
                    continue
            read = _discriminator if table == "discriminators" else _reward_model
            check(
                r["path"] + "/model.safetensors",
                f"{what} {r['id']}",
                lambda r=r, f=read: f(ws.path(r["path"])),
                beside=(r["path"] + "/spec.json",),
            )
    for problem in _rows_problems(ws):
        report.findings.append(Finding("damaged", DB_NAME, problem))
    try:
        stored_settings(ws)
    except PrimerError as exc:  # every command that starts or lists jobs would refuse them
        report.findings.append(Finding("damaged", DB_NAME, str(exc)))
    if ws.query("SELECT 1 FROM meta WHERE key = 'casestudy'"):
        from core.study.casestudy import stored_casestudy

        try:
            stored_casestudy(ws)
        except PrimerError as exc:  # `primer casestudy` would refuse to resume the run
            report.findings.append(Finding("damaged", DB_NAME, str(exc)))
    for r in ws.query("SELECT name, path FROM primitives ORDER BY id"):
        _primitive(ws, r["name"], r["path"], report, seen)
    from core.learn.evaluation import FOLDER as EVALUATIONS

    if not _outside(ws, EVALUATIONS, "the stored evaluations", report):
        _linked(ws, EVALUATIONS, report)
    for r in ws.query("SELECT id, kind, state, config, metrics, result FROM jobs ORDER BY id"):
        report.checked += 1
        _job_folder(ws, r, report)
        for column in ("config", "metrics", "result"):
            try:
                value = stored_object(r, column)
            except PrimerError as exc:
                report.findings.append(Finding("damaged", DB_NAME, str(exc)))
                continue
            try:
                if column == "config":  # what `job show` prints and `job resume` would refuse
                    kind_of(r["kind"]).spec.from_json(value)
            except PrimerError as exc:
                report.findings.append(Finding("damaged", DB_NAME, f"job {r['id']}: {exc}"))
    return seen


def _job_folder(ws: Workspace, row: Any, report: Report) -> None:
    """A job's folder, and everything in it, is the job's own: a symbolic link there (which a
    job refuses to follow) is reported, and left alone. The checkpoints of a job that may still
    resume are read as `job resume` reads them, weights and all."""
    job_id = int(row["id"])
    rel = f"jobs/{job_id}"
    if _outside(ws, rel, f"job {job_id}'s folder", report) or not ws.path(rel).is_dir():
        return
    if _linked(ws, rel, report) or row["state"] not in ("failed", "cancelled"):
        return
    from core.jobs.kinds.training import check_checkpoints

    try:
        spec = kind_of(row["kind"]).spec.from_json(stored_object(row, "config"))
    except PrimerError:
        return  # its row's damage is reported with the row
    for name, run in spec.checkpoints().items():
        try:
            check_checkpoints(ws.path(rel), {name: run})
        except PrimerError as exc:
            report.findings.append(
                Finding(
                    "damaged",
                    f"{rel}/{name}",
                    f"job {job_id}'s checkpoint: {exc}; `primer job resume {job_id}` refuses it"
                    " (remove that folder to run its training again from the start)",
                )
            )


LINK_LEFT = "a symbolic link; left alone, not followed"
HARD_LINK_LEFT = "a hard link to a file elsewhere too; left alone"
PLANTED = (LINK_LEFT, HARD_LINK_LEFT)
"""What doctor says of a link it finds in a folder (not one a stored path leads through)."""


def _linked(ws: Workspace, rel: str, report: Report) -> bool:
    """Report every symbolic link, hard link to a file elsewhere, FIFO, socket or device inside a
    stored folder (a job's, a model's): Primer makes none, reads none, and leaves them alone."""
    folder = ws.path(rel)
    if not folder.is_dir():
        return False
    planted = [
        *((p, "outside", LINK_LEFT) for p in links_under(folder)),
        *((p, "outside", HARD_LINK_LEFT) for p in shared_under(folder)),
        *(
            (p, "damaged", "not a regular file (a FIFO, socket or device); left alone")
            for p in odd_under(folder)
        ),
    ]
    for path, kind, why in planted:
        report.findings.append(Finding(kind, shown(str(path.relative_to(ws.root)), 200), why))
    return bool(planted)


def _shared_or_odd(ws: Workspace, rel: str, report: Report) -> None:
    """Report hard links to files elsewhere, FIFOs, sockets and devices inside `rel`."""
    folder = ws.path(rel)
    found = [
        *((p, "outside", HARD_LINK_LEFT) for p in shared_under(folder)),
        *(
            (p, "damaged", "not a regular file (a FIFO, socket or device); left alone")
            for p in odd_under(folder)
        ),
    ]
    for path, kind, why in found:
        report.findings.append(Finding(kind, shown(str(path.relative_to(ws.root)), 200), why))


FOLDERS = (
    "episodes",
    "segments",
    "comparisons",
    "jobs",
    "models",
    "models/primitives",
    "models/discriminators",
    "models/rewards",
    "demos",
    STAGING,
)
"""The folders Primer keeps things in (and the stored evaluations'): a file in the place of
one stops every write there."""


def _not_a_folder(ws: Workspace, rel: str, report: Report, repair: bool) -> None:
    """A file (not a link: `_outside` says those) where Primer keeps a folder; `repair` sets it
    aside, so the folder can be made again."""
    path = ws.root / rel
    if ws.outside_reason(rel) or not path.exists() or path.is_dir():
        return
    f = Finding("damaged", rel, "is a file where Primer keeps a folder: nothing can be stored there")
    report.findings.append(f)
    if repair:
        moved = ws.set_aside(path)
        if moved:
            f.problem += f" (moved to {moved}; the folder is made again when needed)"
            f.repaired = True
    else:
        f.problem += "; `primer doctor --repair` sets it aside"


def _outside(ws: Workspace, rel: str, what: str, report: Report) -> bool:
    """Report a stored path or folder that could lead out of the workspace: it is neither
    read nor repaired (whatever lies there may belong to someone else)."""
    why = ws.outside_reason(rel)
    if why:
        report.findings.append(Finding("outside", rel[:200], f"{what}: {why}; left alone, not followed"))
    return bool(why)


def _segments(ws: Workspace, rel: str, replays: "Replays") -> None:
    """Every segment row of file `rel` reads as `load_segment` reads it (its arrays there, of its
    row's lengths, finite, and its stored return their rewards' sum), and (within the replay
    budget) it replays exactly: a file swapped for another one whose keys match, or rows edited,
    are found."""
    for r in ws.query("SELECT id FROM segments WHERE path = ? ORDER BY id", (rel,)):
        try:
            seg = load_segment(ws, int(r["id"]))
        except PrimerError as exc:  # said by the doctor itself: not "run `primer doctor`"
            raise PrimerError(str(exc).removesuffix("; run `primer doctor`")) from None
        replays.check_segment(ws, int(r["id"]), seg)


LABELS_LISTED = 100
"""Damaged label rows of a goal named one by one; more are counted in one line."""


def _rows_problems(ws: Workspace) -> list[str]:
    """What is wrong with each demonstration, primitive, discriminator and reward model row as
    the app reads them (its menu, config, metrics); torch only when there are such rows."""
    problems: list[str] = []
    from core.jobs.record import list_jobs
    from core.store.demonstrations import list_demos
    from core.store.effort import damaged_effort
    from core.store.episodes import list_episodes
    from core.store.goals import goal_ignore, list_goals
    from core.store.labels import list_labels
    from core.store.presets import load_preset

    for listing in (list_episodes, list_goals, list_jobs, list_demos):
        listing(ws, problems)
    problems += damaged_effort(ws)
    for goal in list_goals(ws, []):
        try:  # as its next discriminator reads it: within the env's observation
            goal_ignore(ws, goal.name)
        except PrimerError as exc:
            problems.append(str(exc))
        if goal.preset:  # as `label-auto` reads it, where no --preset is given
            try:
                load_preset(goal.preset)
            except PrimerError as exc:
                problems.append(f"goal {goal.name!r}: its preset cannot be read ({exc})")
        found: list[str] = []
        list_labels(ws, goal.name, problems=found)
        problems += found[:LABELS_LISTED]
        if len(found) > LABELS_LISTED:
            problems.append(f"goal {goal.name!r}: {len(found) - LABELS_LISTED} label rows more like these")
    if ws.query("SELECT 1 FROM primitives LIMIT 1"):
        from core.learn.option_chain import chain_of
        from core.learn.primitive_config import GoalConfig
        from core.learn.primitives import list_primitives

        for p in list_primitives(ws, problems):
            if isinstance(p.config, GoalConfig) and p.config.after is not None:
                try:  # the primitives it was trained after are there, and lead back to none of them
                    chain_of(ws, p.name)
                except PrimerError as exc:  # it names the primitive and the link it came from
                    problems.append(str(exc))
    if ws.query("SELECT 1 FROM discriminators LIMIT 1"):
        from core.learn.discriminator import list_discriminators

        list_discriminators(ws, problems)
    if ws.query("SELECT 1 FROM reward_models LIMIT 1"):
        from core.learn.reward_model import list_reward_models

        list_reward_models(ws, problems)
    return problems


def _discriminator(directory: Path) -> None:
    from core.learn.discriminator import read_stored  # torch: only when there is one to check

    read_stored(directory)


def _reward_model(directory: Path) -> None:
    from core.learn.reward_model import read_reward_model

    read_reward_model(directory)


def _primitive(ws: Workspace, name: str, rel: str, report: Report, seen: set[Path]) -> None:
    from core.learn.policy_store import LEGACY_ZIP, files_of, load_ppo, stored

    report.checked += 1
    if _outside(ws, rel, f"primitive {name!r}", report):
        return
    directory = ws.path(rel)
    seen.update(p.resolve() for p in directory.glob("*"))
    if _linked(ws, rel, report):
        return
    if stored(directory):
        try:
            load_ppo(directory)
        except PrimerError as exc:
            report.findings.append(Finding("damaged", rel, f"primitive {name!r}: {exc}"))
            return
        seen.update(p.resolve() for p in files_of(directory))
    elif (directory / LEGACY_ZIP).exists():
        report.findings.append(
            Finding(
                "legacy", f"{rel}/{LEGACY_ZIP}", f"primitive {name!r} is an SB3 zip; --repair converts it"
            )
        )
    else:
        report.findings.append(Finding("missing", rel, f"primitive {name!r} has no stored policy"))


def convert_legacy(ws: Workspace, finding: Finding) -> None:
    """Rewrite a primitive's SB3 zip (read without unpickling) in the pickle-free form."""
    from core.learn.policy_store import read_sb3_zip, save_policy
    from core.learn.primitives import env_spaces

    zip_path = ws.path(finding.path)
    try:
        model = read_sb3_zip(zip_path, env_spaces(ws))
    except PrimerError as exc:
        finding.problem = f"{finding.problem}; not converted: {exc}"
        return
    save_policy(model, zip_path.parent)
    zip_path.unlink(missing_ok=True)  # another doctor may have converted it meanwhile
    finding.repaired = True


def _leftovers(ws: Workspace, referenced: set[Path], report: Report, repair: bool) -> None:
    now = time.time()
    stale = {p.resolve() for p in stale_temporaries(ws.root, min_age=ORPHAN_AGE)} - referenced
    for path in sorted(stale):  # a file a row names is no leftover, whatever its name looks like
        f = Finding(
            "leftover", str(path.relative_to(ws.root.resolve())), "temporary file of a writer that died"
        )
        report.findings.append(f)
        if repair:
            path.unlink(missing_ok=True)
            f.repaired = True
    # A row whose path leads out names no file here, and a row whose file is missing may name
    # one that is here under another name (a path changed outside Primer): which files are
    # unreferenced is not known, and an "orphan" may be the only copy of a row's data. Nothing
    # is removed until those are fixed.
    # A link or a hard link found in a folder, that no row's path goes through, hides no row's
    # file: only a stored path that leads out, or names what is not there, makes orphans unsure.
    unsure = [
        f.kind for f in report.findings if f.kind in ("outside", "missing") and f.problem not in PLANTED
    ]
    for folder in ("episodes", "segments", "demos"):
        if _outside(ws, folder, "the folder", report):
            continue
        if not ws.path(folder).is_dir():
            continue
        # Every link inside, to a file or a folder, whatever its name: never followed, never
        # removed (it may lead anywhere), and said unless a row's path through it said so.
        for path in links_under(ws.path(folder)):
            rel = shown(str(path.relative_to(ws.root)), 200)
            if not any(f.path == rel or f.path.startswith(rel + "/") for f in report.findings):
                report.findings.append(Finding("outside", rel, LINK_LEFT))
        for path in sorted(ws.path(folder).rglob("*.npz")):
            rel = str(path.relative_to(ws.root))
            if path.is_symlink():
                continue
            if path.resolve() in referenced or path.name.endswith(TMP_SUFFIX):
                continue
            try:
                if now - path.lstat().st_mtime < ORPHAN_AGE:
                    continue
            except OSError:
                continue  # gone meanwhile
            f = Finding("orphan", rel, "no row refers to this file")
            report.findings.append(f)
            if repair:
                _move_orphan(ws, path, f, unsure)
    _model_folders(ws, report, repair, unsure)
    _job_folders(ws, report, repair, unsure)
    for f in report.findings:
        if f.kind == "legacy" and repair:
            convert_legacy(ws, f)
    unchecked = [
        p
        for p in ([] if ws.outside_reason("episodes") else ws.path("episodes").glob("*.npz"))
        if p.resolve() in referenced and CHECKSUM not in _names(p, CHECKSUM)
    ]
    if unchecked:
        report.findings.append(
            Finding(
                "note",
                "episodes/",
                f"{len(unchecked)} episode files predate checksums (checked against their rows)",
            )
        )


MODEL_FOLDERS = ("models/primitives/*", "models/discriminators/*/*", "models/rewards/*/*", f"{STAGING}/*")
"""Where models' folders lie: each is its row's own, or one no row names."""


def _model_folders(ws: Workspace, report: Report, repair: bool, unsure: list[str]) -> None:
    """Report model folders no row names (a write that died before its row, a row deleted
    outside Primer); with `repair`, move them under `ORPHANS` (`_move_orphan`)."""
    named: set[str] = set()
    for table in ("primitives", "discriminators", "reward_models"):
        named.update(str(r[0]) for r in ws.query(f"SELECT path FROM {table}"))
    said = {f.path for f in report.findings}

    def link(path: Path) -> None:
        rel = str(path.relative_to(ws.root))
        if rel not in said:  # a row's path through it may have said so already
            said.add(rel)
            report.findings.append(Finding("outside", shown(rel, 200), LINK_LEFT))

    for top in ("models", *(pattern.split("/*")[0] for pattern in MODEL_FOLDERS)):
        if (ws.root / top).is_symlink():
            link(ws.root / top)
    for pattern in MODEL_FOLDERS:
        top = pattern.split("/*")[0]
        if ws.outside_reason(top) or not ws.path(top).is_dir():
            continue
        for path in sorted(ws.root.glob(pattern)):
            rel = str(path.relative_to(ws.root))
            if ws.outside_reason(rel):  # the folder, or the one above it, is a link
                link(path if path.is_symlink() else path.parent)
                continue
            if rel in named or not path.is_dir():
                continue
            _orphan_folder(ws, path, "a model's folder", report, repair, unsure)
    # A goal's folder of versions left empty (its versions set aside, or made by hand).
    for top in ("models/discriminators", "models/rewards"):
        if ws.outside_reason(top) or not ws.path(top).is_dir():
            continue
        for path in sorted(ws.path(top).iterdir()):
            rel = str(path.relative_to(ws.root))
            if path.is_symlink() or not path.is_dir() or any(n.startswith(rel + "/") for n in named):
                continue
            if not any(path.iterdir()):
                _orphan_folder(ws, path, "an empty folder", report, repair, unsure)


def _job_folders(ws: Workspace, report: Report, repair: bool, unsure: list[str]) -> None:
    """Report job folders no row names (a row removed outside Primer: the next job given its id
    sets the folder aside, `create_job`); with `repair`, move them under `ORPHANS`. Links are
    reported where the job rows' folders are read (`_job_folder`)."""
    if ws.outside_reason("jobs") or not ws.path("jobs").is_dir():
        return
    ids = {str(r[0]) for r in ws.query("SELECT id FROM jobs")}
    for path in sorted(ws.path("jobs").iterdir()):
        if path.name in ids or path.is_symlink() or not (path.name.isascii() and path.name.isdigit()):
            continue
        what = "a job's folder" if path.is_dir() else "a file where a job's folder belongs, which"
        _orphan_folder(ws, path, what, report, repair, unsure)


def _orphan_folder(
    ws: Workspace, path: Path, what: str, report: Report, repair: bool, unsure: list[str]
) -> None:
    """A folder no row names, reported (and with `repair` set aside) once it is older than
    `ORPHAN_AGE`: a younger one may be a write or a job under way."""
    try:
        if time.time() - path.lstat().st_mtime < ORPHAN_AGE:
            return
    except OSError:
        return
    f = Finding("orphan", shown(str(path.relative_to(ws.root)), 200), f"{what} no row refers to")
    report.findings.append(f)
    if repair:
        _move_orphan(ws, path, f, unsure)


def _move_orphan(ws: Workspace, path: Path, f: Finding, unsure: list[str]) -> None:
    """`--repair` of an orphan: moved under `ORPHANS`, and the finding says where; none is moved
    while a stored path leads outside or names a missing file (`unsure`: the kinds of those
    findings), as the "orphan" may be the file such a row means."""
    if unsure:
        why = "leads outside the workspace" if "outside" in unsure else "names a missing file"
        f.problem += f" (not removed: a stored path above {why}; fix that first)"
        return
    moved = ws.set_aside(path)
    if moved is None:
        f.problem += f" (not moved: {ORPHANS}/ holds a symbolic link; remove it first)"
        return
    f.problem += (
        f" (moved to {moved}: remove it once sure it is no row's)"
        if moved
        else " (gone meanwhile: another command moved it)"
    )
    f.repaired = True


def _names(path: Path, default: str) -> set[str]:
    """The arrays an .npz holds (`{default}` if it cannot be read: that is reported as damage)."""
    import zipfile

    try:
        check_regular(path)
        with zipfile.ZipFile(path) as z:
            return {n.removesuffix(".npy") for n in z.namelist()}
    except (OSError, zipfile.BadZipFile):
        return {default}
