"""A failed write leaves no file behind; side-by-side recordings never share a seed; labelling
reports what it stored; a job log that is not UTF-8 is still read."""

import json
from pathlib import Path

import pytest

from core.envs.env import make_env
from core.jobs import create_job
from core.store.comparisons import Segment, store_comparisons
from core.store.episodes import RandomPolicy, list_episodes, record, reserve_seeds, rollout, store_episode
from core.store.workspace import Workspace
from tests.core.hostile import Run


def test_a_failed_store_removes_its_file(ws: Workspace, monkeypatch: pytest.MonkeyPatch) -> None:
    ro = rollout(ws.env_id, ws.env_kwargs, RandomPolicy(make_env(ws.env_id).action_space), 9, 9, max_steps=5)
    before = set(ws.path("episodes").iterdir())

    def refuse(*_: object) -> None:
        raise RuntimeError("disk full")

    monkeypatch.setattr("core.store.episodes.get_episode", refuse)
    with pytest.raises(RuntimeError):
        store_episode(ws, ro, "record", "random", None)
    monkeypatch.undo()
    # The row went in (its transaction committed before the failure): the file stays with it.
    assert len(set(ws.path("episodes").iterdir())) == len(before) + 1
    monkeypatch.setattr("core.store.comparisons.insert_comparison", refuse)
    seg = Segment(ws.env_id, 1, ro.actions[:0], ro.actions, ro.observations, ro.rewards, False, True, "x")
    with pytest.raises(RuntimeError):
        store_comparisons(ws, [(seg, seg, "judge", "person", None)], "import")
    assert not ws.path("segments").exists() or not list(ws.path("segments").iterdir())


def test_seeds_are_claimed_so_recordings_never_share_them(ws: Workspace, ws_path: Path) -> None:
    with Workspace.open(ws_path) as other:  # a second process, as far as SQLite is concerned
        a, b = reserve_seeds(ws, 300), reserve_seeds(other, 300)
    assert set(range(a, a + 300)).isdisjoint(range(b, b + 300))
    top = max(e.seed for e in list_episodes(ws))
    assert min(a, b) > top


def test_seeds_a_person_chose_are_claimed_before_they_are_recorded(ws: Workspace, ws_path: Path) -> None:
    """`record --seed 5000 --episodes 20` beside a plain `record`: the plain one, started
    while the first has stored only one episode, starts past all 20 seeds."""
    seen: list[int] = []

    def beside(info: object) -> None:  # the other command starts after the first episode is stored
        if not seen:
            with Workspace.open(ws_path) as other:
                seen.append(reserve_seeds(other, 3))

    record(ws, 20, seed=5000, on_episode=beside)
    assert seen and seen[0] >= 5020
    assert reserve_seeds(ws, 1) >= seen[0] + 3


def test_label_auto_reports_what_it_newly_stored(run_cli: Run) -> None:
    args = ("label-auto", "stable", "--preset", "lunarlander:stable", "--count", "20", "--seed", "5")
    code, out, _ = run_cli(*args, "--json")
    assert code == 0 and json.loads(out)["new"] == 20
    run_cli("unlabel", "stable", "1", "0:400")
    code, out, _ = run_cli(*args, "--json")
    again = json.loads(out)
    assert again["total"] == 20 and again["new"] <= 20


def test_job_logs_that_are_not_utf8_are_read(ws: Workspace, run_cli: Run) -> None:
    job = create_job(ws, "discriminator", "stable", {"goal": "stable"}, total=1)
    with ws.transaction() as db:  # a finished job: nothing is started
        db.execute("UPDATE jobs SET state = 'done' WHERE id = ?", (job.id,))
    log = ws.path(job.log_path)
    log.parent.mkdir(parents=True, exist_ok=True)
    log.write_bytes(b'{"step": 1, "total": 1, "metrics": {}}\n\xff\xfe garbage\n[1, 2]\n')
    code, out, err = run_cli("job", "logs", str(job.id), "--json")
    assert code == 0, err
    assert json.loads(out) == [{"step": 1, "total": 1, "metrics": {}}]
