import sqlite3
from pathlib import Path

import numpy as np
import pytest

from core.common.errors import PrimerError
from core.store.schema import SCHEMA_VERSION
from core.store.workspace import Workspace, read_npz, write_npz_atomic


def test_create_then_open_keeps_env(tmp_path: Path) -> None:
    Workspace.create(tmp_path / "w", "CartPole-v1", {"sutton_barto_reward": True}).close()
    with Workspace.open(tmp_path / "w") as ws:
        assert ws.env_id == "CartPole-v1"
        assert ws.env_kwargs == {"sutton_barto_reward": True}
        mode = ws.query("PRAGMA journal_mode")[0][0]
        assert mode == "wal"


def test_create_refuses_existing(tmp_path: Path) -> None:
    Workspace.create(tmp_path, "CartPole-v1").close()
    with pytest.raises(PrimerError, match="already a workspace"):
        Workspace.create(tmp_path, "CartPole-v1")


def test_create_where_a_file_is_says_so(tmp_path: Path) -> None:
    (tmp_path / "notes").write_text("mine")
    with pytest.raises(PrimerError, match="is a file, not a workspace folder"):
        Workspace.create(tmp_path / "notes", "LunarLander-v3")
    with pytest.raises(PrimerError, match="cannot make the workspace folder"):
        Workspace.create(tmp_path / "notes" / "ws", "LunarLander-v3")
    assert (tmp_path / "notes").read_text() == "mine"


def test_open_missing_says_how_to_create(tmp_path: Path) -> None:
    with pytest.raises(PrimerError, match="primer init"):
        Workspace.open(tmp_path / "nope")


def test_newer_schema_is_refused(tmp_path: Path) -> None:
    Workspace.create(tmp_path, "CartPole-v1").close()
    db = sqlite3.connect(tmp_path / "primer.sqlite")
    db.execute("UPDATE meta SET value = ? WHERE key = 'schema_version'", (str(SCHEMA_VERSION + 1),))
    db.commit()
    db.close()
    with pytest.raises(PrimerError, match="newer Primer"):
        Workspace.open(tmp_path)


@pytest.mark.parametrize("text", [" 8", "8 ", "+8", "08", "\u0668", "8.0", "", "99999999999999999999"])
def test_a_schema_version_not_as_primer_writes_it_is_refused(tmp_path: Path, text: str) -> None:
    Workspace.create(tmp_path, "CartPole-v1").close()
    db = sqlite3.connect(tmp_path / "primer.sqlite")
    db.execute("UPDATE meta SET value = ? WHERE key = 'schema_version'", (text,))
    db.commit()
    db.close()
    with pytest.raises(PrimerError, match="unknown schema version") as err:
        Workspace.open(tmp_path)
    assert "UPDATE meta SET value = '8' WHERE key = 'schema_version'" in str(err.value)  # its tables' version


def test_a_schema_version_missing_is_said_so_with_the_version_its_tables_are_at(tmp_path: Path) -> None:
    Workspace.create(tmp_path, "CartPole-v1").close()
    db = sqlite3.connect(tmp_path / "primer.sqlite")
    db.execute("DELETE FROM meta WHERE key = 'schema_version'")
    db.commit()
    db.close()
    with pytest.raises(PrimerError, match="has no schema version; if nothing else was changed, set it with"):
        Workspace.open(tmp_path)


def test_foreign_sqlite_and_garbage_are_refused(tmp_path: Path) -> None:
    a = tmp_path / "a"
    a.mkdir()
    db = sqlite3.connect(a / "primer.sqlite")
    db.execute("CREATE TABLE meta (key TEXT, value TEXT)")
    db.commit()
    db.close()
    with pytest.raises(PrimerError, match="not a Primer workspace"):
        Workspace.open(a)
    b = tmp_path / "b"
    b.mkdir()
    (b / "primer.sqlite").write_bytes(b"this is not a database at all" * 100)
    with pytest.raises(PrimerError, match="not a Primer workspace"):
        Workspace.open(b)


def test_a_foreign_wal_database_is_refused_without_a_file_beside_it(tmp_path: Path) -> None:
    """Even a read-only SQLite connection to a WAL database leaves `-wal` and `-shm` beside it."""
    from core.cli.doctor import doctor

    db = sqlite3.connect(tmp_path / "primer.sqlite")
    db.execute("PRAGMA journal_mode=WAL")
    db.execute("CREATE TABLE t (x)")
    db.commit()
    db.close()
    before = (tmp_path / "primer.sqlite").read_bytes()
    with pytest.raises(PrimerError, match="not a Primer workspace"):
        Workspace.open(tmp_path)
    assert "not a Primer workspace" in doctor(tmp_path).findings[0].problem
    assert [p.name for p in tmp_path.iterdir()] == ["primer.sqlite"]
    assert (tmp_path / "primer.sqlite").read_bytes() == before


def test_transaction_rolls_back_on_error(tmp_path: Path) -> None:
    with Workspace.create(tmp_path, "CartPole-v1") as ws:
        with pytest.raises(RuntimeError), ws.transaction() as db:
            db.execute("INSERT INTO meta VALUES ('x', 'y')")
            raise RuntimeError
        assert not ws.query("SELECT * FROM meta WHERE key = 'x'")


def test_npz_is_atomic_and_never_pickles(tmp_path: Path) -> None:
    path = tmp_path / "a.npz"
    write_npz_atomic(path, {"x": np.arange(3)})
    assert list(tmp_path.iterdir()) == [path]
    assert read_npz(path)["x"].tolist() == [0, 1, 2]
    with pytest.raises(ValueError, match="pickling"):
        write_npz_atomic(path, {"x": np.array([{}], dtype=object)})
    np.save(tmp_path / "evil.npy", np.array([{"a": 1}], dtype=object), allow_pickle=True)
    import zipfile

    with zipfile.ZipFile(tmp_path / "evil.npz", "w") as z:
        z.write(tmp_path / "evil.npy", "x.npy")
    with pytest.raises(PrimerError):
        read_npz(tmp_path / "evil.npz")


def test_version_1_workspace_is_migrated(tmp_path: Path) -> None:
    from core.store.schema import SCHEMA

    tmp_path.mkdir(exist_ok=True)
    db = sqlite3.connect(tmp_path / "primer.sqlite")
    db.executescript(SCHEMA)
    db.executemany(
        "INSERT INTO meta VALUES (?, ?)",
        [("app", "primer-workspace"), ("schema_version", "1"), ("env_id", "CartPole-v1")],
    )
    db.commit()
    db.close()
    with Workspace.open(tmp_path) as ws:
        assert ws.query("SELECT value FROM meta WHERE key = 'schema_version'")[0][0] == str(SCHEMA_VERSION)
        assert ws.query("SELECT COUNT(*) FROM jobs")[0][0] == 0


def test_a_demonstration_that_landed_keeps_it_as_success(tmp_path: Path) -> None:
    """Version 6 names the column `success` (any env's word); a version-5 workspace keeps its values."""
    from core.store.schema import MIGRATIONS, SCHEMA

    db = sqlite3.connect(tmp_path / "primer.sqlite")
    db.executescript(SCHEMA)
    for v in range(2, 6):
        db.executescript(MIGRATIONS[v])
    db.executemany(
        "INSERT INTO meta VALUES (?, ?)",
        [("app", "primer-workspace"), ("schema_version", "5"), ("env_id", "CartPole-v1")],
    )
    db.execute(
        "INSERT INTO demonstrations (env_id, seed, start_step, segment, menu, policy_seed, who, state,"
        " landed, created_at) VALUES ('CartPole-v1', 3, 0, 20, '[]', 1, 'x', 'ended', 1, 0)"
    )
    db.commit()
    db.close()
    with Workspace.open(tmp_path) as ws:
        assert ws.query("SELECT success FROM demonstrations")[0][0] == 1


def test_a_model_folder_is_placed_whole_and_never_written_into(ws: Workspace) -> None:
    """A model is written in a staging folder and moved to its own path where its row is
    stored; a folder already there (no row's) is set aside, and a failure leaves nothing."""
    stale = ws.root / "models" / "primitives" / "x"
    stale.mkdir(parents=True)
    (stale / "extra.bin").write_bytes(b"old")
    with ws.staged_folder() as staged:
        (staged.path / "model.bin").write_bytes(b"new")
        with ws.transaction():
            staged.place("models/primitives/x")
    assert sorted(p.name for p in stale.iterdir()) == ["model.bin"]
    assert (ws.root / "orphans" / "models" / "primitives" / "x" / "extra.bin").read_bytes() == b"old"
    with pytest.raises(RuntimeError), ws.staged_folder() as staged:
        (staged.path / "model.bin").write_bytes(b"newer")
        with ws.transaction():
            staged.place("models/primitives/y")
            raise RuntimeError("the row could not be stored")
    assert not (ws.root / "models" / "primitives" / "y").exists()
    assert list((ws.root / "models" / "staging").iterdir()) == []
