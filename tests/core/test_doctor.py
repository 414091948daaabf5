"""`primer doctor`: a sound workspace passes; leftovers are repaired, damage is reported."""

import json
import os
import shutil
import sqlite3
import time
from pathlib import Path

from core.cli import main
from core.learn.primitives import get_primitive, load_policy
from core.store.workspace import DB_NAME, Workspace
from tests.core.hostile import Run, craft_zip

OLD = time.time() - 3600


def _doctor(run_cli: Run, *extra: str) -> tuple[int, dict]:
    code, out, err = run_cli("doctor", "--json", *extra)
    assert "Traceback" not in err
    return code, json.loads(out)


def test_a_sound_workspace_passes(run_cli: Run) -> None:
    code, report = _doctor(run_cli)
    assert code == 0 and report["ok"] and report["checked"] == 6
    code, out, _ = run_cli("doctor")
    assert code == 0 and "no problems" in out


def test_leftovers_are_swept_and_orphans_repaired(run_cli: Run, ws_path: Path) -> None:
    dead = ws_path / "episodes" / ".x.npz.primer-999999999.abcdefgh.tmp"
    dead.write_bytes(b"half")
    os.utime(dead, (OLD, OLD))
    orphan = ws_path / "episodes" / "orphan.npz"
    shutil.copyfile(next((ws_path / "episodes").glob("*.npz")), orphan)
    os.utime(orphan, (OLD, OLD))
    code, report = _doctor(run_cli)
    kinds = {f["kind"]: f for f in report["findings"]}
    assert code == 1 and kinds["leftover"]["repaired"] and not dead.exists()
    assert not kinds["orphan"]["repaired"] and orphan.exists()
    code, report = _doctor(run_cli, "--repair")
    assert code == 0 and report["ok"] and not orphan.exists()
    # Set aside, not deleted: it may be the only copy of a row whose path was changed.
    assert (ws_path / "orphans" / "episodes" / "orphan.npz").read_bytes() == (
        next(p for p in (ws_path / "episodes").glob("*.npz")).read_bytes()
    )
    assert _doctor(run_cli)[1]["ok"]  # what was set aside is no orphan of the folders checked


def test_an_orphan_whose_name_holds_a_newline_is_one_line(run_cli: Run, ws_path: Path) -> None:
    orphan = ws_path / "episodes" / "two\nlines\x1b[2J.npz"
    orphan.write_bytes(b"x")
    os.utime(orphan, (OLD, OLD))
    code, out, _ = run_cli("doctor")
    assert "`primer doctor --repair` fixes" in out  # an orphan is what it fixes
    problems = [line for line in out.splitlines() if "no row refers" in line]
    assert code == 1 and len(problems) == 1 and "two\\nlines\\x1b[2J.npz" in problems[0], out


def test_damage_is_reported_not_guessed_at(run_cli: Run, ws_path: Path) -> None:
    with Workspace.open(ws_path) as ws:
        rel = ws.query("SELECT path FROM episodes WHERE id = 2")[0]["path"]
    (ws_path / rel).write_bytes(b"garbage")
    code, report = _doctor(run_cli, "--repair")
    assert code == 1 and [f["kind"] for f in report["findings"]] == ["damaged"]
    assert (ws_path / rel).read_bytes() == b"garbage"
    (ws_path / DB_NAME).write_bytes((ws_path / DB_NAME).read_bytes()[:5000])
    code, report = _doctor(run_cli)
    assert code == 1 and report["findings"][0]["kind"] == "database"
    assert "recover" in report["findings"][0]["problem"]


def test_old_sb3_zips_are_converted_and_crafted_ones_refused(
    demo_ws: Workspace, demo_ws_path: Path, tmp_path: Path
) -> None:
    for name in ("p1", "p2"):
        d = demo_ws.path(get_primitive(demo_ws, name).path)
        load_policy(demo_ws, name).model.save(tmp_path / f"{name}.zip")
        for f in d.iterdir():
            if f.name != "config.json":
                f.unlink()
        src = tmp_path / f"{name}.zip"
        if name == "p2":
            src = craft_zip(src, tmp_path / "evil.zip", tmp_path / "pwned")
        shutil.copyfile(src, d / "model.zip")
    assert main(["doctor", "--repair", "-w", str(demo_ws_path)]) == 1
    assert (demo_ws.path(get_primitive(demo_ws, "p1").path) / "policy.json").exists()
    assert not (demo_ws.path(get_primitive(demo_ws, "p1").path) / "model.zip").exists()
    assert (demo_ws.path(get_primitive(demo_ws, "p2").path) / "model.zip").exists()
    assert not (tmp_path / "pwned").exists()


def test_rows_referring_to_deleted_rows_are_found_and_repaired(run_cli: Run, ws_path: Path) -> None:
    """Labels of a goal deleted outside Primer would be inherited by the next goal given its id."""
    assert run_cli("label", "stable", "1", "0:1", "--positive")[0] == 0
    conn = sqlite3.connect(ws_path / DB_NAME)  # foreign keys are off unless asked for
    conn.execute("DELETE FROM goals WHERE name = 'stable'")
    conn.commit()
    conn.close()
    code, report = _doctor(run_cli)
    (found,) = [f for f in report["findings"] if "gone" in f["problem"]]
    assert code == 1 and found["problem"].startswith("2 rows of labels refer through goal_id to goals")
    assert "--repair` deletes them" in found["problem"]
    code, report = _doctor(run_cli, "--repair")
    assert code == 0 and report["ok"]
    (aside,) = (ws_path / "orphans").glob("rows-*.jsonl")  # deleted, and kept there: nothing is lost
    kept = [json.loads(line) for line in aside.read_text().splitlines()]
    assert [(k["table"], k["row"]["step"]) for k in kept] == [("labels", 0), ("labels", 1)]
    assert any(f"copied to orphans/{aside.name}, then deleted" in f["problem"] for f in report["findings"])
    assert _doctor(run_cli)[1]["findings"] == []


def test_a_model_folder_no_row_names_is_set_aside(run_cli: Run, ws_path: Path) -> None:
    ghost = ws_path / "models" / "primitives" / "ghost"
    ghost.mkdir(parents=True)
    (ghost / "policy.safetensors").write_bytes(b"x")
    os.utime(ghost, (OLD, OLD))
    code, report = _doctor(run_cli)
    (found,) = report["findings"]
    assert code == 1 and found["kind"] == "orphan" and found["path"] == "models/primitives/ghost"
    code, report = _doctor(run_cli, "--repair")
    assert code == 0 and not ghost.exists()
    assert (ws_path / "orphans" / "models" / "primitives" / "ghost" / "policy.safetensors").exists()
    assert _doctor(run_cli)[1]["ok"]


def test_links_among_the_model_folders_are_named(run_cli: Run, ws_path: Path, tmp_path: Path) -> None:
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (ws_path / "models" / "discriminators" / "stable").mkdir(parents=True)
    (ws_path / "models" / "staging").symlink_to(elsewhere)
    (ws_path / "models" / "discriminators" / "stable" / "v9").symlink_to(elsewhere)
    (ws_path / "models" / "passwd").symlink_to("/etc/passwd")  # beside the model folders, no row's
    code, report = _doctor(run_cli, "--repair")
    links = {f["path"] for f in report["findings"] if f["kind"] == "outside"}
    assert code == 1 and links == {"models/staging", "models/discriminators/stable/v9", "models/passwd"}
    assert (ws_path / "models" / "staging").is_symlink() and list(elsewhere.iterdir()) == []


def test_an_episode_file_gone_or_replaced_by_a_folder_is_reported_with_what_to_do(
    run_cli: Run, ws_path: Path, tmp_path: Path
) -> None:
    """Nothing can rebuild an episode (its actions are only in its file): the report says so and
    how to put it back, and an `export-episode` copy put back passes."""
    copy = tmp_path / "copy.npz"
    assert run_cli("export-episode", "1", "--out", str(copy))[0] == 0
    with Workspace.open(ws_path) as ws:
        rel = ws.query("SELECT path FROM episodes WHERE id = 1")[0]["path"]
    file = ws_path / rel
    file.unlink()
    for kind in ("missing", "damaged"):
        for repair in ((), ("--repair",)):
            code, report = _doctor(run_cli, *repair)
            (found,) = [f for f in report["findings"] if f["path"] == rel]
            assert code == 1 and found["kind"] == kind and not found["repaired"], found
            assert "nothing can rebuild it" in found["problem"] and "export-episode" in found["problem"]
        if kind == "missing":
            file.mkdir()  # the second round: a folder where the file was
    file.rmdir()
    shutil.copyfile(copy, file)
    assert _doctor(run_cli)[0] == 0
