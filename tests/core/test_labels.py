import json
from pathlib import Path
from typing import Any

import pytest

from core.common.errors import PrimerError
from core.store.goals import add_goal, list_goals
from core.store.labels import (
    export_labels,
    import_labels,
    label_counts,
    list_labels,
    parse_steps,
    restore_labels,
    set_labels,
)
from core.store.workspace import Workspace


def test_parse_steps() -> None:
    assert parse_steps("4") == (4, 4)
    assert parse_steps("3:7") == (3, 7)
    for bad in ("x", "5:2", "-1", "1:y"):
        with pytest.raises(PrimerError):
            parse_steps(bad)


def test_label_relabel_unlabel(ws: Workspace) -> None:
    set_labels(ws, "stable", 1, [3, 4, 5], True)
    change = set_labels(ws, "stable", 1, [5], False)
    assert {k: v[:2] for k, v in change.before.items() if v} == {5: (True, "person")}
    labs = {(lab.step, lab.positive) for lab in list_labels(ws, "stable")}
    assert labs == {(3, True), (4, True), (5, False)}
    set_labels(ws, "stable", 1, [4], None)
    assert label_counts(ws, "stable") == {"positive": 1, "negative": 1, "total": 2, "damaged": 0}


def test_undo_restores_exactly(ws: Workspace) -> None:
    set_labels(ws, "stable", 2, [1], False, source="preset:x")
    change = set_labels(ws, "stable", 2, [0, 1, 2], True)
    assert restore_labels(ws, "stable", 2, change) == change.before
    assert [(lab.step, lab.positive, lab.source) for lab in list_labels(ws, "stable")] == [
        (1, False, "preset:x")
    ]


def test_undo_leaves_what_another_labeller_wrote_since(ws: Workspace) -> None:
    set_labels(ws, "stable", 2, [1], False, source="preset:x")
    change = set_labels(ws, "stable", 2, [0, 1, 2, 3], True)
    set_labels(ws, "stable", 2, [1], False)  # another program, after the change
    set_labels(ws, "stable", 2, [2], None)
    assert restore_labels(ws, "stable", 2, change) == {0: None, 3: None}
    assert [(lab.step, lab.positive, lab.source) for lab in list_labels(ws, "stable")] == [
        (1, False, "person")
    ]
    removal = set_labels(ws, "stable", 2, [1], None)
    set_labels(ws, "stable", 2, [1], True)  # labelled again since it was removed
    assert restore_labels(ws, "stable", 2, removal) == {}
    assert [(lab.step, lab.positive) for lab in list_labels(ws, "stable")] == [(1, True)]


def test_an_episode_recorded_under_the_id_of_a_removed_one_gets_no_label_nor_undo(ws: Workspace) -> None:
    uid = ws.query("SELECT uid FROM episodes WHERE id = 2")[0][0]
    change = set_labels(ws, "stable", 2, [0, 1], True, uid=uid)
    assert change.episode_uid == uid
    with ws.transaction() as db:  # removed by another program, and another recorded as id 2
        db.execute("UPDATE episodes SET uid = 'f' || uid WHERE id = 2")
    with pytest.raises(PrimerError, match=r"episode 2 is no longer the episode shown.*nothing is labelled"):
        set_labels(ws, "stable", 2, [3], True, uid=uid)
    with pytest.raises(PrimerError, match=r"episode 2 is no longer the episode labelled.*nothing is undone"):
        restore_labels(ws, "stable", 2, change)
    assert [(lab.step, lab.positive) for lab in list_labels(ws, "stable")] == [(0, True), (1, True)]


def test_steps_are_checked_against_the_episode_and_goal(ws: Workspace) -> None:
    length = ws.query("SELECT length FROM episodes WHERE id = 1")[0][0]
    set_labels(ws, "stable", 1, [length], True)  # the last frame has an observation
    with pytest.raises(PrimerError, match="cannot be labelled for 'off'"):
        set_labels(ws, "off", 1, [length], True)  # but no action
    with pytest.raises(PrimerError, match="cannot be labelled"):
        set_labels(ws, "stable", 1, [length + 1], True)
    with pytest.raises(PrimerError, match="no goal 'nope'"):
        set_labels(ws, "nope", 1, [0], True)
    with pytest.raises(PrimerError, match="no episode 42"):
        set_labels(ws, "stable", 42, [0], True)


def test_goal_names_and_features(ws: Workspace) -> None:
    with pytest.raises(PrimerError, match="already exists"):
        add_goal(ws, "stable")
    for bad in ("1abc", "has space", "import", ""):
        with pytest.raises(PrimerError):
            add_goal(ws, bad)
    with pytest.raises(PrimerError, match="features"):
        add_goal(ws, "x", features="pixels")
    assert [g.name for g in list_goals(ws)] == ["stable", "off"]


def test_export_import_roundtrip(ws: Workspace, tmp_path: Path) -> None:
    set_labels(ws, "stable", 1, [1, 2], True)
    set_labels(ws, "stable", 3, [0], False)
    out = tmp_path / "l.jsonl"
    assert export_labels(ws, "stable", out) == 3
    rows = [json.loads(line) for line in out.read_text().splitlines()]
    assert rows[0]["goal"] == "stable" and rows[0]["positive"] is True
    set_labels(ws, "stable", 1, [1, 2], None)
    set_labels(ws, "stable", 3, [0], None)
    assert import_labels(ws, out) == 3
    assert label_counts(ws, "stable")["total"] == 3


def test_import_is_all_or_nothing_with_line_numbers(ws: Workspace, tmp_path: Path) -> None:
    good = {"goal": "stable", "episode": 1, "step": 1, "positive": True}
    cases = {
        "not valid JSON": "{",
        "missing field 'positive'": json.dumps({"goal": "stable", "episode": 1, "step": 1}),
        "'step' must be an integer": json.dumps({**good, "step": "1"}),
        "'positive' must be bool": json.dumps({**good, "positive": 1}),
        "no goal 'ghost'": json.dumps({**good, "goal": "ghost"}),
        "no episode 77": json.dumps({**good, "episode": 77}),
        "outside episode": json.dumps({**good, "step": 100000}),
    }
    for message, bad_line in cases.items():
        path = tmp_path / "in.jsonl"
        path.write_text(json.dumps(good) + "\n\n" + bad_line + "\n")
        with pytest.raises(PrimerError, match=f"in.jsonl:3: .*{message}"):
            import_labels(ws, path)
        assert label_counts(ws, "stable")["total"] == 0


def test_import_refuses_labels_of_another_episode_or_env(ws: Workspace, tmp_path: Path) -> None:
    """An exported label names its episode's uid and env: a file from another workspace, whose
    episode 1 is a different episode, attaches nothing."""
    set_labels(ws, "stable", 1, [1], True)
    out = tmp_path / "l.jsonl"
    export_labels(ws, "stable", out)
    row = json.loads(out.read_text())
    uid = ws.query("SELECT uid FROM episodes WHERE id = 1")[0][0]
    assert row["episode_uid"] == uid and row["env_id"] == ws.env_id
    set_labels(ws, "stable", 1, [1], None)
    cases = {
        "not the episode the label was given on": {**row, "episode_uid": "0" * 32},
        "is of env 'Other-v0'": {**row, "env_id": "Other-v0"},
        "unknown field 'color'": {**row, "color": "red"},
        "'episode_uid' must be a short printable string": {**row, "episode_uid": "\x1b[2J"},
    }
    for message, bad in cases.items():
        out.write_text(json.dumps(bad) + "\n")
        with pytest.raises(PrimerError, match=message):
            import_labels(ws, out)
        assert label_counts(ws, "stable")["total"] == 0
    hand_written = {k: row[k] for k in ("goal", "episode", "step", "positive")}
    out.write_text(json.dumps(hand_written) + "\n")
    assert import_labels(ws, out) == 1


def test_an_import_stops_at_its_first_bad_line(ws: Workspace, tmp_path: Path) -> None:
    good = {"goal": "stable", "episode": 1, "step": 1, "positive": True}
    path = tmp_path / "in.jsonl"
    path.write_text(json.dumps(good) + "\n" + json.dumps({**good, "goal": "ghost"}) + "\n{\n")
    with pytest.raises(PrimerError, match=r"in.jsonl:2: .*no goal 'ghost'"):
        import_labels(ws, path)


def test_an_import_that_adds_nothing_says_why(ws: Workspace, run_cli: Any, tmp_path: Path) -> None:
    set_labels(ws, "stable", 1, [1], True)
    out = tmp_path / "l.jsonl"
    export_labels(ws, "stable", out)
    code, said, err = run_cli("labels", "import", str(out))
    assert code == 0 and "imported 0 labels" in said and "has every label in it already" in said, err
    (tmp_path / "empty.jsonl").write_text("\n")
    code, said, err = run_cli("labels", "import", str(tmp_path / "empty.jsonl"))
    assert code == 2 and "no labels in the file" in err


def test_label_rows_no_labelling_could_make_are_named_and_not_counted(
    ws: Workspace, ws_path: Path, run_cli: Any
) -> None:
    import sqlite3

    set_labels(ws, "stable", 1, [0, 1], True)
    conn = sqlite3.connect(ws_path / "primer.sqlite")
    conn.execute("PRAGMA ignore_check_constraints = 1")  # as another program may
    conn.execute("PRAGMA foreign_keys = 0")
    with conn:
        goal = conn.execute("SELECT id FROM goals WHERE name = 'stable'").fetchone()[0]
        for step, positive in ((100_000, 1), (-3, 0), (5, 7), (6, "yes")):
            conn.execute("INSERT INTO labels VALUES (?, 1, ?, ?, 'x', 1.0)", (goal, step, positive))
        conn.execute("INSERT INTO labels VALUES (?, 999, 0, 1, 'x', 1.0)", (goal,))  # no episode 999
        conn.execute("UPDATE episodes SET env_id = 'CartPole-v1' WHERE id = 2")  # another env's
        conn.execute("INSERT INTO labels VALUES (?, 2, 0, 1, 'x', 1.0)", (goal,))
    conn.close()
    problems: list[str] = []
    assert [(lab.step, lab.positive) for lab in list_labels(ws, "stable", 1, problems)] == [
        (0, True),
        (1, True),
    ]
    assert len(problems) == 4 and all("a label of goal 'stable'" in p for p in problems)
    assert label_counts(ws, "stable") == {"positive": 2, "negative": 0, "total": 2, "damaged": 6}
    problems = []
    assert len(list_labels(ws, "stable", problems=problems)) == 2
    assert len(problems) == 6
    assert any("is not in primer.sqlite" in p for p in problems) and any("another env" in p for p in problems)
    # Every listing says them and lists the rest, exit 1; the effort counts only the sound.
    # (The rows breaking the table's own check make the open refuse the workspace.)
    conn = sqlite3.connect(ws_path / "primer.sqlite")
    with conn:
        conn.execute("DELETE FROM labels WHERE positive NOT IN (0, 1)")
    conn.close()
    code, out, err = run_cli("labels", "stable")
    assert code == 1 and len(err.strip().splitlines()) == 4 and out.count("person") == 2, (out, err)
    code, out, err = run_cli("goals")
    assert code == 1 and "4 label rows" in err and "stable" in out, (out, err)
    code, out, _ = run_cli("effort", "--json")
    assert code == 0 and json.loads(out)["labels"] == {"stable": {"person": 2}}, out
    code, out, _ = run_cli("doctor")
    assert code == 1 and "is not in primer.sqlite" in out and "another env" in out, out
    # They count nowhere, training neither: a discriminator trains on the rest, and says so.
    set_labels(ws, "stable", 1, range(2, 8), True)
    set_labels(ws, "stable", 3, range(0, 8), False)
    code, out, err = run_cli("train-discriminator", "stable", "--json")
    assert code == 0 and "4 label rows" in err, err
    assert json.loads(out)["metrics"]["n_train"] + json.loads(out)["metrics"]["n_holdout"] == 16, out


def test_labels_of_a_damaged_episode_row_blame_that_row(ws: Workspace, run_cli: Any) -> None:
    """Following the message must not remove labels that are as Primer wrote them."""
    set_labels(ws, "stable", 2, [3, 4], True)
    set_labels(ws, "stable", 1, [0], True)
    with ws.transaction() as db:
        db.execute("UPDATE episodes SET length = -5 WHERE id = 2")
    code, out, err = run_cli("labels", "stable")
    assert code == 1 and "      1     0  +" in out and "remove the row" not in err
    assert err.count("its episode's row is damaged") == 2 and "not the label" in err
    with ws.transaction() as db:
        db.execute("UPDATE episodes SET length = 3 WHERE id = 2")
    code, out, err = run_cli("labels", "stable")
    assert code == 1 and "step 4" in err and "outside its episode (steps 0..3)" in err
