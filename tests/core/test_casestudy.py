"""The case study end to end on tiny budgets: every phase, its figures, and resuming after a stop."""

import json
from pathlib import Path

import pytest

from core.casestudy import CaseStudyConfig, find_study
from core.casestudy import run_casestudy as run_any
from core.demos import list_demos
from core.jobs import list_jobs
from core.primitives import list_primitives
from core.workspace import Workspace

TINY = CaseStudyConfig(
    random_episodes=20,
    labels=60,
    primitive_steps=256,
    candidates=2,
    stabilize_episodes=3,
    demonstrations=1,
    land_steps=512,
    land_rounds=2,
    judge_pairs=10,  # the judge path too, on a tiny scale
    eval_episodes=4,
    validation_episodes=2,
    feedback_episodes=2,
    ppo={"n_envs": 2, "n_steps": 64, "batch_size": 64, "n_epochs": 1},
)


def run_casestudy(ws: Workspace, cfg: CaseStudyConfig, progress: object) -> dict:
    return run_any(ws, cfg, progress, find_study("lunarlander"))  # type: ignore[arg-type]


class Stop(Exception):
    pass


def test_every_phase_and_resume(tmp_path: Path) -> None:
    root = tmp_path / "cs"
    phases: list[str] = []

    def stop_at_demonstrations(phase: str, done: int, total: int) -> None:
        phases.append(phase)
        if phase == "demonstrations":
            raise Stop

    with Workspace.create(root, "LunarLander-v3") as ws, pytest.raises(Stop):
        run_casestudy(ws, TINY, stop_at_demonstrations)
    with Workspace.open(root) as ws:
        before = {p.name: p.id for p in list_primitives(ws)}
        assert set(before) == {"stabilize", "left", "right", "drop"}
        jobs_before = {j.id for j in list_jobs(ws)}
        report = run_casestudy(ws, TINY, lambda *a: None)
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


def test_casestudy_needs_lunarlander(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from core.cli import main

    root = tmp_path / "cp"
    Workspace.create(root, "CartPole-v1").close()
    assert main(["casestudy", "lunarlander", "-w", str(root)]) == 2
    assert "needs a LunarLander-v3 workspace" in capsys.readouterr().err
    assert main(["casestudy", "nope", "-w", str(root)]) == 2
    assert "no case study 'nope' (there are: doorkey, doorkey-8x8, lunarlander)" in capsys.readouterr().err


def fingerprint(ws: Workspace, report: dict) -> dict:
    """Everything a seeded run made: labels, primitives' weights, demonstrations, reward models
    and the figures (not the seconds)."""
    import hashlib

    import numpy as np

    from core.episodes import load_rollout
    from core.labels import list_labels
    from core.primitives import load_policy
    from core.reward_model import list_reward_models, load_reward_model

    def digest(arrays: list[np.ndarray]) -> str:
        h = hashlib.sha256()
        for a in arrays:
            h.update(np.ascontiguousarray(a).tobytes())
        return h.hexdigest()[:16]

    def no_seconds(x: object) -> object:
        if isinstance(x, dict):
            return {k: no_seconds(v) for k, v in x.items() if "seconds" not in k}
        if isinstance(x, list):
            return [no_seconds(v) for v in x]
        return x

    out: dict = {"figures": no_seconds(report)}
    for goal in ("stable", "left", "right", "off"):
        out[f"labels {goal}"] = [(x.episode, x.step, x.positive) for x in list_labels(ws, goal)]
    for p in list_primitives(ws):
        weights = load_policy(ws, p.name).model.policy.state_dict()
        out[f"primitive {p.name}"] = digest([t.numpy() for t in weights.values()])
    out["demonstrations"] = [
        digest([load_rollout(ws, d.episode_id).actions]) for d in list_demos(ws) if d.episode_id
    ]
    for m in list_reward_models(ws):
        model = load_reward_model(ws, m.name, m.version)
        out[f"reward {m.name} v{m.version}"] = digest(
            [t.numpy() for n in model.members for t in n.state_dict().values()]
        )
    return out


def test_a_seeded_run_is_reproduced_exactly(tmp_path: Path) -> None:
    """Two runs of the same seed, one stopped and resumed: the same labels, primitives,
    demonstrations, reward models and figures."""
    prints = []
    for k, stop in enumerate(("primitive drop", None)):
        root = tmp_path / f"cs{k}"

        def stopper(phase: str, done: int, total: int, stop: str | None = stop) -> None:
            if phase == stop and done > 0:
                raise Stop

        if stop:
            with Workspace.create(root, "LunarLander-v3") as ws, pytest.raises(Stop):
                run_casestudy(ws, TINY, stopper)
        with Workspace.open(root) if root.exists() else Workspace.create(root, "LunarLander-v3") as ws:
            prints.append(fingerprint(ws, run_casestudy(ws, TINY, lambda *a: None)))
    assert prints[0].keys() == prints[1].keys()
    for key in prints[0]:
        assert prints[0][key] == prints[1][key], key


def test_the_doorkey_case_study_runs_every_phase(tmp_path: Path) -> None:
    """A second env's case study through the same pipeline: MiniGrid's, whose reward pays only at
    the goal (the judge looks ahead with the kit's planner, so its pairs are not all ties)."""
    study = find_study("doorkey")
    with Workspace.create(tmp_path / "dk", study.env_id) as ws:
        report = run_any(ws, TINY, lambda *a: None, study)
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
