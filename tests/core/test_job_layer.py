"""The typed job layer: specs stored as JSON and read back, the settings of where jobs run,
the schema step that records each job's backend, and submit checks that refuse bad input the
same way wherever a job is started."""

import dataclasses
import json
import os
import sqlite3
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import pytest

from core.common.errors import PrimerError
from core.jobs import get_job, list_jobs
from core.jobs.kinds.discriminator import DiscriminatorSpec, discriminator_spec, submit_discriminator
from core.jobs.kinds.goal_primitive import GoalPrimitiveSpec, goal_primitive_spec, submit_goal_primitive
from core.jobs.kinds.reward_primitive import RewardPrimitiveSpec
from core.jobs.registry import kind_of, kinds, spec_of
from core.jobs.settings import (
    JobSettings,
    job_settings,
    overridden,
    save_settings,
    stored_settings,
)
from core.learn.discriminator import DiscriminatorConfig
from core.learn.ppo import PPOConfig
from core.learn.reward_model import RewardConfig
from core.store.workspace import Workspace

Run = Callable[..., tuple[int, str, str]]

SPECS = [
    DiscriminatorSpec(goal="g", discriminator=DiscriminatorConfig(ignore=(0, 2), members=2)),
    GoalPrimitiveSpec(
        primitive="p", goal="g", disc_version=3, steps=100, candidates=2, ppo=PPOConfig(n_envs=4)
    ),
    RewardPrimitiveSpec(
        primitive="t",
        steps=1000,
        reward="r",
        reward_version=2,
        rounds=3,
        judge_pairs=7,
        reward_config=RewardConfig(sources=("demo",), epochs=4),
        ppo=PPOConfig(net_arch=(32,), absorbing=True),
        teacher={"mistake": 0.1},
        stop_at=0.9,
        candidates=2,
        enough=0.8,
    ),
    RewardPrimitiveSpec(primitive="env", steps=10, true_reward=True),
]


@pytest.mark.parametrize("spec", SPECS, ids=lambda s: s.kind)
def test_specs_round_trip_through_json(spec: object) -> None:
    kind = kind_of(spec.kind)  # type: ignore[attr-defined]
    stored = json.loads(json.dumps(spec.to_json()))  # type: ignore[attr-defined]
    back = kind.spec.from_json(stored)
    assert back == spec and type(back) is type(spec)
    assert back.to_json() == stored


def test_every_kind_has_a_documented_spec() -> None:
    import dataclasses
    import inspect

    for kind in kinds().values():
        source = inspect.getsource(kind.spec)
        for f in dataclasses.fields(kind.spec):
            if f.name != "cpus":
                assert (
                    f"{f.name}" in source and '"""' in source.split(f"    {f.name}:", 1)[1].split("\n", 2)[1]
                )


def test_a_stored_spec_is_checked_when_read() -> None:
    good = SPECS[1].to_json()
    with pytest.raises(PrimerError, match="unknown setting steeps"):
        GoalPrimitiveSpec.from_json(good | {"steeps": 5})
    with pytest.raises(PrimerError, match="steps must be a whole number"):
        GoalPrimitiveSpec.from_json(good | {"steps": "100"})
    with pytest.raises(PrimerError, match="missing goal"):
        GoalPrimitiveSpec.from_json({k: v for k, v in good.items() if k != "goal"})
    with pytest.raises(PrimerError, match="n_envs"):
        GoalPrimitiveSpec.from_json(good | {"ppo": {"n_envs": 0}})
    with pytest.raises(PrimerError, match="must be an object"):
        GoalPrimitiveSpec.from_json([1, 2])
    with pytest.raises(PrimerError, match="chosen by"):
        RewardPrimitiveSpec.from_json(SPECS[2].to_json() | {"query": "loudest"})
    # Specs stored before a field existed take its default: an old discriminator job's config.
    assert DiscriminatorSpec.from_json({"goal": "g", "discriminator": {"ignore": [1]}}) == DiscriminatorSpec(
        goal="g", discriminator=DiscriminatorConfig(ignore=(1,))
    )


def test_settings_are_stored_overridden_and_checked(ws: Workspace) -> None:
    assert stored_settings(ws) == JobSettings() and job_settings(ws).slots == 1
    save_settings(ws, JobSettings(backend="ray", slots=3))
    assert stored_settings(ws) == JobSettings(backend="ray", slots=3)
    with overridden(backend="local", slots=None):
        assert job_settings(ws) == JobSettings(backend="local", slots=3)
    assert job_settings(ws).backend == "ray"
    with pytest.raises(PrimerError, match="one of local, ray"):
        JobSettings(backend="cloud")
    with pytest.raises(PrimerError, match="slots"):
        JobSettings(slots=0)
    with ws.transaction() as db:
        db.execute("UPDATE meta SET value = '{\"slots\": ' WHERE key = 'jobs'")
    with pytest.raises(PrimerError, match="--reset"):
        stored_settings(ws)


def test_backend_options_are_stored_by_their_backends_names_and_checked(ws: Workspace) -> None:
    from core.jobs.settings import OPTIONS_VAR, describe

    # Stored flat, as the workspace always stored them, every option with its default.
    raw = {"backend": "ray", "slots": 2, "ray_address": "head:6379", "ray_cpus": 0}
    settings = JobSettings.from_json(raw)
    assert settings.to_json() == raw and describe(settings) == "on Ray (head:6379), 2 at a time"
    assert JobSettings().to_json() == {"backend": "local", "slots": 1, "ray_address": "", "ray_cpus": 0}
    for bad, match in (
        ({"ray_port": 1}, "unknown job setting 'ray_port'"),
        ({"ray_cpus": -1}, "ray_cpus must be from 0 to 4,096"),
        ({"ray_cpus": True}, "ray_cpus must be from 0 to 4,096"),
        ({"ray_address": "a b"}, "ray_address must be a text without spaces"),
        ({"ray_address": "host:99999"}, r"a port from 1 to 65535\), not 'host:99999'"),
        ({"ray_address": "host"}, "a Ray address is HOST:PORT"),
    ):
        with pytest.raises(PrimerError, match=match):
            JobSettings(options=bad)
    with pytest.raises(PrimerError, match="unknown job settings ray_port"):
        JobSettings.from_json({"ray_port": 1})
    # A command's option reaches the job processes it starts through the environment, and the
    # workspace keeps its own setting.
    save_settings(ws, settings)
    with overridden(ray_address="other:1"):
        assert json.loads(os.environ[OPTIONS_VAR]) == {"ray_address": "other:1"}
        assert job_settings(ws).options["ray_address"] == "other:1"
    assert OPTIONS_VAR not in os.environ and stored_settings(ws) == settings
    os.environ[OPTIONS_VAR] = "{not json"
    try:
        with pytest.raises(PrimerError, match="is not JSON"):
            job_settings(ws)
    finally:
        del os.environ[OPTIONS_VAR]


def test_the_cli_shows_and_changes_the_settings(run_cli: Run) -> None:
    code, out, _ = run_cli("config", "--slots", "2", "--json")
    assert code == 0 and json.loads(out) == JobSettings(slots=2).to_json()
    code, out, _ = run_cli("jobs")
    assert code == 0 and "jobs run locally, 2 at a time" in out
    code, _, err = run_cli("config", "--backend", "cloud")
    assert code == 2 and "invalid choice" in err
    code, _, err = run_cli("config", "--slots", "0")
    assert code == 2 and "--slots must be from 1 to 4,096" in err
    code, out, _ = run_cli("config", "--reset", "--json")
    assert json.loads(out) == JobSettings().to_json()
    # Every backend's options are flags of `primer config`, named as they are stored.
    code, out, _ = run_cli("config", "--ray-address", "head:6379", "--ray-cpus", "3", "--json")
    assert code == 0 and json.loads(out) | {"backend": "local"} == json.loads(out)
    assert (json.loads(out)["ray_address"], json.loads(out)["ray_cpus"]) == ("head:6379", 3)
    code, _, err = run_cli("config", "--ray-cpus", "5000")
    assert code == 2 and "--ray-cpus must be from 0 to 4,096" in err
    code, out, _ = run_cli("config", "--ray-address", "", "--json")
    assert json.loads(out)["ray_address"] == ""


def test_a_job_records_the_backend_it_was_queued_on(trained: Workspace) -> None:
    from core.jobs import cancel_job, wait_job

    first = submit_goal_primitive(
        trained, replace(goal_primitive_spec(trained, "a", "stable", 100_000), candidates=1)
    )
    with overridden(backend="ray"):
        # Queued behind the running one (one slot): its row says where it will run.
        second = submit_goal_primitive(
            trained, replace(goal_primitive_spec(trained, "b", "stable", 64), candidates=1)
        )
    assert first.backend == "local" and first.state == "running"
    assert second.state == "queued" and second.backend == "ray" and second.where == "ray"
    spec = spec_of(second)
    assert isinstance(spec, GoalPrimitiveSpec) and spec.primitive == "b" and spec.steps == 64
    from tests.core.ppo_helpers import wait_until

    wait_until(lambda: get_job(trained, first.id).step > 0)
    for job in (second, first):
        cancel_job(trained, job.id)
    assert wait_job(trained, first.id).state == "cancelled"


def test_version_6_jobs_run_locally(tmp_path: Path) -> None:
    from core.store.schema import MIGRATIONS, SCHEMA

    db = sqlite3.connect(tmp_path / "primer.sqlite")
    db.executescript(SCHEMA)
    for v in range(2, 7):
        db.executescript(MIGRATIONS[v])
    db.executemany(
        "INSERT INTO meta VALUES (?, ?)",
        [("app", "primer-workspace"), ("schema_version", "6"), ("env_id", "CartPole-v1")],
    )
    db.execute(
        "INSERT INTO jobs (kind, name, state, config, created_at) VALUES ('ppo', 'x', 'done', '{}', 0)"
    )
    db.commit()
    db.close()
    with Workspace.open(tmp_path) as ws:
        (job,) = list_jobs(ws)
        assert job.backend == "local" and job.place == "" and job.where == "local"


def test_submit_checks_refuse_before_anything_is_queued(trained: Workspace, run_cli: Run) -> None:
    """The CLI and the TUI call the same submit functions: the same checks, the same words."""
    submit_goal_primitive(
        trained, replace(goal_primitive_spec(trained, "busy", "stable", 100_000), candidates=1)
    )
    cases: list[tuple[Callable[[], object], tuple[str, ...], str]] = [
        (
            lambda: submit_goal_primitive(trained, goal_primitive_spec(trained, "busy", "stable", 64)),
            ("train-primitive", "busy", "--goal", "stable", "--steps", "64"),
            "a job is already training 'busy'",
        ),
        (
            lambda: submit_goal_primitive(trained, goal_primitive_spec(trained, "n", "nope", 64)),
            ("train-primitive", "n", "--goal", "nope", "--steps", "64"),
            "no goal 'nope'",
        ),
        (
            lambda: submit_discriminator(trained, discriminator_spec(trained, "off")),
            ("train-discriminator", "off"),
            "label at least",
        ),
    ]
    jobs = len(list_jobs(trained))
    for call, argv, words in cases:
        with pytest.raises(PrimerError) as raised:
            call()
        assert words in str(raised.value)
        code, _, err = run_cli(*argv)
        assert code == 2 and str(raised.value) in " ".join(err.split()), err
    assert len(list_jobs(trained)) == jobs
    from core.jobs import cancel_job

    for job in list_jobs(trained):
        if job.state in ("queued", "running"):
            cancel_job(trained, job.id)


def test_the_ray_backend_without_ray_says_how_to_install_it(monkeypatch: pytest.MonkeyPatch) -> None:
    import sys

    from core.jobs.settings import JobSettings, executor_for

    monkeypatch.setitem(sys.modules, "ray", None)  # as if it were not installed
    with pytest.raises(PrimerError, match=r"pip install 'primer\[ray\]'"):
        executor_for("ray", JobSettings(backend="ray"))


def test_a_job_whose_backend_cannot_start_fails_with_its_reason(trained: Workspace) -> None:
    from core.jobs import wait_job

    save_settings(
        trained, JobSettings(backend="ray", options={"ray_address": "127.0.0.1:1"})
    )  # nothing listens
    job = wait_job(trained, submit_discriminator(trained, discriminator_spec(trained, "stable")).id)
    assert job.state == "failed" and "could not start or join the Ray cluster at 127.0.0.1:1" in job.error
    assert "Traceback" not in job.error


def test_every_kind_reports_a_typed_result(trained: Workspace) -> None:
    from core.jobs import wait_job
    from core.jobs.kinds.discriminator import DiscriminatorResult
    from core.jobs.registry import kind_of, kinds
    from core.learn.discriminator import get_discriminator_info

    assert all(dataclasses.is_dataclass(k.result) for k in kinds().values())
    job = wait_job(trained, submit_discriminator(trained, discriminator_spec(trained, "stable")).id)
    assert job.state == "done", job.error
    result = kind_of(job.kind).result_of(job.result)
    assert isinstance(result, DiscriminatorResult) and result.to_json() == job.result
    assert result.discriminator == get_discriminator_info(trained, "stable", result.discriminator.version)


def test_a_job_whose_row_is_removed_stops_at_its_next_report(ws: Workspace) -> None:
    """Removed outside Primer, or removed and its id given to a new job: the runner's next
    report stops the work, and never writes over the new job's row."""
    from core.jobs.context import JobContext
    from core.jobs.record import create_job

    job = create_job(ws, "ppo", "gone", {}, 10)
    with ws.transaction() as db:  # as the queue starts it, with this process as its runner
        db.execute("UPDATE jobs SET state = 'running', pid = ? WHERE id = ?", (os.getpid(), job.id))
    ctx = JobContext(ws, job)
    ctx.progress(1, 10, force=True)
    with ws.transaction() as db:
        db.execute("DELETE FROM jobs WHERE id = ?", (job.id,))
    with pytest.raises(PrimerError, match="no longer names this process"):
        ctx.progress(2, 10, force=True)
    newer = create_job(ws, "ppo", "newer", {}, 10)
    assert newer.id == job.id  # SQLite gives the removed id to the next row
    with ws.transaction() as db:
        db.execute("UPDATE jobs SET created_at = created_at + 1 WHERE id = ?", (newer.id,))
    with pytest.raises(PrimerError, match="no longer names this process"):
        ctx.progress(3, 10, force=True)
    assert get_job(ws, newer.id).step == 0
    ctx.close()


@pytest.mark.parametrize("change", ["pid = pid + 1", "state = 'failed'"])
def test_a_runner_whose_row_names_another_stops_and_stores_nothing(ws: Workspace, change: str) -> None:
    """Its pid changed outside Primer (then resumed: a second runner), or marked failed: the
    first runner's next report stops it, and it does not store its result."""
    from core.jobs.context import JobContext
    from core.jobs.record import create_job

    job = create_job(ws, "ppo", "taken", {}, 10)
    with ws.transaction() as db:
        db.execute("UPDATE jobs SET state = 'running', pid = ? WHERE id = ?", (os.getpid(), job.id))
    ctx = JobContext(ws, job)
    ctx.progress(1, 10, force=True)
    ctx.check_owned()
    with ws.transaction() as db:
        db.execute(f"UPDATE jobs SET {change} WHERE id = ?", (job.id,))
    for call in (lambda: ctx.progress(2, 10, force=True), ctx.check_owned):
        with pytest.raises(PrimerError, match="no longer names this process"):
            call()
    assert get_job(ws, job.id).step == 1
    ctx.close()


def test_a_new_job_given_a_removed_ones_id_starts_with_its_own_folder(ws: Workspace) -> None:
    from core.jobs.record import create_job, job_dir

    old = create_job(ws, "ppo", "old", {}, 10)
    job_dir(ws, old.id).mkdir(parents=True)
    (job_dir(ws, old.id) / "events.jsonl").write_text('{"step": 5}\n')
    with ws.transaction() as db:
        db.execute("DELETE FROM jobs WHERE id = ?", (old.id,))
    new = create_job(ws, "ppo", "new", {}, 10)
    assert new.id == old.id and not job_dir(ws, new.id).exists()
    assert (ws.root / "orphans" / "jobs" / str(old.id) / "events.jsonl").read_text() == '{"step": 5}\n'


def test_no_checkpoint_is_written_once_the_row_stops_naming_the_runner(tmp_path: Path) -> None:
    """The row is checked before every checkpoint write, the one at a cancel's end too: a
    runner whose row was removed (its folder may be a new job's by then) writes nothing there."""
    from core.jobs.kinds.training import train_ppo
    from core.learn.ppo import PPOConfig, make_vec_env

    class Work:
        dir = tmp_path / "ckpt"
        logs = tmp_path / "tb"
        cancel_requested = False
        reports = 0

        def progress(self, step: int, *, force: bool = False, **metrics: object) -> None:
            if force:
                self.reports += 1
                if self.reports > 1:  # the first, at the start, is still the runner's
                    raise PrimerError("no longer names this process")

        def saved(self) -> None:
            raise AssertionError("a checkpoint was written")

    cfg = PPOConfig(n_steps=32, batch_size=32, n_epochs=1, checkpoint_every=64)
    with pytest.raises(PrimerError, match="no longer names"):
        train_ppo(Work(), make_vec_env("CartPole-v1", {}, cfg), cfg, 256)  # type: ignore[arg-type]
    assert not (tmp_path / "ckpt" / "state.json").exists()


def test_a_run_that_ended_past_its_steps_resumes_as_finished(tmp_path: Path) -> None:
    """100 steps in rollouts of 32 end at 128, and so does the checkpoint: a resume takes it as
    the run's own, finished (it said the checkpoint was damaged)."""
    from core.jobs.kinds.training import train_ppo
    from core.learn.ppo import PPOConfig, make_vec_env

    class Work:
        dir = tmp_path / "ckpt"
        logs = tmp_path / "tb"
        cancel_requested = False

        def progress(self, step: int, *, force: bool = False, **metrics: object) -> None:
            return None

        def saved(self) -> None:
            return None

    cfg = PPOConfig(n_steps=32, batch_size=32, n_epochs=1, n_envs=1)
    first = train_ppo(Work(), make_vec_env("CartPole-v1", {}, cfg), cfg, 100)  # type: ignore[arg-type]
    assert first.num_timesteps == 128
    again = train_ppo(Work(), make_vec_env("CartPole-v1", {}, cfg), cfg, 100)  # type: ignore[arg-type]
    assert again.num_timesteps == 128


def test_a_run_cancelled_part_way_through_a_rollout_resumes_to_the_steps_one_run_takes(
    tmp_path: Path,
) -> None:
    """A cancel in the middle of a rollout: the steps of that rollout were never learned from,
    so its checkpoint counts the whole rollouts before it, and the resumed run ends at the steps
    one run takes (it ended a part rollout past them)."""
    import json

    from core.jobs.kinds.training import train_ppo
    from core.learn.ppo import PPOConfig, make_vec_env

    class Work:
        dir = tmp_path / "ckpt"
        logs = tmp_path / "tb"
        steps = 0
        stop_at: int | None = 70

        @property
        def cancel_requested(self) -> bool:
            self.steps += 1
            return self.stop_at is not None and self.steps >= self.stop_at

        def progress(self, step: int, *, force: bool = False, **metrics: object) -> None:
            reported.append(step)

        def saved(self) -> None:
            return None

    reported: list[int] = []
    cfg = PPOConfig(n_steps=32, batch_size=32, n_epochs=1, n_envs=1)
    work = Work()
    cut = train_ppo(work, make_vec_env("CartPole-v1", {}, cfg), cfg, 256)  # type: ignore[arg-type]
    assert cut.num_timesteps == 64  # two rollouts learned, the third's 6 steps not
    assert json.loads((work.dir / "state.json").read_text())["num_timesteps"] == 64
    # Stopped between its two files (or the count removed outside Primer): the weights' own
    # count is gone on from, not a fresh start over them.
    (work.dir / "state.json").unlink()
    work.stop_at, reported[:] = None, []
    again = train_ppo(work, make_vec_env("CartPole-v1", {}, cfg), cfg, 256)  # type: ignore[arg-type]
    assert reported[0] == 64
    assert again.num_timesteps == cfg.steps_run(256) == 256


def test_a_job_that_fails_before_its_backend_starts_names_no_place(ws: Workspace) -> None:
    """A crafted kind fails at once: its row is failed, and says it ran nowhere, not where an
    earlier run of that row did."""
    from core.jobs import wait_job
    from core.jobs.queue import pump
    from core.jobs.record import create_job, update_job

    job = create_job(ws, "bogus", "x", {}, 10)
    update_job(ws, job.id, place="elsewhere")
    pump(ws)
    after = wait_job(ws, job.id)
    assert after.state == "failed" and after.place == "" and "bogus" in after.error, after


def test_a_job_started_again_shows_no_place_of_its_last_runner(ws: Workspace) -> None:
    """A resumed job's row named its last runner's pid until the new one's first report."""
    from core.jobs.queue import pump
    from core.jobs.record import Job, create_job, update_job

    class Holds:
        def start(self, ws: Workspace, job: Job) -> int:
            return os.getpid()

        def alive(self, ws: Workspace, job: Job) -> bool:
            return True

        def cancel(self, ws: Workspace, job: Job) -> None:
            pass

    job = create_job(ws, "discriminator", "x", {}, 10)
    update_job(ws, job.id, place="pid 4242 on elsewhere")  # as a runner that ended left it
    pump(ws, Holds())
    after = get_job(ws, job.id)
    assert after.state == "running" and after.pid == os.getpid() and after.place == ""


def test_steps_that_are_not_whole_rollouts_are_said(trained: Workspace, run_cli: Run) -> None:
    from core.jobs import cancel_job, wait_job

    code, out, err = run_cli("train-primitive", "r", "--goal", "stable", "--steps", "1000", "--json")
    job = json.loads(out)
    ppo = job["config"]["ppo"]
    rollout = ppo["n_envs"] * ppo["n_steps"]
    cancel_job(trained, job["id"])
    wait_job(trained, job["id"])
    assert code == 0 and f"each run trains {rollout:,} steps, not 1,000" in err, err
    code, out, err = run_cli("train-primitive", "s", "--goal", "stable", "--steps", str(rollout), "--json")
    cancel_job(trained, json.loads(out)["id"])
    wait_job(trained, json.loads(out)["id"])
    assert code == 0 and "whole rollouts" not in err


def test_a_job_another_command_started_moments_ago_is_not_failed_as_gone(ws: Workspace) -> None:
    """Another app's job, forked on a loaded machine, does not look like a runner yet: this
    command leaves it running for `STARTING_GRACE`, and fails it once that has passed."""
    import subprocess
    import sys
    import time

    from core.jobs.queue import STARTING_GRACE, ProcessLauncher, reconcile
    from core.jobs.record import create_job, update_job

    other = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        job = create_job(ws, "discriminator", "x", {}, 10)
        update_job(ws, job.id, state="running", pid=other.pid, started_at=time.time())
        reconcile(ws, ProcessLauncher())
        assert get_job(ws, job.id).state == "running"
        update_job(ws, job.id, started_at=time.time() - STARTING_GRACE - 1)
        reconcile(ws, ProcessLauncher())
        assert get_job(ws, job.id).state == "failed"
    finally:
        other.kill()
        other.wait()


def test_a_cancelled_job_whose_runner_is_still_ending_is_not_resumed_beside_it(ws: Workspace) -> None:
    from core.jobs.queue import resume_job
    from core.jobs.record import Job, create_job, update_job

    class Ending:
        ended = False

        def start(self, ws: Workspace, job: Job) -> int:
            return os.getpid()

        def alive(self, ws: Workspace, job: Job) -> bool:
            return not self.ended

        def cancel(self, ws: Workspace, job: Job) -> None:
            pass

    job = create_job(ws, "discriminator", "x", {}, 10)
    update_job(ws, job.id, state="cancelled", pid=4242)
    launcher = Ending()
    with pytest.raises(PrimerError, match="last runner \\(pid 4242\\) is still ending"):
        resume_job(ws, job.id, launcher)
    assert get_job(ws, job.id).state == "cancelled"
    launcher.ended = True
    assert resume_job(ws, job.id, launcher).state in ("queued", "running")


def test_a_runner_the_workspace_refuses_at_open_says_why_in_its_own_row(
    ws: Workspace, ws_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """Another job's row damaged outside Primer: the runner cannot open the workspace, and its
    own row says so (it read as a process that died, the reason only in a traceback)."""
    import os
    import sqlite3

    from core.jobs import create_job, get_job
    from core.jobs import runner as runner_module

    damaged = create_job(ws, "discriminator", "stable", {}, 1)
    job = create_job(ws, "discriminator", "stable", {}, 1)
    with sqlite3.connect(ws_path / "primer.sqlite") as conn:
        conn.execute("UPDATE jobs SET state = 'running', pid = ? WHERE id = ?", (os.getpid(), job.id))
        conn.execute("UPDATE jobs SET step = 'abc' WHERE id = ?", (damaged.id,))
    monkeypatch.setattr(runner_module, "run_behind_people", lambda: None)
    assert runner_module.main(str(ws_path), job.id) == 1
    assert "holds text in step" in capsys.readouterr().err
    with sqlite3.connect(ws_path / "primer.sqlite") as conn:
        conn.execute("UPDATE jobs SET step = 0 WHERE id = ?", (damaged.id,))
    after = get_job(ws, job.id)
    assert after.state == "failed" and "holds text in step" in (after.error or "")


def test_a_cancel_or_resume_for_a_job_shown_is_refused_once_another_took_its_id(ws: Workspace) -> None:
    from core.jobs.queue import cancel_job
    from core.jobs.record import create_job, update_job
    from core.jobs.registry import resume_checked

    shown = create_job(ws, "discriminator", "stable", {"goal": "stable"}, total=1)
    update_job(ws, shown.id, state="cancelled")
    with ws.transaction() as db:  # removed outside Primer; the next job is given its id
        db.execute("UPDATE jobs SET created_at = created_at + 1, state = 'queued' WHERE id = ?", (shown.id,))
    for act, verb in ((cancel_job, "cancelled"), (resume_checked, "resumed")):
        with pytest.raises(PrimerError, match=f"no longer the job asked about.*nothing is {verb}"):
            act(ws, shown.id, created_at=shown.created_at)
    assert get_job(ws, shown.id).state == "queued"
