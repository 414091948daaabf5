"""Helpers of the hostile-input tests: crafted files, and "refused, and nothing changed"."""

import base64
import hashlib
import json
import os
import sqlite3
import zipfile
from collections.abc import Callable
from pathlib import Path

from core.store.workspace import DB_NAME

Run = Callable[..., tuple[int, str, str]]


class RunsCode:
    """Unpickling this runs a shell command that creates `marker`."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple[object, tuple[str]]:
        return (os.system, (f"touch {self.marker}",))


def craft_zip(
    clean: Path, out: Path, marker: Path, entry: str = "observation_space", blob: bytes | None = None
) -> Path:
    """A copy of the SB3 zip `clean` whose `entry` is a pickle that would create `marker` (or
    is `blob`)."""
    import pickle

    with zipfile.ZipFile(clean) as src:
        parts = {name: src.read(name) for name in src.namelist()}
    data = json.loads(parts["data"])
    payload = base64.b64encode(blob if blob is not None else pickle.dumps(RunsCode(marker))).decode()
    data[entry] = {**data[entry], ":serialized:": payload}
    parts["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(out, "w") as dst:
        for name, blob in parts.items():
            dst.writestr(name, blob)
    return out


def snapshot(root: Path) -> dict[str, str]:
    """Every file under `root` by content; the database by its rows (SQLite may rewrite
    pages or the WAL without changing anything)."""
    out: dict[str, str] = {}
    for path in sorted(root.rglob("*")):
        rel = str(path.relative_to(root))
        if path.name.startswith(DB_NAME) or not path.is_file():
            continue
        out[rel] = hashlib.sha256(path.read_bytes()).hexdigest()
    db = root / DB_NAME
    if db.exists() and db.stat().st_size:
        conn = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
        try:
            out[DB_NAME] = hashlib.sha256("\n".join(conn.iterdump()).encode()).hexdigest()
        finally:
            conn.close()
    return out


def assert_refused(result: tuple[int, str, str], *words: str) -> None:
    """Exit 2, one line on stderr that says `words`, no traceback."""
    code, _, err = result
    lines = err.strip().splitlines()
    assert code == 2, (code, err)
    assert len(lines) == 1, err
    assert "Traceback" not in err
    assert lines[0].startswith("primer: error: "), err
    for w in words:
        assert w.lower() in lines[0].lower(), (w, lines[0])


def refused_unchanged(run: Run, root: Path, args: tuple[str, ...], *words: str) -> None:
    before = snapshot(root)
    assert_refused(run(*args), *words)
    assert snapshot(root) == before, args
