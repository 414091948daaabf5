"""The case study end to end on tiny budgets: every phase, its figures, and resuming after a stop."""

import json
from collections.abc import Callable
from dataclasses import asdict, fields, replace
from pathlib import Path

import pytest

from core.common.errors import PrimerError
from core.jobs import list_jobs
from core.learn.primitives import list_primitives
from core.store.demonstrations import list_demos
from core.store.workspace import Workspace
from core.study.casestudy import CaseStudyConfig, find_study
from core.study.casestudy import run_casestudy as run_any
from tests.core.casestudy_helpers import TINY, FinishedStudy, fingerprint, run_casestudy


class Stop(Exception):
    pass


def stopper(at: str) -> Callable[[str, int, int], None]:
    def stop(phase: str, done: int, total: int) -> None:
        if phase == at and (done > 0 or at == "demonstrations"):
            raise Stop

    return stop


def test_every_phase_and_a_stopped_run_resumes_to_the_same_models(
    tmp_path: Path, request: pytest.FixtureRequest
) -> None:
    """Stopped in a primitive's training and again at the demonstrations, then resumed: every
    phase, nothing finished redone, and the same labels, primitives, demonstrations, reward
    models and figures as an uninterrupted run of the same seed (`finished_casestudy`, asked for
    only at the end: under `pytest -n N` another worker may be running it meanwhile)."""
    root = tmp_path / "cs"
    with Workspace.create(root, "LunarLander-v3") as ws, pytest.raises(Stop):
        run_casestudy(ws, TINY, stopper("primitive drop"))
    with Workspace.open(root) as ws, pytest.raises(Stop):
        run_casestudy(ws, TINY, stopper("demonstrations"))
    with Workspace.open(root) as ws:
        before = {p.name: p.id for p in list_primitives(ws)}
        assert set(before) == {"stabilize", "left", "right", "drop"}
        jobs_before = {j.id for j in list_jobs(ws)}
        typed = run_casestudy(ws, TINY, lambda *a: None)
        assert typed.feedback.labels == sum(typed.labels_per_goal.values())
        assert typed.feedback.judged_pairs == typed.comparisons["judge"]
        report = typed.to_json()
        names = [p["phase"] for p in report["phases"]]
        assert names[:2] == ["random episodes", "labels stable, off"] and names[-2:] == [
            "primitive land",
            "behavioural cloning",
        ]
        # Done before the stop, so not redone: the same primitives, and only land's job is new.
        assert {p.name: p.id for p in list_primitives(ws) if p.name in before} == before
        new_jobs = [j for j in list_jobs(ws) if j.id not in jobs_before]
        assert [j.name for j in new_jobs] == ["land"]
        assert report["labels_per_goal"] == {"stable": 60, "left": 60, "right": 60, "off": 60}
        assert len(list_demos(ws)) == 1 and report["comparisons"]["demo"] == 3 * list_demos(ws)[0].choices
        assert report["comparisons"]["judge"] == 10
        assert 0 <= report["land"]["success"]["rate"] <= 1 and "success" in report["bc"]
        json.dumps(report)  # the --json output is plain JSON
        resumed = fingerprint(ws, report)
    finished: FinishedStudy = request.getfixturevalue("finished_casestudy")
    uninterrupted = finished.fingerprint
    assert resumed.keys() == uninterrupted.keys()
    for key in resumed:
        assert resumed[key] == uninterrupted[key], key


def test_a_run_that_fails_says_what_it_made_is_kept(tmp_path: Path) -> None:
    """A refusal from inside the run (a job failing, a disk filling) names the folder that keeps
    what the run made, and that running it again there resumes."""

    def fail(phase: str, done: int, total: int) -> None:
        if phase == "primitive stabilize":
            raise PrimerError("the disk is full")

    root = tmp_path / "cs"
    with Workspace.create(root, "LunarLander-v3") as ws, pytest.raises(PrimerError) as err:
        run_casestudy(ws, TINY, fail)
    said = str(err.value)
    assert said.startswith("the disk is full") and f"kept in {root}" in said and "resumes" in said
    with Workspace.open(root) as ws:
        assert {j.kind for j in list_jobs(ws) if j.state == "done"} == {"discriminator"}
        assert ws.query("SELECT COUNT(*) AS n FROM labels")[0]["n"] > 0


def test_casestudy_needs_lunarlander(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from core.cli import main

    root = tmp_path / "cp"
    Workspace.create(root, "CartPole-v1").close()
    assert main(["casestudy", "lunarlander", "-w", str(root)]) == 2
    assert "needs a LunarLander-v3 workspace" in capsys.readouterr().err
    assert main(["casestudy", "nope", "-w", str(root)]) == 2
    assert (
        "no case study 'nope' (there are: doorkey, doorkey-8x8, doorkey-8x8-curriculum, lunarlander)"
        in capsys.readouterr().err
    )


@pytest.mark.slow  # one of the longest end-to-end runs: `make test-slow` runs it
def test_the_doorkey_case_study_runs_every_phase(tmp_path: Path) -> None:
    """A second env's case study through the same pipeline: MiniGrid's, whose reward pays only at
    the goal (the judge looks ahead with the kit's planner, so its pairs are not all ties)."""
    study = find_study("doorkey")
    with Workspace.create(tmp_path / "dk", study.env_id) as ws:
        report = run_any(ws, TINY, lambda *a: None, study).to_json()
    names = [p["phase"] for p in report["phases"]]
    assert names == [
        "random episodes",
        "labels key",
        "primitive fetch",
        "labels open",
        "primitive unlock",
        "demonstrations",
        "primitive reach",
        "behavioural cloning",
    ]
    demos = report["phases"][5]
    assert demos["succeeded"] == 1  # the planner's look-ahead finds the goal
    assert report["comparisons"]["demo"] == demos["choices"] * (
        len(study.primitives) + len(study.repeats) - 1
    )
    assert report["comparisons"]["judge"] == TINY.judge_pairs
    assert report["reach"]["success"]["name"] == "goal reached"


def test_settings_given_on_the_command_line_override_the_studys_own() -> None:
    from core.study.casestudy import parse_settings, study_config

    study = find_study("doorkey")
    cfg = study_config(study, **parse_settings(["task_steps=1000000", "enough=0.8", "judge_pairs=0"]))
    assert (cfg.task_steps, cfg.enough, cfg.judge_pairs) == (1_000_000, 0.8, 0)
    assert cfg.labels == study.settings["labels"]  # the rest stay the study's
    for bad, message in [
        ("steps=5", "FIELD one of"),
        ("task_steps", "FIELD one of"),
        ("seed=3", "FIELD one of"),  # the seed has its own option
        ("task_steps=1.5", "whole number"),
        ("task_rounds=0", "from 1 to 1,000"),
        ("labels=5", "from 10 to 100,000 \\(a discriminator is fitted on them"),  # never trainable
        ("task_steps=1000000000000", "week of PPO"),
        ("enough=1.5", r"in \[0, 1\]"),
        ("mistake=nan", "takes a number, not 'nan'"),
        ("task_steps=1_000", "whole number"),  # as typed: no underscores, no other scripts' digits
        ("task_steps=\u0661\u0660", "whole number"),
        ("enough=1e-400", "takes a number"),  # not read as 0 without a word
    ]:
        with pytest.raises(PrimerError, match=message):
            parse_settings([bad])


def test_a_workspace_resumes_only_the_case_study_it_holds(
    tmp_path: Path, finished_casestudy: FinishedStudy
) -> None:
    from dataclasses import replace

    root = finished_casestudy.copy_to(tmp_path / "cs")
    with Workspace.open(root) as ws:
        before = fingerprint(ws, finished_casestudy.report)
        with pytest.raises(
            PrimerError, match=r"other settings \(task_rounds 2 now 3, task_steps 512 now 1024\)"
        ):
            run_casestudy(ws, replace(TINY, task_steps=1024, task_rounds=3), lambda *a: None)
        with pytest.raises(PrimerError, match=r"other settings \(seed 0 now 1\)"):
            run_casestudy(ws, replace(TINY, seed=1), lambda *a: None)
    with Workspace.open(root) as ws:
        assert fingerprint(ws, finished_casestudy.report) == before  # nothing was touched
        with ws.transaction() as conn:
            conn.execute("UPDATE meta SET value = 'not json' WHERE key = 'casestudy'")
        with pytest.raises(PrimerError, match="settings are damaged"):
            run_casestudy(ws, TINY, lambda *a: None)


def test_settings_by_their_old_names_are_read_under_the_new_ones(tmp_path: Path) -> None:
    from core.study.casestudy import RENAMED, check_settings, current_names, parse_settings

    assert parse_settings(["land_steps=2048", "land_rounds=3"]) == {"task_steps": 2048, "task_rounds": 3}
    with pytest.raises(PrimerError, match="given twice"):
        parse_settings(["land_steps=2048", "task_steps=4096"])
    with pytest.raises(PrimerError, match="one setting by two names"):
        current_names({"land_steps": 1, "task_steps": 2}, "here")
    assert set(RENAMED.values()) <= {f.name for f in fields(CaseStudyConfig)}
    # A run stored before the rename resumes at its own settings and is told apart from others.
    with Workspace.create(tmp_path / "ws", "LunarLander-v3") as ws:
        old_name = {new: old for old, new in RENAMED.items()}
        old = {old_name.get(k, k): v for k, v in json.loads(json.dumps(asdict(TINY))).items()}
        assert "land_steps" in old and "task_steps" not in old
        with ws.transaction() as conn:
            conn.execute(
                "INSERT INTO meta VALUES ('casestudy', ?)",
                (json.dumps({"study": "lunarlander", "settings": old}),),
            )
        check_settings(ws, TINY, find_study("lunarlander"))
        with pytest.raises(PrimerError, match=r"other settings \(task_steps 512 now 1024\)"):
            check_settings(ws, replace(TINY, task_steps=1024), find_study("lunarlander"))
