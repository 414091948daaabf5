"""Jobs on the Ray backend: a cluster started in this process with 2 CPUs, which the jobs'
processes join. The same seeds give the same models as the local backend, bit for bit."""

import json
import os
import signal
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from core.jobs import cancel_job, get_job, list_jobs, resume_job, wait_job
from core.jobs.record import read_events
from core.jobs.settings import JobSettings, save_settings
from core.learn.policy_store import load_ppo
from core.store.workspace import Workspace
from tests.core.casestudy_helpers import FinishedStudy
from tests.core.ppo_helpers import TINY, ppo_spec, start, wait_until

ray = pytest.importorskip("ray")
# One worker runs this module under `pytest -n`: its fixture starts one cluster for all its tests.
pytestmark = pytest.mark.xdist_group("ray")
ROLLOUT = TINY.n_envs * TINY.n_steps


SLOW = 900.0  # seconds a wait may take: Ray runs its workers niced, slow on a loaded machine


@pytest.fixture(scope="module")
def cluster() -> Iterator[str]:
    info = ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    yield info.address_info["address"]
    ray.shutdown()


def _raylet() -> int:
    """The pid of this test cluster's raylet (the parent of its workers)."""
    node = ray._private.worker.global_worker.node
    return int(node.all_processes["raylet"][0].process.pid)


def on_ray(ws: Workspace, address: str) -> None:
    save_settings(ws, JobSettings(backend="ray", slots=2, options={"ray_address": address}))


def weights(ws: Workspace, folder: str) -> dict[str, np.ndarray]:
    model = load_ppo(ws.path(folder))
    return {k: v.detach().numpy() for k, v in model.policy.state_dict().items()}


def same(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> bool:
    return a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)


def test_candidates_run_as_tasks_and_equal_the_local_job(trained: Workspace, cluster: str) -> None:
    local = wait_job(trained, start(trained, ppo_spec(trained, "loc", 1024, candidates=2)).id)
    assert local.state == "done" and local.backend == "local", local.error
    on_ray(trained, cluster)
    job = wait_job(trained, start(trained, ppo_spec(trained, "rem", 1024, candidates=2)).id)
    assert job.state == "done", job.error
    assert job.backend == "ray" and job.place.startswith("ray") is False and "2 tasks on" in job.place
    assert job.step == 2048 and job.result["candidates"] == local.result["candidates"]
    steps = [e["step"] for e in read_events(trained, job.id)]
    assert steps == sorted(steps) and len(set(steps)) > 0 and steps[-1] == 2048
    assert same(weights(trained, "models/primitives/loc"), weights(trained, "models/primitives/rem"))
    for folder in ("checkpoint", "checkpoint-1"):  # the checkpoints came home
        assert trained.path(f"jobs/{job.id}/{folder}/state.json").exists()
    assert any(trained.path(f"jobs/{job.id}/tensorboard").rglob("events.out.tfevents*"))


@pytest.mark.slow  # one of the longest end-to-end runs: `make test-slow` runs it
def test_a_cancelled_ray_job_resumes_to_its_total(trained: Workspace, cluster: str) -> None:
    on_ray(trained, cluster)
    spec = replace(
        ppo_spec(trained, "c", 6144), ppo=replace(ppo_spec(trained, "c", 1).ppo, checkpoint_every=512)
    )
    job = start(trained, spec)
    wait_until(lambda: get_job(trained, job.id).step >= 1024, SLOW)
    cancel_job(trained, job.id)
    job = wait_job(trained, job.id)
    assert job.state == "cancelled" and 1024 <= job.step < 6144
    assert trained.path(f"jobs/{job.id}/checkpoint/state.json").exists()
    job = wait_job(trained, resume_job(trained, job.id).id)
    assert job.state == "done", job.error
    assert 6144 <= job.result["steps"] < 6144 + ROLLOUT  # whole rollouts, as a local job


def _ray_workers() -> list[int]:
    """The workers of this test cluster running a unit of work now (not other clusters')."""
    raylet, pids = _raylet(), []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                cmd = (entry / "cmdline").read_bytes()
                parent = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, ValueError, IndexError):
                continue
            if b"ray::_run_unit" in cmd and parent == raylet:
                pids.append(int(entry.name))
    return pids


@pytest.mark.slow  # one of the longest end-to-end runs: `make test-slow` runs it
def test_a_killed_worker_fails_the_job_and_resume_finishes_it(trained: Workspace, cluster: str) -> None:
    on_ray(trained, cluster)
    spec = replace(
        ppo_spec(trained, "k", 8192), ppo=replace(ppo_spec(trained, "k", 1).ppo, checkpoint_every=512)
    )
    job = start(trained, spec)
    wait_until(
        lambda: trained.path(f"jobs/{job.id}/checkpoint/state.json").exists() and bool(_ray_workers()), SLOW
    )
    for pid in _ray_workers():
        os.kill(pid, signal.SIGKILL)
    job = wait_job(trained, job.id)
    assert job.state == "failed" and "Ray worker" in job.error and "resume" in job.error
    assert "Traceback" not in job.error
    job = wait_job(trained, resume_job(trained, job.id).id)
    assert job.state == "done", job.error
    assert 8192 <= job.result["steps"] < 8192 + ROLLOUT


def test_a_discriminator_on_ray_equals_the_local_one(trained: Workspace, cluster: str) -> None:
    from core.jobs.kinds.discriminator import discriminator_spec, submit_discriminator
    from core.learn.discriminator import get_discriminator_info

    local = wait_job(trained, submit_discriminator(trained, discriminator_spec(trained, "stable")).id)
    on_ray(trained, cluster)
    remote = wait_job(trained, submit_discriminator(trained, discriminator_spec(trained, "stable")).id)
    assert local.state == remote.state == "done", remote.error
    a, b = (get_discriminator_info(trained, "stable", v) for v in (2, 3))
    assert {k: v for k, v in a.metrics.items() if k != "seconds"} == {
        k: v for k, v in b.metrics.items() if k != "seconds"
    }
    files = sorted(p.name for p in trained.path(a.path).iterdir())
    assert files == sorted(p.name for p in trained.path(b.path).iterdir())
    for name in files:  # weights, support and settings byte for byte; metrics hold the time taken
        if name != "metrics.json":
            assert (trained.path(a.path) / name).read_bytes() == (trained.path(b.path) / name).read_bytes(), (
                name
            )


@pytest.mark.slow  # one of the longest end-to-end runs: `make test-slow` runs it
def test_a_reward_primitive_on_ray_equals_the_local_one(
    demo_ws_path: Path, tmp_path: Path, cluster: str
) -> None:
    """Rounds with judged pairs and refits between them, and a second learner after them: each
    learner lives in a Ray actor and draws what it would draw in the job's own process."""
    import shutil

    from core.jobs.kinds.reward_primitive import RewardPrimitiveSpec
    from core.learn.reward_model import RewardConfig, train_reward_model
    from tests.core.test_preference_job import TINY as PREF
    from tests.core.test_preference_job import demonstrate

    with Workspace.open(demo_ws_path) as ws:
        demonstrate(ws)
        train_reward_model(ws, "land", RewardConfig(epochs=5))
    other = tmp_path / "other"
    shutil.copytree(demo_ws_path, other)
    spec = RewardPrimitiveSpec(
        primitive="land",
        reward="land",
        steps=512,
        rounds=2,
        judge_pairs=10,
        feedback_episodes=2,
        validation_episodes=2,
        reward_config=RewardConfig(epochs=5),
        ppo=PREF,
        bc_init=True,
        candidates=2,
        enough=1.0,  # a tiny learner never lands every validation episode: both learners train
    )
    results = []
    for root, remote in ((demo_ws_path, False), (other, True)):
        with Workspace.open(root) as ws:
            if remote:
                on_ray(ws, cluster)
            job = wait_job(ws, start(ws, spec).id)
            assert job.state == "done" and job.backend == ("ray" if remote else "local"), job.error
            results.append((job.result["rounds"], weights(ws, "models/primitives/land")))
            events = (root / job.log_path).parent / "events.jsonl"
            steps = [json.loads(line)["step"] for line in events.open()]
            assert max(steps) == 2 * 512  # the second learner's progress goes on from the first's
    (rounds_a, w_a), (rounds_b, w_b) = results
    assert [r["candidate"] for r in rounds_a] == [0, 0, 1, 1]
    assert rounds_a == rounds_b
    assert same(w_a, w_b)


@pytest.mark.slow
def test_a_tiny_case_study_on_ray_equals_the_local_one(
    tmp_path: Path, cluster: str, finished_casestudy: FinishedStudy
) -> None:
    """`primer casestudy lunarlander --backend ray` on tiny budgets: every label, primitive,
    demonstration, reward model and figure as on the local backend."""
    from core.jobs.settings import overridden
    from tests.core.casestudy_helpers import TINY as CASE
    from tests.core.casestudy_helpers import fingerprint, run_casestudy

    with (
        overridden(backend="ray", ray_address=cluster),
        Workspace.create(tmp_path / "ray", "LunarLander-v3") as ws,
    ):
        on_ray = fingerprint(ws, run_casestudy(ws, CASE, lambda *a: None))
        assert {j.backend for j in list_jobs(ws)} == {"ray"}
    local = finished_casestudy.fingerprint
    assert on_ray.keys() == local.keys()
    for key in local:
        assert on_ray[key] == local[key], key
