"""The tiny LunarLander case study the core tests share: its settings, a fingerprint of
everything a run makes, and one uninterrupted run per test session."""

import json
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

import pytest

from core.learn.primitives import list_primitives
from core.store.demonstrations import list_demos
from core.store.workspace import Workspace
from core.study.casestudy import CaseStudyConfig, CaseStudyReport, find_study
from core.study.casestudy import run_casestudy as run_any

TINY = CaseStudyConfig(
    suggested=("stable",),  # as the lunarlander study sets it
    random_episodes=20,
    labels=60,
    primitive_steps=256,
    candidates=2,
    stage_episodes=3,
    demonstrations=1,
    task_steps=512,
    task_rounds=2,
    task_candidates=1,  # one learner for `land` and each baseline: more are the reward job's own tests
    judge_pairs=10,  # the judge path too, on a tiny scale
    eval_episodes=4,
    validation_episodes=2,
    feedback_episodes=2,
    ppo={"n_envs": 2, "n_steps": 64, "batch_size": 64, "n_epochs": 1},
)


def run_casestudy(ws: Workspace, cfg: CaseStudyConfig, progress: object) -> dict:
    return run_any(ws, cfg, progress, find_study("lunarlander"))  # type: ignore[arg-type]


def fingerprint(ws: Workspace, report: dict | CaseStudyReport) -> dict:
    """Everything a seeded run made: labels, primitives' weights, demonstrations, reward models
    and the figures (not the seconds)."""
    import hashlib

    import numpy as np

    from core.learn.primitives import load_policy
    from core.learn.reward_model import list_reward_models, load_reward_model
    from core.store.episodes import load_rollout
    from core.store.labels import list_labels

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

    out: dict = {"figures": no_seconds(report if isinstance(report, dict) else report.to_json())}
    for goal in ("stable", "left", "right", "off"):
        out[f"labels {goal}"] = [[x.episode, x.step, x.positive] for x in list_labels(ws, goal)]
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
    return json.loads(json.dumps(out))  # as JSON has it (lists, not tuples): workers share it so


@dataclass(frozen=True)
class FinishedStudy:
    """A finished tiny case study (seed 0): copy its folder before changing anything in it."""

    root: Path
    report: dict
    fingerprint: dict

    def copy_to(self, dest: Path) -> Path:
        shutil.copytree(self.root, dest)
        return dest


def _finish(root: Path) -> FinishedStudy:
    with Workspace.create(root, "LunarLander-v3") as ws:
        report = run_casestudy(ws, TINY, lambda *a: None).to_json()
        return FinishedStudy(root, report, fingerprint(ws, report))


@pytest.fixture(scope="session")
def finished_casestudy(tmp_path_factory: pytest.TempPathFactory) -> FinishedStudy:
    """One uninterrupted run of the tiny case study, shared by the tests that need one. Under
    `pytest -n N` the workers share it too: the first to ask runs it (in the run's own temporary
    folder, which every worker of the run sees) and the others wait for it and read it, so the
    tests that need it may run on any worker."""
    if os.environ.get("PYTEST_XDIST_WORKER") is None:
        return _finish(tmp_path_factory.mktemp("finished") / "cs")
    from filelock import FileLock

    shared = tmp_path_factory.getbasetemp().parent / "finished-casestudy"  # this run's, all workers'
    shared.mkdir(exist_ok=True)
    done = shared / "study.json"
    with FileLock(str(shared / "lock")):
        if done.is_file():
            saved = json.loads(done.read_text())
            return FinishedStudy(Path(saved["root"]), saved["report"], saved["fingerprint"])
        study = _finish(shared / "cs")
        saved = {"root": str(study.root), "report": study.report, "fingerprint": study.fingerprint}
        done.write_text(json.dumps(saved))
        return FinishedStudy(study.root, json.loads(json.dumps(study.report)), study.fingerprint)
