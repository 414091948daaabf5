"""Jobs end to end with tiny PPO budgets: train, evaluate, export, record, kill -9, cancel, resume."""

import json
import os
import signal
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from stable_baselines3 import PPO

from core.common.errors import PrimerError
from core.envs.env import make_env
from core.jobs import cancel_job, get_job, list_jobs, pump, resume_job, wait_job
from core.jobs.kinds.goal_primitive import GoalPrimitiveResult
from core.jobs.registry import kind_of, resume_checked
from core.learn.primitive_config import GoalConfig
from core.learn.primitives import get_primitive, list_primitives, load_policy, register_primitive
from core.store.episodes import list_episodes, load_rollout
from core.store.workspace import Workspace
from tests.core.ppo_helpers import TINY, ppo_spec, start, wait_until

Run = Callable[..., tuple[int, str, str]]


def test_train_eval_export_record_via_cli(trained: Workspace, run_cli: Run, tmp_path: Path) -> None:
    code, out, err = run_cli("train-discriminator", "stable", "--json")
    assert code == 0, err
    assert json.loads(out)["metrics"]["accuracy"] > 0.8
    code, out, err = run_cli(
        "train-primitive",
        "tiny",
        "--goal",
        "stable",
        "--steps",
        "1024",
        "--n-envs",
        "2",
        "--n-steps",
        "256",
        "--wait",
        "--json",
    )
    assert code == 0, err
    job = json.loads(out)
    assert job["state"] == "done" and job["step"] >= 1024 and job["result"]["primitive"] == "tiny"
    assert (trained.root / job["log_path"]).exists()
    assert any((trained.root / "jobs" / str(job["id"]) / "tensorboard").rglob("events.out.tfevents*"))
    code, out, _ = run_cli("primitives", "--json")
    assert [p["name"] for p in json.loads(out)] == ["tiny"]
    code, out, _ = run_cli("eval", "tiny", "--episodes", "4", "--json")
    report = json.loads(out)
    assert code == 0 and report["episodes"] == 4
    for key in ("return", "discriminator_score", "success"):
        assert len(report[key]["ci95"]) == 2
    assert report["hold_rate"]["preset"] == "lunarlander:stable"
    zip_path = tmp_path / "tiny.zip"
    assert run_cli("export", "tiny", "--out", str(zip_path))[0] == 0
    model = PPO.load(zip_path, device="cpu")
    env = make_env("LunarLander-v3")
    obs, _ = env.reset(seed=3)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(int(action))
    before = len(list_episodes(trained))
    code, out, _ = run_cli("record", "--episodes", "2", "--policy", "tiny", "--json")
    rows = json.loads(out)
    assert code == 0 and [r["policy"] for r in rows] == ["tiny", "tiny"]
    assert len(list_episodes(trained)) == before + 2
    code, _, err = run_cli("train-primitive", "tiny", "--goal", "stable", "--steps", "10")
    assert code == 2 and "already exists" in err
    # The same command again, without --seed, draws a new run (the default was seed 0 every time).
    made = get_primitive(trained, "tiny").config_as(GoalConfig)
    assert [c.seed for c in made.candidates or ()] == [0, 1, 2]
    # What the job reported reads back as its kind's record, the same as the primitive's config.
    [job] = [j for j in list_jobs(trained) if j.name == "tiny"]
    result = kind_of(job.kind).result_of(job.result)
    assert isinstance(result, GoalPrimitiveResult) and result.to_json() == job.result
    assert result.primitive == "tiny" and result.candidates == made.candidates
    assert result.chosen_seed == made.ppo.seed
    with pytest.raises(PrimerError, match="unknown setting kept_round"):
        kind_of(job.kind).result_of(job.result | {"kept_round": 1})
    args = ("--goal", "stable", "--steps", "256", "--n-envs", "2", "--n-steps", "128", "--candidates", "1")
    for bad, said in (
        (("ent_coef=NaN",), "NaN"),
        (("seed=4",), "--seed"),
        (("n_envs=4",), "--n-envs"),  # a flag of its own: never two ways, one silently winning
        (("demo_starts=5",), "--demo-starts"),
        (("n_epoch=2",), "n_epochs"),
        (("gamma=2",), "gamma"),
        (("gamma=0.9", "gamma=0.5"), "twice"),
        (("batch_size=64", "reward=log_probs"), "reward must be"),
        (("net_arch=[4096, 4096, 4096]",), "weights"),
    ):
        ppo_flags = [arg for item in bad for arg in ("--ppo", item)]
        code, _, err = run_cli("train-primitive", "tiny-2", *args, *ppo_flags)
        assert code == 2 and said in err and "Traceback" not in err, (bad, err)
    code, _, err = run_cli("train-primitive", "tiny-2", *args, "--n-envs", "1024", "--n-steps", "1025")
    assert code == 2 and "rollout" in err, err
    huge = ("--goal", "stable", "--steps", "999999999", "--n-envs", "1000", "--n-steps", "1048")
    code, _, err = run_cli("train-primitive", "tiny-2", *huge)
    assert code == 2 and "whole rollouts" in err, err
    ppo = ("--ppo", "ent_coef_final=-0.01", "--ppo", "net_arch=[32, 32]", "--ppo", "reward=log_prob")
    code, _, err = run_cli("train-primitive", "tiny-2", *args, *ppo, "--wait")
    assert code == 0, err
    kept = get_primitive(trained, "tiny-2").config_as(GoalConfig).ppo
    assert kept.seed == 3  # after tiny's 3 candidates
    assert (kept.ent_coef_final, kept.net_arch, kept.n_envs, kept.reward) == (-0.01, (32, 32), 2, "log_prob")


def test_recording_with_a_primitive_is_repeatable(trained: Workspace, tmp_path: Path) -> None:
    job = wait_job(trained, start(trained, ppo_spec(trained, "p", 512)).id)
    assert job.state == "done", job.error
    from core.learn.primitives import load_policy
    from core.store.episodes import record, rollout

    a = record(trained, 1, seed=77, policy=load_policy(trained, "p"))[0]
    # The same seed again makes the same episode, which is then not stored twice.
    already: list[int] = []
    assert record(trained, 1, seed=77, policy=load_policy(trained, "p"), already=already) == []
    assert already == [a.id]
    again = rollout(trained.env_id, trained.env_kwargs, load_policy(trained, "p"), 77, a.policy_seed)
    assert np.array_equal(load_rollout(trained, a.id).actions, again.actions)


def test_kill_9_marks_failed_and_resume_reaches_the_total(trained: Workspace) -> None:
    total = 6144
    job = start(trained, ppo_spec(trained, "k", total))
    ckpt = trained.path(f"jobs/{job.id}/checkpoint/state.json")
    wait_until(lambda: ckpt.exists())
    os.kill(get_job(trained, job.id).pid or 0, signal.SIGKILL)
    wait_until(lambda: (pump(trained), get_job(trained, job.id).state)[1] == "failed")
    failed = get_job(trained, job.id)
    assert "resume" in failed.error
    done_before = json.loads(ckpt.read_text())["num_timesteps"]
    assert 0 < done_before < total
    first_run = failed.seconds
    assert first_run > 0
    resumed = wait_job(trained, resume_job(trained, job.id).id)
    assert resumed.state == "done", resumed.error
    prim = get_primitive(trained, "k")
    rollout = TINY.n_envs * TINY.n_steps
    assert total <= prim.steps < total + rollout
    # The time of the run before the kill stays the job's, and the primitive's.
    assert resumed.seconds_before == pytest.approx(first_run)
    assert resumed.seconds == pytest.approx(first_run + resumed.run_seconds)
    assert prim.seconds > first_run


def test_cancel_then_resume(trained: Workspace) -> None:
    total = 20000
    job = start(trained, ppo_spec(trained, "c", total))
    wait_until(lambda: get_job(trained, job.id).step >= 1024)
    cancel_job(trained, job.id)
    cancelled = wait_job(trained, job.id)
    assert cancelled.state == "cancelled" and cancelled.step < total
    assert list_primitives(trained) == []
    with pytest.raises(PrimerError, match="already cancelled"):
        cancel_job(trained, job.id)
    assert trained.path(f"jobs/{job.id}/checkpoint/policy.json").exists()


DAMAGED_STATES = [
    '{"num_timesteps": -5}',
    '{"num_timesteps": 1e400}',
    '{"num_timesteps": "9"}',
    "[1]",
    "{" * 50_000,
]


def test_a_damaged_checkpoint_fails_its_job_in_one_line(trained: Workspace) -> None:
    """A checkpoint count changed outside Primer: `job resume` refuses it before anything is
    queued; and a run that meets one all the same (changed after it was queued) fails saying so,
    no traceback."""
    from core.jobs.queue import resume_job

    job = start(trained, ppo_spec(trained, "d", 20000))
    wait_until(lambda: get_job(trained, job.id).step >= 1024)
    cancel_job(trained, job.id)
    assert wait_job(trained, job.id).state == "cancelled"
    for state in DAMAGED_STATES:  # one stopped job, resumed once with each
        trained.path(f"jobs/{job.id}/checkpoint/state.json").write_text(state)
        with pytest.raises(
            PrimerError, match=f"job {job.id} cannot be resumed: the checkpoint .* is damaged"
        ):
            resume_checked(trained, job.id)
        assert get_job(trained, job.id).state in ("cancelled", "failed")
        failed = wait_job(trained, resume_job(trained, job.id).id)  # past the check, as a race would be
        assert failed.state == "failed" and "checkpoint" in failed.error and "damaged" in failed.error, state
        assert "\n" not in failed.error and "Traceback" not in failed.error


def test_a_job_is_not_resumed_over_a_primitive_given_its_name_since(trained: Workspace) -> None:
    """The primitive a stopped job would make was trained since by another job: resuming is
    refused at once, and finishing such a run never writes over that primitive's files."""
    job = start(trained, ppo_spec(trained, "n", 20000))
    wait_until(lambda: get_job(trained, job.id).step >= 1024)
    cancel_job(trained, job.id)
    assert wait_job(trained, job.id).state == "cancelled"
    other = wait_job(trained, start(trained, ppo_spec(trained, "n", 512)).id)
    assert other.state == "done", other.error
    files = {p: p.read_bytes() for p in trained.path("models/primitives/n").iterdir()}
    with pytest.raises(PrimerError, match=f"job {job.id} cannot be resumed: primitive 'n' already exists"):
        resume_checked(trained, job.id)
    assert get_job(trained, job.id).state == "cancelled"
    model = load_policy(trained, "n")
    with pytest.raises(PrimerError, match="already exists"):
        made = get_primitive(trained, "n").config
        register_primitive(trained, model.model, "n", "goal", "stable", None, job.id, made, 1, 1.0)
    assert {p: p.read_bytes() for p in trained.path("models/primitives/n").iterdir()} == files


def test_queued_jobs_wait_for_a_slot(trained: Workspace) -> None:
    a = start(trained, ppo_spec(trained, "a", 1024))
    b = start(trained, ppo_spec(trained, "b", 1024))
    assert get_job(trained, a.id).state == "running" and get_job(trained, b.id).state == "queued"
    assert wait_job(trained, b.id).state == "done"
    assert get_job(trained, a.id).state == "done"


def test_training_episodes_can_be_cut_short() -> None:
    from core.learn.ppo import PPOConfig, make_vec_env

    venv = make_vec_env("LunarLander-v3", {}, PPOConfig(n_envs=1, episode_steps=5))
    venv.reset()
    for t in range(5):
        _, _, dones, infos = venv.step(np.array([0]))
        assert bool(dones[0]) == (t == 4)
    assert infos[0]["TimeLimit.truncated"]


def test_a_checkpoint_linked_out_of_the_workspace_is_not_followed(
    trained: Workspace, tmp_path: Path, run_cli: Run
) -> None:
    """A stopped job's checkpoint folder replaced by a link to a folder elsewhere: `job resume`
    refuses it before anything is queued, and nothing there is read, written or removed."""
    job = start(trained, ppo_spec(trained, "l", 20000))
    wait_until(lambda: get_job(trained, job.id).step >= 1024)
    cancel_job(trained, job.id)
    assert wait_job(trained, job.id).state == "cancelled"
    ckpt = trained.path(f"jobs/{job.id}/checkpoint")
    elsewhere = tmp_path / "elsewhere"
    ckpt.rename(elsewhere)
    ckpt.symlink_to(elsewhere)
    files = {p.name: p.read_bytes() for p in elsewhere.iterdir()}
    with pytest.raises(PrimerError, match=r"cannot be resumed: the checkpoint .* is not what Primer writes"):
        resume_checked(trained, job.id)
    assert get_job(trained, job.id).state == "cancelled"
    assert {p.name: p.read_bytes() for p in elsewhere.iterdir()} == files
    code, out, _ = run_cli("doctor", "--repair")  # doctor names it, and leaves it alone
    assert code == 1 and f"jobs/{job.id}/checkpoint: a symbolic link" in out, out
    assert ckpt.is_symlink() and {p.name: p.read_bytes() for p in elsewhere.iterdir()} == files


def test_a_stopped_job_whose_stored_inputs_changed_is_not_resumed(trained: Workspace) -> None:
    """Its settings edited to name another primitive than its row, or a discriminator version
    that is not there: refused in one line before it is queued (it ran its whole training
    before failing at the end)."""
    import sqlite3

    from core.store.workspace import DB_NAME

    job = start(trained, ppo_spec(trained, "s", 20000))
    wait_until(lambda: get_job(trained, job.id).step >= 1024)
    cancel_job(trained, job.id)
    stopped = wait_job(trained, job.id)
    assert stopped.state == "cancelled", stopped.error
    good = get_job(trained, job.id).config
    for change, said in (
        ({"primitive": "../../evil"}, "its stored settings name the primitive"),
        ({"disc_version": 99}, "no discriminator version 99"),
    ):
        conn = sqlite3.connect(trained.root / DB_NAME)
        with conn:
            conn.execute("UPDATE jobs SET config = ? WHERE id = ?", (json.dumps(good | change), job.id))
        conn.close()
        with pytest.raises(PrimerError, match=f"job {job.id} cannot be resumed") as refused:
            resume_checked(trained, job.id)
        assert said in str(refused.value), refused.value
        assert get_job(trained, job.id).state == "cancelled"
