"""A goal keeps its own settings (what it ignores, whose range its discriminator trusts, its
primitive's absorbing end and discount), proposed by a preset of its name, and every path that
trains on the goal uses them."""

import json
import sqlite3
from collections.abc import Callable
from pathlib import Path

import pytest

from core.common.errors import PrimerError
from core.jobs import cancel_job
from core.jobs.kinds.discriminator import discriminator_spec, submit_discriminator
from core.store.goals import add_goal, add_goal_from_preset, get_goal, set_goal_settings
from core.store.presets import load_preset, matching_preset
from core.store.workspace import Workspace

Run = Callable[..., tuple[int, str, str]]


def test_presets_carry_the_case_studys_settings() -> None:
    stable, left, off = (load_preset(f"lunarlander:{g}") for g in ("stable", "left", "off"))
    assert (stable.ignore, stable.absorbing) == ((0, 1), None)
    assert (left.ignore, left.absorbing, left.support_of, left.gamma) == ((0, 1), True, "positives", 0.99)
    assert (stable.support_of, stable.gamma, off.support_of, off.gamma) == (None, None, None, None)
    assert (off.ignore, off.absorbing, off.features) == ((), None, "obs+action")
    assert matching_preset("LunarLander-v3", "right") == load_preset("lunarlander:right")
    assert matching_preset("CartPole-v1", "right") is None  # a preset only for its own env
    assert matching_preset("LunarLander-v3", "hover") is None


@pytest.mark.parametrize(
    "extra, message",
    [
        ({"ignore": [-1]}, "ignore"),
        ({"ignore": "0"}, "ignore"),
        ({"absorbing": "yes"}, "absorbing"),
        ({"support_of": "everything"}, "support"),
        ({"gamma": 0}, "gamma"),
        ({"gamma": "0.99"}, "gamma"),
        ({"gamma": 1.5}, "gamma"),
        ({"horizon": 10}, "optionally"),
    ],
)
def test_bad_settings_in_a_preset_are_refused(tmp_path: Path, extra: dict[str, object], message: str) -> None:
    spec = {"features": "obs", "description": "d", "all": [{"obs": 0, "lt": 1}], **extra}
    (tmp_path / "mine.json").write_text(json.dumps({"env_id": "CartPole-v1", "goals": {"g": spec}}))
    with pytest.raises(PrimerError, match=message):
        load_preset("mine:g", tmp_path)


def test_a_goal_from_a_preset_keeps_its_settings(ws: Workspace) -> None:
    goal = add_goal_from_preset(ws, "left", "lunarlander:left")
    assert (goal.ignore, goal.absorbing, goal.absorbing_end, goal.preset) == (
        (0, 1),
        True,
        True,
        "lunarlander:left",
    )
    assert goal.settings_text() == "ignores 0,1 · absorbing end · support: positives · gamma 0.99"
    assert get_goal(ws, "off").absorbing_end and get_goal(ws, "stable").settings_text() == "-"
    goal = set_goal_settings(ws, "left", ignore=(3, 0, 3), absorbing=None)
    assert (goal.ignore, goal.absorbing, goal.absorbing_end) == ((0, 3), None, False)
    for bad in ((8,), (0, 1, 2, 3, 4, 5, 6, 7), (True,)):
        with pytest.raises(PrimerError, match=r"observation|every"):
            set_goal_settings(ws, "left", ignore=bad)
    with pytest.raises(PrimerError, match="absorbing"):
        set_goal_settings(ws, "left", absorbing="yes")  # type: ignore[arg-type]
    assert get_goal(ws, "left").ignore == (0, 3)  # a refused change changes nothing
    with pytest.raises(PrimerError, match="already exists"):
        add_goal_from_preset(ws, "left", "lunarlander:right")
    assert add_goal(ws, "bare").settings_text() == "-"
    goal = set_goal_settings(ws, "bare", support_of="positives", gamma=0.95)
    assert (goal.support_of, goal.gamma, goal.settings_text()) == (
        "positives",
        0.95,
        "support: positives · gamma 0.95",
    )
    for field, bad in (("support_of", "all"), ("gamma", 0.0), ("gamma", float("nan")), ("gamma", True)):
        with pytest.raises(PrimerError, match=field.split("_")[0]):
            set_goal_settings(ws, "bare", **{field: bad})
    goal = set_goal_settings(ws, "bare", support_of=None, gamma=None)
    assert (goal.support_of, goal.gamma, goal.settings_text()) == (None, None, "-")


def test_discriminator_and_primitive_jobs_take_the_goals_settings(trained: Workspace) -> None:
    from dataclasses import replace

    from core.jobs.kinds.goal_primitive import goal_primitive_spec, submit_goal_primitive

    ws = trained
    set_goal_settings(ws, "stable", ignore=(0, 1), absorbing=True)
    job = submit_discriminator(ws, discriminator_spec(ws, "stable"))
    assert job.config["discriminator"]["ignore"] == [0, 1]
    cancel_job(ws, job.id)
    spec = discriminator_spec(ws, "stable")
    job = submit_discriminator(ws, replace(spec, discriminator=replace(spec.discriminator, ignore=())))
    assert job.config["discriminator"]["ignore"] == []
    cancel_job(ws, job.id)
    job = submit_goal_primitive(ws, replace(goal_primitive_spec(ws, "p", "stable", 64), candidates=1))
    assert job.config["ppo"]["absorbing"] is True
    cancel_job(ws, job.id)
    q = goal_primitive_spec(ws, "q", "stable", 64)
    job = submit_goal_primitive(ws, replace(q, ppo=replace(q.ppo, absorbing=False), candidates=1))
    assert job.config["ppo"]["absorbing"] is False
    cancel_job(ws, job.id)
    assert discriminator_spec(ws, "stable").discriminator.support_of == "labels"
    assert goal_primitive_spec(ws, "q", "stable", 64).ppo.gamma == 0.999  # PPO's own
    set_goal_settings(ws, "stable", support_of="positives", gamma=0.99)
    job = submit_discriminator(ws, discriminator_spec(ws, "stable"))
    assert job.config["discriminator"]["support_of"] == "positives"
    cancel_job(ws, job.id)
    job = submit_goal_primitive(ws, replace(goal_primitive_spec(ws, "r", "stable", 64), candidates=1))
    assert job.config["ppo"]["gamma"] == 0.99
    cancel_job(ws, job.id)


def test_cli_training_takes_the_goals_support_and_gamma_unless_a_flag_says(
    trained: Workspace, run_cli: Run
) -> None:
    set_goal_settings(trained, "stable", support_of="positives", gamma=0.99)
    code, out, _ = run_cli("train-discriminator", "stable", "--json")
    assert code == 0 and json.loads(out)["config"]["support_of"] == "positives"
    code, out, _ = run_cli("train-discriminator", "stable", "--support-of", "labels", "--json")
    assert code == 0 and json.loads(out)["config"]["support_of"] == "labels"
    args = ("train-primitive", "p", "--goal", "stable", "--steps", "64", "--json")
    code, out, _ = run_cli(*args)
    assert code == 0 and json.loads(out)["config"]["ppo"]["gamma"] == 0.99
    run_cli("job", "cancel", str(json.loads(out)["id"]))
    code, out, _ = run_cli(*args[:1], "q", *args[2:], "--ppo", "gamma=0.9")
    assert code == 0 and json.loads(out)["config"]["ppo"]["gamma"] == 0.9


def test_cli_goal_add_proposes_the_preset_and_set_changes_it(run_cli: Run) -> None:
    code, out, _ = run_cli("goal", "add", "left")
    assert code == 0 and "preset lunarlander:left" in out
    assert "ignores 0,1 · absorbing end · support: positives · gamma 0.99" in out
    code, out, _ = run_cli("goal", "add", "right", "--no-preset", "--ignore", "0,1", "--json")
    right = json.loads(out)
    assert code == 0 and (right["ignore"], right["absorbing"], right["preset"]) == ([0, 1], None, None)
    code, out, _ = run_cli("goal", "add", "drop", "--preset", "lunarlander:off", "--no-absorbing", "--json")
    drop = json.loads(out)
    assert (drop["features"], drop["absorbing"]) == ("obs+action", False)
    code, _, err = run_cli("goal", "add", "up", "--ignore", "0,9")
    assert code == 2 and "0..7" in err and "Traceback" not in err
    assert run_cli("goal", "set", "left", "--ignore", "none", "--absorbing", "default")[0] == 0
    code, out, _ = run_cli("goals")
    assert code == 0 and "settings" in out and "ignores 0,1" in out
    code, out, _ = run_cli("goals", "--json")
    assert {g["name"]: (g["ignore"], g["absorbing"]) for g in json.loads(out)}["left"] == ([], None)
    code, _, err = run_cli("goal", "set", "left")
    assert code == 2 and "nothing to change" in err
    code, out, _ = run_cli("goal", "set", "left", "--support-of", "default", "--gamma", "default", "--json")
    assert code == 0 and (json.loads(out)["support_of"], json.loads(out)["gamma"]) == (None, None)
    code, out, _ = run_cli("goal", "add", "up", "--gamma", "0.95", "--support-of", "positives", "--json")
    assert code == 0 and (json.loads(out)["support_of"], json.loads(out)["gamma"]) == ("positives", 0.95)
    for bad in ("nan", "1.5", "0", "0x1", "١"):
        code, _, err = run_cli("goal", "set", "up", "--gamma", bad)
        assert code == 2 and "gamma" in err and "Traceback" not in err
    assert get_goal_json(run_cli, "up")["gamma"] == 0.95  # a refused change changes nothing


def get_goal_json(run_cli: Run, name: str) -> dict[str, object]:
    goals: list[dict[str, object]] = json.loads(run_cli("goals", "--json")[1])
    return next(g for g in goals if g["name"] == name)


def test_cli_label_auto_follows_suggestions_by_the_goals_preset(run_cli: Run) -> None:
    code, _, err = run_cli("label-auto", "stable", "--count", "30")
    assert code == 2 and "no preset" in err  # the template's `stable` was made bare
    assert run_cli("goal", "add", "left")[0] == 0
    code, out, _ = run_cli("label-auto", "left", "--count", "50", "--start", "20", "--per-round", "15")
    assert code == 0 and "lunarlander:left" in out and "rounds of suggestions" in out
    code, out, _ = run_cli(
        "label-auto", "stable", "--preset", "lunarlander:stable", "--count", "30", "--random"
    )
    assert code == 0 and "suggestions" not in out
    code, _, err = run_cli("label-auto", "left", "--count", "5", "--random", "--suggested")
    assert code == 2 and "give one" in err
    code, _, err = run_cli("label-auto", "left", "--count", "5", "--uniform", "--random")
    assert code == 2 and "give one" in err
    code, out, _ = run_cli("label-auto", "left", "--count", "5", "--uniform", "--json")
    assert code == 0 and json.loads(out)["total"] == 5 and "rounds" not in json.loads(out)


def test_a_workspace_from_before_settings_takes_them_from_what_it_trained(ws_path: Path) -> None:
    with Workspace.open(ws_path) as ws:
        goal_id = get_goal(ws, "stable").id
    db = sqlite3.connect(ws_path / "primer.sqlite")
    db.execute("ALTER TABLE goals DROP COLUMN ignored")
    db.execute("ALTER TABLE goals DROP COLUMN absorbing")
    db.execute("ALTER TABLE goals DROP COLUMN support_of")
    db.execute("ALTER TABLE goals DROP COLUMN gamma")
    db.execute("ALTER TABLE demonstrations RENAME COLUMN success TO landed")  # as at version 4
    db.execute("ALTER TABLE jobs DROP COLUMN backend")
    db.execute("ALTER TABLE jobs DROP COLUMN place")
    db.executemany(
        "INSERT INTO discriminators (goal_id, version, path, config, metrics, created_at)"
        " VALUES (?,?,?,?,?,0)",
        [(goal_id, 1, "a", '{"ignore": [0]}', "{}"), (goal_id, 2, "b", '{"ignore": [0, 1]}', "{}")],
    )
    db.execute(
        "INSERT INTO primitives (name, kind, goal_id, path, config, steps, seconds, created_at)"
        " VALUES ('stabilize', 'goal', ?, 'p', '{\"ppo\": {\"absorbing\": true}}', 0, 0, 0)",
        (goal_id,),
    )
    db.execute("UPDATE meta SET value = '4' WHERE key = 'schema_version'")
    db.commit()
    db.close()
    with Workspace.open(ws_path) as ws:
        assert get_goal(ws, "stable").ignore == (0, 1)  # the latest version's
        assert get_goal(ws, "stable").absorbing is True  # as its primitive was trained
        assert get_goal(ws, "off").ignore == () and get_goal(ws, "off").absorbing is None
        assert (get_goal(ws, "off").support_of, get_goal(ws, "off").gamma) == (None, None)
        with ws.transaction() as t:
            t.execute("UPDATE goals SET ignored = '[\"x\"]' WHERE name = 'off'")
        with pytest.raises(PrimerError, match="damaged"):
            get_goal(ws, "off")
        for column, bad in (("support_of", "'all'"), ("gamma", "'x'"), ("gamma", "2.0")):
            with ws.transaction() as t:  # edited by hand
                t.execute(f"UPDATE goals SET {column} = {bad} WHERE name = 'stable'")
            with pytest.raises(PrimerError, match=f"stable.*damaged {column.split('_')[0]}"):
                get_goal(ws, "stable")
            with ws.transaction() as t:
                t.execute(f"UPDATE goals SET {column} = NULL WHERE name = 'stable'")


def test_ignored_components_are_read_and_shown_as_ranges(ws: Workspace) -> None:
    """A goal of a large observation that depends on a few components: typed and shown as ranges,
    which read back as the same list."""
    from core.common.lists import index_items, index_ranges
    from core.store.goals import parse_ignore

    assert parse_ignore("0-2, 5,6", 8) == (0, 1, 2, 5, 6)
    assert index_ranges([0, 1, 2, 5, 6]) == "0-2,5,6" and index_ranges([0, 1]) == "0,1"
    for text in ("0-191,193,194,196-212", "7", "0,2-4"):
        assert index_ranges(index_items(text.split(","), 4096, "components")) == text
    for bad in ("0-", "-2", "0-٣", "1_0"):
        with pytest.raises(PrimerError, match="indices like 0,1 or 0-191"):
            parse_ignore(bad, 8)
    with pytest.raises(PrimerError, match=r"the range '3-1' runs backwards \(write 1-3\)"):
        parse_ignore("3-1", 8)
    with pytest.raises(PrimerError, match="name 2 twice"):
        parse_ignore("0-3,2", 8)
    # A range typed over and over is refused by its total, before any of it is counted twice.
    with pytest.raises(PrimerError, match="more than the 4096 there can be"):
        parse_ignore(",".join(["0-4095"] * 100), 0)
    with pytest.raises(PrimerError, match=r"9 is past the last one \(they run 0\.\.7\)"):
        parse_ignore("0-9", 8)
    set_goal_settings(ws, "stable", ignore=parse_ignore("0-3", 8))
    assert get_goal(ws, "stable").settings_text().startswith("ignores 0-3")


def test_a_stored_ignore_list_outside_the_observation_is_named_where_it_would_be_used(
    run_cli: Callable[..., tuple[int, str, str]], ws_path: Path
) -> None:
    """A list edited to name components the env lacks, every component, or one twice: named by
    doctor and by every command that would use it, with how to mend it; goal set writes nothing
    until it is mended."""
    for stored in ("[9, 4000]", "[0, 1, 2, 3, 4, 5, 6, 7]", "[0, 0]"):
        db = sqlite3.connect(ws_path / "primer.sqlite")
        db.execute("UPDATE goals SET ignored = ? WHERE name = 'stable'", (stored,))
        db.commit()
        db.close()
        code, out, _ = run_cli("doctor")
        assert code == 1 and "goal 'stable' has a damaged list of ignored components" in out, out
        for args in (("goal", "set", "stable", "--absorbing", "on"), ("train-discriminator", "stable")):
            code, _, err = run_cli(*args)
            assert code == 2 and "primer goal set stable --ignore none" in err and "Traceback" not in err, err
        code, out, err = run_cli("goals")  # said to be damaged, the other goals listed
        assert code == 1 and "off" in out and "primer goal set stable --ignore none" in err, err
        code, _, err = run_cli("goal", "set", "stable", "--ignore", "none")
        assert code == 0, err
