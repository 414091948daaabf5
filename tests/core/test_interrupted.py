"""A command that was following jobs, interrupted: the jobs run on, and it says so and how to
follow, stop or pick them up again."""

import json
from collections.abc import Callable
from pathlib import Path

import pytest

from core.cli import main
from core.jobs.record import create_job
from core.store.workspace import Workspace

Run = Callable[..., tuple[int, str, str]]


def _interrupt(*_: object, **__: object) -> None:
    raise KeyboardInterrupt


def test_an_interrupted_follower_says_the_job_runs_on_and_follows_it_again(
    trained: Workspace, run_cli: Run, monkeypatch: pytest.MonkeyPatch
) -> None:
    assert run_cli("train-discriminator", "stable", "--json")[0] == 0
    tiny = ("--steps", "1024", "--n-envs", "2", "--n-steps", "256", "--json")
    code, out, err = run_cli("train-primitive", "tiny", "--goal", "stable", *tiny)
    assert code == 0, err
    job = json.loads(out)["id"]
    with monkeypatch.context() as m:
        m.setattr("core.cli.train_cmds.wait_job", _interrupt)
        code, _, err = run_cli("job", "show", str(job), "--wait")
    assert code == 130 and "Traceback" not in err
    assert f"interrupted; job {job} runs on: `primer job show {job} --wait` follows it again" in err
    assert f"`primer job cancel {job}` stops it" in err
    code, out, err = run_cli("job", "show", str(job), "--wait", "--json")
    assert code == 0 and json.loads(out)["state"] == "done", err
    code, _, err = run_cli("job", "cancel", str(job), "--wait")
    assert code == 2 and "`job show` or `job resume`" in err
    with monkeypatch.context() as m:  # a discriminator's fit, followed without a flag, says it too
        m.setattr("core.cli.train_cmds.wait_job", _interrupt)
        code, _, err = run_cli("train-discriminator", "stable")
    assert code == 130 and "Traceback" not in err
    assert "runs on: `primer job show" in err and "stops it" in err, err


def test_an_interrupted_casestudy_names_the_jobs_that_run_on(
    run_cli: Run, ws_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr("core.study.casestudy.run_casestudy", _interrupt)
    code, _, err = run_cli("casestudy", "lunarlander")
    assert code == 130 and f"`primer casestudy lunarlander -w {ws_path}` picks up where it stopped" in err

    def started_then_interrupted(ws: Workspace, *_: object, **__: object) -> None:
        create_job(ws, "ppo", "stabilize", {}, total=100)
        raise KeyboardInterrupt

    monkeypatch.setattr("core.study.casestudy.run_casestudy", started_then_interrupted)
    code, _, err = run_cli("casestudy", "lunarlander")
    assert code == 130 and "Traceback" not in err
    assert f"the jobs it started run on (`primer jobs -w {ws_path}` lists them" in err
    assert f"`primer casestudy lunarlander -w {ws_path}` picks them up" in err


def test_an_interrupted_comparison_names_the_seed_workspaces_with_jobs(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    root = tmp_path / "cmp"

    def interrupted(*_: object, **__: object) -> None:
        for seed in (0, 1):
            for method in ("primer", "ppo-true"):
                with Workspace.create(root / f"seed-{seed}" / method, "LunarLander-v3") as ws:
                    if method == "primer" and seed == 1:
                        create_job(ws, "ppo", "land", {}, total=100)
        raise KeyboardInterrupt

    monkeypatch.setattr("core.study.compare.run.run_compare", interrupted)
    code = main(["compare", "lunarlander", "--seeds", "0,1", "-w", str(root)])
    err = capsys.readouterr().err
    assert code == 130 and "Traceback" not in err
    assert f"`primer jobs -w {root / 'seed-1' / 'primer'}` lists them" in err
    assert "seed-0" not in err and f"`primer compare lunarlander -w {root}` picks them up" in err
