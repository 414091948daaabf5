"""The CLI's commands, their --json shapes, and its errors (exit 2, one line, no traceback)."""

import json
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

Run = Callable[..., tuple[int, str, str]]


def test_episodes_json_shape(run_cli: Run) -> None:
    code, out, _ = run_cli("episodes", "--json")
    rows = json.loads(out)
    assert code == 0 and len(rows) == 6
    assert {"id", "env_id", "seed", "length", "return", "source"} <= set(rows[0])


def test_record_json(run_cli: Run) -> None:
    code, out, _ = run_cli("record", "--episodes", "2", "--seed", "7", "--json")
    rows = json.loads(out)
    assert code == 0 and [r["seed"] for r in rows] == [7, 8]
    code, out, _ = run_cli("record", "--episodes", "1")
    assert code == 0 and "recorded 1 episode (" in out


def test_goal_label_flow_json(run_cli: Run, tmp_path: Path) -> None:
    assert run_cli("goal", "add", "left", "--description", "fly left")[0] == 0
    code, out, _ = run_cli("goals", "--json")
    goals = {g["name"]: g for g in json.loads(out)}
    assert goals["left"]["features"] == "obs" and goals["left"]["labels"]["total"] == 0
    assert run_cli("label", "left", "1", "2:4", "--positive")[0] == 0
    assert run_cli("label", "left", "1", "3", "--negative")[0] == 0
    assert run_cli("unlabel", "left", "1", "2")[0] == 0
    code, out, _ = run_cli("labels", "left", "--json")
    labels = json.loads(out)
    assert [(r["episode"], r["step"], r["positive"], r["source"]) for r in labels] == [
        (1, 3, False, "person"),
        (1, 4, True, "person"),
    ]
    f = tmp_path / "l.jsonl"
    assert run_cli("labels", "left", "--export", str(f))[0] == 0
    assert run_cli("unlabel", "left", "1", "0:10")[0] == 0
    code, out, _ = run_cli("labels", "import", str(f), "--json")
    assert code == 0 and json.loads(out) == {"imported": 2}


def test_label_auto_and_effort_json(run_cli: Run) -> None:
    code, out, _ = run_cli(
        "label-auto", "stable", "--preset", "lunarlander:stable", "--count", "40", "--json"
    )
    assert code == 0 and json.loads(out)["total"] == 40
    run_cli("label", "stable", "2", "0", "--positive")
    code, out, _ = run_cli("effort", "--json")
    assert json.loads(out)["human_labels"] == 1


def test_frame_and_episode_files(run_cli: Run, tmp_path: Path) -> None:
    png = tmp_path / "f.png"
    code, out, _ = run_cli("frame", "1", "3", "--out", str(png), "--json")
    assert code == 0 and json.loads(out)["out"] == str(png) and png.stat().st_size > 0
    ep = tmp_path / "ep.npz"
    assert run_cli("export-episode", "2", "--out", str(ep))[0] == 0
    with np.load(ep, allow_pickle=False) as data:
        assert len(data["observations"]) == len(data["actions"]) + 1
    code, _, err = run_cli("import-episode", str(ep), "--json")
    assert code == 2 and "already stored as episode 2; nothing was imported" in err
    from core.cli import main

    assert main(["init", "--env", "LunarLander-v3", "-w", str(tmp_path / "other")]) == 0
    assert main(["import-episode", str(ep), "--json", "-w", str(tmp_path / "other")]) == 0


def test_errors_are_one_line_exit_2(run_cli: Run, tmp_path: Path) -> None:
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"goal": "stable", "episode": 1, "step": 0, "positive": true}\nnot json\n')
    cases = [
        (("episode", "99"), "no episode 99"),
        (("frame", "99", "0", "--out", str(tmp_path / "x.png")), "no episode 99"),
        (("labels", "import", str(bad)), "bad.jsonl:2"),
        (("labels", "import", str(tmp_path / "missing.jsonl")), "no such file"),
        (("label", "stable", "1", "5:2", "--positive"), "bad step range"),
        (("label-auto", "stable", "--preset", "lunarlander:nope", "--count", "5"), "no preset"),
        (("record", "--episodes", "1", "--policy", "genius"), "no primitive 'genius'"),
        (("goal", "add", "stable"), "already exists"),
    ]
    for args, message in cases:
        code, _, err = run_cli(*args)
        assert code == 2, args
        assert message in err and err.count("\n") == 1 and "Traceback" not in err, (args, err)


def _primer(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "core", *args], capture_output=True, text=True, timeout=120)


def test_bad_env_id_in_a_real_process(tmp_path: Path) -> None:
    r = _primer("init", "--env", "LunarLandr-v3", "-w", str(tmp_path / "w"))
    assert r.returncode == 2
    assert "LunarLander-v3" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "w").exists()
    r = _primer("episodes", "-w", str(tmp_path / "nowhere"))
    assert r.returncode == 2 and "primer init" in r.stderr


def test_workspace_from_environment(tmp_path: Path) -> None:
    import os

    env = {**os.environ, "PRIMER_WORKSPACE": str(tmp_path / "envws")}
    r = subprocess.run(
        [sys.executable, "-m", "core", "init", "--env", "CartPole-v1", "--json"],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["workspace"] == str(tmp_path / "envws")


def test_a_discriminator_without_labels_is_refused_before_a_job(run_cli: Run) -> None:
    code, _, err = run_cli("train-discriminator", "off")
    assert code == 2 and "label at least" in err and len(err.strip().splitlines()) == 1
    code, out, _ = run_cli("jobs", "--json")
    assert code == 0 and json.loads(out) == []


def test_numbers_out_of_range_name_their_bound_and_its_reason(run_cli: Run) -> None:
    for args, words in (
        (("train-primitive", "x", "--goal", "stable", "--steps", "-5"), "from 1 to 1,000,000,000 ("),
        (("train-primitive", "x", "--goal", "stable", "--steps", str(2**62 - 1)), "week of PPO"),
        (("eval", "x", "--episodes", "1000000000"), "one env each"),
        (("record", "--episodes", "1000000"), "stored in the workspace"),
        (("suggest", "stable", "--count", "0"), "--count must be from 1 to 10,000 ("),
        (("demo", "--scripted", "lunarlander:land", "--depth", "40"), "from 1 to 4 ("),
        (("train-reward", "r", "--members", str(2**40)), "run on every step"),
        (("casestudy", "lunarlander", "--set", "task_steps=1000000000000"), "week of PPO"),
        (("casestudy", "lunarlander", "--set", "demonstrations=5000"), "stored with its comparisons"),
        (("casestudy", "lunarlander", "--set", "judge_pairs=-1"), "a person's answer"),
        (("frame", "1", "0", "--out", "f.png", "--width", "-3"), "--width must be from 1 to 8,192 (pixels)"),
        (("record", "--episodes", "\u0661"), "invalid whole number value"),  # an Arabic-Indic one
        (("label", "stable", "1", "\u0661", "--positive"), "in whole numbers"),
    ):
        code, _, err = run_cli(*args)
        assert code == 2 and words in err and "Traceback" not in err, (args, err)


def test_a_stored_reward_config_out_of_bounds_is_refused() -> None:
    from core.common.errors import PrimerError
    from core.learn.reward_model import RewardConfig

    for raw, words in (
        ({"members": 2**40}, "members must be from 1 to 32"),
        ({"hidden": [64, "x"]}, "hidden must be a whole number, not 'x'"),
        ({"hidden": 5}, "hidden must be a list, not 5"),
        ({"hidden": [64] * 9}, "1 to 8 sizes"),
        ({"sources": [["demo"]]}, r"sources must be str, not \['demo'\]"),
        ({"sources": ["nowhere"]}, "sources must be among"),
        ({"hiden": [64]}, "unknown setting hiden"),
        ({"noise": float("nan")}, "noise must be a number from 0"),
        ({"epochs": True}, "epochs must be a whole number, not True"),
        ({"epochs": 0}, "epochs must be from 1"),
        ([1], "not a JSON object"),
    ):
        with pytest.raises(PrimerError, match=words):
            RewardConfig.from_json(raw)  # type: ignore[arg-type]
    assert RewardConfig.from_json(RewardConfig().to_json()) == RewardConfig()


def test_a_stored_job_spec_out_of_bounds_is_refused_when_read_back() -> None:
    from core.common.errors import PrimerError
    from core.jobs.kinds.goal_primitive import GoalPrimitiveSpec

    raw = {"primitive": "p", "goal": "stable", "disc_version": 1, "steps": 2**62, "cpus": 1}
    with pytest.raises(PrimerError, match="PPO steps"):
        GoalPrimitiveSpec.from_json(raw)


def test_json_output_is_strict_and_tables_show_nothing_as_a_dash(capsys: pytest.CaptureFixture[str]) -> None:
    import json

    from core.cli.output import emit_json, table

    emit_json({"a": float("nan"), "b": [float("inf"), 1.5], "c": None})
    out = capsys.readouterr().out
    assert json.loads(out, parse_constant=lambda c: pytest.fail(f"non-strict {c}")) == {
        "a": None,
        "b": [None, 1.5],
        "c": None,
    }
    assert "None" not in table([(1, None, 2.0)], ["id", "demo", "x"])


def test_eval_says_when_no_step_of_the_hold_window_was_counted(capsys: pytest.CaptureFixture[str]) -> None:
    from core.cli.train_cmds import print_eval
    from core.learn.evaluation import EvalReport, HoldRate, Mean

    none = HoldRate(float("nan"), (float("nan"), float("nan")), "lunarlander:stable", (50, 200), 0, 0)
    report = EvalReport("p", 2, (1, 2), Mean(-100.0, (-120.0, -80.0)), 40.0, "stable", None, none)
    print_eval("p", report, "most likely actions")
    out = capsys.readouterr().out
    assert "none: every episode ended before step 50" in out and "nan" not in out, out


def test_fit_settings_reach_the_stored_discriminator_and_bad_ones_are_refused(
    trained: object, run_cli: Run, ws_path: Path
) -> None:
    from tests.core.hostile import refused_unchanged

    base = ("train-discriminator", "stable")
    for extra, words in (
        (("--fit", "nope=1"), "patience"),
        (("--fit", "ignore=[0]"), "--ignore"),
        (("--fit", "patience=0"), "patience"),
        (("--fit", "patience=2", "--fit", "patience=3"), "twice"),
        (("--fit", "hidden=[0]"), "hidden"),
    ):
        refused_unchanged(run_cli, ws_path, (*base, *extra), words)
    code, out, err = run_cli(*base, "--fit", "patience=3", "--fit", "max_epochs=5", "--json")
    assert code == 0, err
    info = json.loads(out)
    assert (info["config"]["patience"], info["config"]["max_epochs"]) == (3, 5)
    assert info["metrics"]["epochs"] <= 5
    # Shares that leave a class nothing to fit on are refused before a job, not fitted on nothing.
    assert run_cli("label", "off", "1", "0:2", "--positive")[0] == 0
    assert run_cli("label", "off", "2", "0:2", "--negative")[0] == 0
    few = ("train-discriminator", "off", "--fit", "holdout=0.5", "--fit", "val=0.5", "--fit", "min_labels=2")
    refused_unchanged(run_cli, ws_path, few, "leave none to fit on")
    code, out, err = run_cli("suggest", "off", "--count", "3")  # too few to score by: said
    assert code == 0 and "frames spread at random" in err and len(out.splitlines()) == 4, (out, err)


def test_a_fit_whose_weights_are_not_numbers_is_refused() -> None:
    import torch

    from core.common.errors import PrimerError
    from core.learn.discriminator import check_fitted
    from core.learn.nets import EnsembleSpec, build

    members = build(EnsembleSpec(4, (8,), 2))
    check_fitted(members)
    with torch.no_grad():
        next(members[1].parameters())[0, 0] = float("nan")
    with pytest.raises(PrimerError, match="diverged"):
        check_fitted(members)
