"""Hostile and broken input around a goal's stored settings, the schema's columns, job configs,
preset files and an empty database: one clear line, exit 2 (or the damage said and exit 1 by a
listing), nothing lost, and a way to mend it."""

import json
import sqlite3
from pathlib import Path

import pytest

from core.cli.doctor import doctor
from core.store.workspace import DB_NAME
from tests.core.hostile import Run, assert_refused, refused_unchanged, snapshot


def sql(root: Path, *statements: str) -> None:
    db = sqlite3.connect(root / DB_NAME)
    try:
        for statement in statements:
            db.execute(statement)
        db.commit()
    finally:
        db.close()


def test_a_column_of_its_schema_version_missing_is_said_by_every_command(run_cli: Run, ws_path: Path) -> None:
    sql(ws_path, "ALTER TABLE goals DROP COLUMN gamma", "ALTER TABLE goals DROP COLUMN support_of")
    for args in (
        ("goals",),
        ("labels", "stable"),
        ("goal", "set", "stable", "--gamma", "0.5"),
        ("episodes",),
    ):
        refused_unchanged(run_cli, ws_path, args, "lacks the columns goals.gamma, goals.support_of")
    report = doctor(ws_path)
    assert [f.kind for f in report.findings] == ["database"]
    assert "goals.gamma" in report.findings[0].problem


def test_a_version_lower_than_its_tables_is_refused_before_any_step_runs(run_cli: Run, ws_path: Path) -> None:
    """A version edited down (to 4 under a version 8 database, or to 7 under one that has one of
    8's columns added by hand) is refused with nothing written: a step run again over what it
    made would rewrite the goals' settings (step 5) or fail halfway (step 6)."""
    run_cli("goal", "set", "stable", "--ignore", "0,1", "--absorbing", "off", "--gamma", "0.9")
    db = ws_path / DB_NAME
    for version, fits in (("4", "8"), ("1", "8"), ("5", "8")):
        sql(ws_path, f"UPDATE meta SET value = '{version}' WHERE key = 'schema_version'")
        before = snapshot(ws_path)
        for args, refused in ((("goals",), 2), (("doctor",), 1)):  # doctor reports it as a finding
            code, out, err = run_cli(*args)
            said = out + err
            assert code == refused and f"its schema version reads {version}, but it holds" in said, said
            assert f"UPDATE meta SET value = '{fits}'" in said and "nothing was changed" in said
        assert snapshot(ws_path) == before
    sql(
        ws_path,
        "UPDATE meta SET value = '7' WHERE key = 'schema_version'",
        "ALTER TABLE goals DROP COLUMN gamma",
    )
    code, _, err = run_cli("goals")
    assert code == 2 and "holds goals.support_of of a later one" in err and "from a backup" in err, err
    sql(ws_path, "ALTER TABLE goals DROP COLUMN support_of")  # a true version 7: it upgrades
    code, _, err = run_cli("goals", "--json")
    assert code == 0, err
    conn = sqlite3.connect(db)
    kept = conn.execute("SELECT ignored, absorbing FROM goals WHERE name = 'stable'").fetchone()
    assert kept == ("[0, 1]", 0)
    assert conn.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()[0] == "8"
    conn.close()


@pytest.mark.parametrize(
    ("column", "value", "mend"),
    [("gamma", "5.0", "--gamma"), ("gamma", "-0.0", "--gamma"), ("support_of", "'bogus'", "--support-of")],
)
def test_a_damaged_setting_is_named_and_goal_set_mends_it(
    run_cli: Run, ws_path: Path, column: str, value: str, mend: str
) -> None:
    db = sqlite3.connect(ws_path / DB_NAME)
    db.execute(f"UPDATE goals SET {column} = {value} WHERE name = 'stable'")
    db.commit()
    db.close()
    code, out, err = run_cli("goals")
    assert code == 1 and "no goals yet" not in out and "off" in out  # the rest listed
    assert "primer.sqlite" in err and f"primer goal set stable {mend} default" in err
    refused_unchanged(run_cli, ws_path, ("goal", "add", "stable"), "already exists")
    code, _, err = run_cli("goal", "set", "stable", mend, "default")
    assert code == 0, err
    code, out, _ = run_cli("goals", "--json")
    assert code == 0 and [g["name"] for g in json.loads(out)] == ["stable", "off"]


def test_the_discounts_bound_says_its_reason(run_cli: Run, ws_path: Path) -> None:
    for bad in ("1e-7", "0", "-0", "1.0001"):
        refused_unchanged(
            run_cli, ws_path, ("goal", "set", "stable", "--gamma", bad), "from 1e-06 to 1 (a discount"
        )


def test_a_job_config_holding_nan_is_said_not_shown_as_a_default(run_cli: Run, ws_path: Path) -> None:
    from core.jobs.kinds.goal_primitive import GoalPrimitiveSpec
    from core.jobs.record import create_job
    from core.store.workspace import Workspace

    spec = GoalPrimitiveSpec(primitive="p", goal="stable", disc_version=1, steps=64)
    with Workspace.open(ws_path) as ws:  # the row as the queue writes it, no runner started
        job = create_job(ws, spec.kind, "p", spec.to_json(), spec.total())
        with ws.transaction() as db:
            db.execute("UPDATE jobs SET state = 'cancelled' WHERE id = ?", (job.id,))
    sql(
        ws_path,
        f"UPDATE jobs SET config = replace(config, '\"gamma\": 0.999', '\"gamma\": NaN') WHERE id = {job.id}",
    )
    code, out, err = run_cli("jobs", "--json")
    assert code == 1 and json.loads(out) == [] and f"job {job.id}: its config" in err
    assert_refused(run_cli("job", "show", str(job.id)), f"job {job.id}: its config", "gives ppo.gamma = nan")


def test_doctor_calls_an_empty_database_empty(ws_path: Path) -> None:
    (ws_path / DB_NAME).write_bytes(b"")
    for name in (f"{DB_NAME}-wal", f"{DB_NAME}-shm"):
        (ws_path / name).unlink(missing_ok=True)
    (finding,) = doctor(ws_path).findings
    assert "is empty (0 bytes)" in finding.problem


@pytest.mark.parametrize(
    ("text", "said"),
    [
        ('{"env_id": "CartPole-v1", "goals": {"g": {"all": []}, "g": {"all": []}}}', "appears twice"),
        ('{"env_id": "CartPole-v1", "goals": {}, "n": ' + "9" * 5000 + "}", "digits"),
        ('{"env_id": "CartPole-v1", "goals": {}, "n": NaN}', "NaN"),
    ],
)
def test_a_preset_file_is_read_strictly(tmp_path: Path, text: str, said: str) -> None:
    from core.common.errors import PrimerError
    from core.store.presets import read_preset_file

    (tmp_path / "mine.json").write_text(text)
    with pytest.raises(PrimerError, match=said) as caught:
        read_preset_file(tmp_path / "mine.json")
    assert "sys.set_int_max_str_digits" not in str(caught.value)


@pytest.mark.parametrize("kind", ["device", "fifo", "huge"])
def test_a_preset_file_that_is_no_file_or_too_big_is_refused_at_once(tmp_path: Path, kind: str) -> None:
    import os

    from core.common.errors import PrimerError
    from core.store.presets import available_presets

    path = tmp_path / "mine.json"
    if kind == "device":
        path.symlink_to("/dev/zero")  # read whole, it never ends
    elif kind == "fifo":
        os.mkfifo(path)  # opened, it waits for a writer forever
    else:
        path.write_bytes(b" " * (17 * 2**20) + b"{}")
    with pytest.raises(PrimerError, match="cannot be read as a preset file"):
        available_presets(tmp_path)


def test_doctor_repair_puts_a_mistyped_goal_setting_back_to_its_default(run_cli: Run, ws_path: Path) -> None:
    sql(ws_path, "UPDATE goals SET gamma = 'NaN', support_of = x'00ff' WHERE name = 'stable'")
    assert_refused(run_cli("goals"), "row 1 of goals holds", "goal's optional settings back")
    code, out, _ = run_cli("doctor", "--repair")
    assert code == 0 and "gamma back to nothing" in out and "support_of back to nothing" in out, out
    code, out, err = run_cli("goals", "--json")
    assert code == 0, err
    stable = next(g for g in json.loads(out) if g["name"] == "stable")
    assert (stable["gamma"], stable["support_of"]) == (None, None)
    assert list((ws_path / "orphans").glob("rows-*.jsonl"))  # the row as it was, kept aside


def test_a_job_config_too_long_to_be_primers_is_said(run_cli: Run, ws_path: Path) -> None:
    from core.jobs.kinds.goal_primitive import GoalPrimitiveSpec
    from core.jobs.record import create_job
    from core.store.workspace import Workspace

    spec = GoalPrimitiveSpec(primitive="p", goal="stable", disc_version=1, steps=64)
    with Workspace.open(ws_path) as ws:
        job = create_job(ws, spec.kind, "p", spec.to_json(), spec.total())
        with ws.transaction() as db:
            db.execute("UPDATE jobs SET state = 'cancelled' WHERE id = ?", (job.id,))
    big = json.dumps({**spec.to_json(), "big": "x" * 2_000_000})
    sql(ws_path, f"UPDATE jobs SET config = '{big}' WHERE id = {job.id}")
    code, out, err = run_cli("jobs", "--json")
    assert code == 1 and json.loads(out) == [] and "2,000" in err and len(err) < 1000
    assert_refused(run_cli("job", "show", str(job.id)), "more than Primer writes")


def test_goal_set_writes_nothing_while_a_setting_it_leaves_is_damaged(run_cli: Run, ws_path: Path) -> None:
    """Two settings damaged, one mended: refused before anything is written, naming the other and
    how to set it; both mended in one command, it is saved."""
    sql(ws_path, "UPDATE goals SET support_of = 'weird', ignored = 'zz' WHERE name = 'stable'")
    refused_unchanged(
        run_cli,
        ws_path,
        ("goal", "set", "stable", "--support-of", "default"),
        "damaged list of ignored components",
        "primer goal set stable --ignore none",
    )
    refused_unchanged(
        run_cli,
        ws_path,
        ("goal", "set", "stable", "--ignore", "2"),
        "damaged support",
        "--support-of default",
    )
    code, _, err = run_cli("goal", "set", "stable", "--support-of", "default", "--ignore", "none")
    assert code == 0, err
    conn = sqlite3.connect(ws_path / DB_NAME)
    assert conn.execute("SELECT ignored, support_of FROM goals WHERE name = 'stable'").fetchone() == (
        "[]",
        None,
    )
    conn.close()
