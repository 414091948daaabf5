"""Demonstrations: previews from the exact state, choices, comparisons, episodes, exact replay."""

import json
import sqlite3
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from core.common.errors import PrimerError
from core.feedback.demonstration import DemoSession, verify_demo
from core.feedback.previews import PreviewRunner, Segment, parse_menu
from core.store.comparisons import export_comparisons, import_comparisons, list_comparisons, load_segment
from core.store.demonstrations import close_stale_demos, get_demo
from core.store.effort import effort_summary
from core.store.episodes import get_episode, load_rollout
from core.store.replay import replay_difference, restore
from core.store.workspace import Workspace


def test_menu_parsing(demo_ws: Workspace) -> None:
    menu = parse_menu(demo_ws, "p1, p2,repeat:0")
    assert [m.label for m in menu] == ["p1", "p2", "repeat:0"]
    for bad, msg in [
        ("p1,nope", "no primitive 'nope'"),
        ("repeat:7", "not an action"),
        ("p1,p1", "twice"),
        ("", "empty"),
    ]:
        with pytest.raises(PrimerError, match=msg):
            parse_menu(demo_ws, bad)


def test_previews_start_at_the_exact_state(demo_ws: Workspace) -> None:
    menu = parse_menu(demo_ws, "p1,p2,repeat:2")
    s = DemoSession(demo_ws, menu, segment=15, seed=11)
    s.previews()
    chosen = s.choose(0)
    segs = s.previews()
    env, obs = restore(demo_ws.env_id, {}, 11, chosen.end_prefix)
    env.close()
    for seg in segs:
        assert np.array_equal(seg.observations[0], np.asarray(obs, dtype=np.float32))
        assert seg.seed == 11 and np.array_equal(seg.prefix, chosen.end_prefix)
    assert all(a == 2 for a in segs[2].actions)
    s.stop()
    s.close()


def test_choices_store_comparisons_and_an_episode_that_replays(demo_ws: Workspace) -> None:
    menu = parse_menu(demo_ws, "p1,p2,p3,p4")
    s = DemoSession(demo_ws, menu, segment=10, seed=21)
    picks = [0, 3, 1]
    chosen = []
    for k in picks:
        s.previews()
        chosen.append(s.choose(k, seconds=1.5))
    info = s.stop()
    s.close()
    assert info.state == "stopped" and info.choices == 3
    comps = list_comparisons(demo_ws, demo_id=s.id)
    assert len(comps) == 9 and {c.source for c in comps} == {"demo"}
    for d, k in enumerate(picks):
        mine = [c for c in comps if c.decision == d]
        assert {c.better_label for c in mine} == {menu[k].label}
        assert {c.worse_label for c in mine} == {m.label for i, m in enumerate(menu) if i != k}
        assert all(c.seconds == 1.5 and c.who == "person" for c in mine)
    ep = get_episode(demo_ws, info.episode_id or 0)
    assert ep.source == "demo" and ep.length == sum(len(c.actions) for c in chosen)
    ro = load_rollout(demo_ws, ep.id)
    assert np.array_equal(ro.actions, np.concatenate([c.actions for c in chosen]))
    # Left before the env ended it: stored as a step cap marks an episode, which doctor's replay
    # accepts; so is one stored unmarked before (nothing in it is wrong), but never a false end.
    assert ro.truncated and not ro.terminated
    assert replay_difference(demo_ws.env_id, demo_ws.env_kwargs, ro) is None
    assert replay_difference(demo_ws.env_id, demo_ws.env_kwargs, replace(ro, truncated=False)) is None
    assert replay_difference(demo_ws.env_id, demo_ws.env_kwargs, replace(ro, terminated=True)) is not None
    t = 0
    for c in chosen:  # the stored segments are exactly the episode's steps
        assert np.array_equal(ro.observations[t : t + len(c.actions) + 1], c.observations)
        t += len(c.actions)
    assert verify_demo(demo_ws, s.id) == []
    effort = effort_summary(demo_ws)
    assert effort["choices"]["demo"] == 3 and effort["seconds"]["demo"] == pytest.approx(4.5)


def test_verify_catches_a_changed_segment(demo_ws: Workspace) -> None:
    menu = parse_menu(demo_ws, "p1,p2")
    s = DemoSession(demo_ws, menu, segment=10, seed=5)
    s.previews()
    s.choose(1)
    s.stop()
    with demo_ws.transaction() as db:  # a sampling seed that does not match what was stored
        db.execute("UPDATE segments SET rng_seed = rng_seed + 1 WHERE demo_id = ? AND option = 0", (s.id,))
    assert any("option 1" in p for p in verify_demo(demo_ws, s.id))


def test_a_demonstration_of_more_than_ten_choices_verifies(demo_ws: Workspace) -> None:
    """Its decisions in order are 0 to 10, not 0, 1, 10, 2, ... (sorted as text they were, and
    every long demonstration was called changed outside Primer)."""
    s = DemoSession(demo_ws, parse_menu(demo_ws, "p1,p2"), segment=2, seed=5)
    for _ in range(11):
        s.previews()
        s.choose(0)
    s.stop()
    assert verify_demo(demo_ws, s.id) == []


def test_sampling_is_seeded_per_preview(demo_ws: Workspace) -> None:
    menu = parse_menu(demo_ws, "p1,p2")
    a = DemoSession(demo_ws, menu, segment=30, seed=3, policy_seed=99)
    b = DemoSession(demo_ws, menu, segment=30, seed=3, policy_seed=99)
    pa, pb = a.previews(), b.previews()
    assert all(np.array_equal(x.actions, y.actions) for x, y in zip(pa, pb, strict=True))
    resampled = a.resample()
    assert any(not np.array_equal(x.actions, y.actions) for x, y in zip(pa, resampled, strict=True))
    for s in (a, b):
        s.stop()
        s.close()


def test_start_from_a_recorded_step(demo_ws: Workspace) -> None:
    ro = load_rollout(demo_ws, 2)
    s = DemoSession(demo_ws, parse_menu(demo_ws, "p1,repeat:0"), segment=5, start=(2, 20))
    assert s.seed == ro.seed and s.step == 20
    first = s.previews()[0]
    assert np.array_equal(first.observations[0], ro.observations[20])
    s.choose(0)
    info = s.stop()
    s.close()
    assert info.start_episode == 2 and info.start_step == 20
    saved = load_rollout(demo_ws, info.episode_id or 0)
    assert np.array_equal(saved.actions[:20], ro.actions[:20]) and saved.length == 20 + len(first.actions)
    with pytest.raises(PrimerError, match="not a state"):
        DemoSession(demo_ws, parse_menu(demo_ws, "p1"), start=(2, ro.length))


def test_a_demonstration_ends_with_the_episode(demo_ws: Workspace) -> None:
    s = DemoSession(demo_ws, parse_menu(demo_ws, "repeat:0,repeat:2"), segment=400, seed=8)
    seg = s.previews()[0]
    assert seg.terminated  # engines off: the lander falls and the episode ends inside the segment
    s.choose(0)
    assert s.done and get_demo(demo_ws, s.id).state == "ended"
    with pytest.raises(PrimerError, match="ended"):
        s.previews()
    s.close()


def test_a_dead_process_leaves_its_choices_and_the_next_start_saves_its_episode(demo_ws: Workspace) -> None:
    s = DemoSession(demo_ws, parse_menu(demo_ws, "p1,p2"), segment=10, seed=9)
    s.previews()
    s.choose(0)
    s.previews()
    s.choose(1)
    with demo_ws.transaction() as db:  # as if the app that ran it had been killed
        db.execute("UPDATE demonstrations SET pid = 999999999 WHERE id = ?", (s.id,))
    assert close_stale_demos(demo_ws) == [s.id]
    info = get_demo(demo_ws, s.id)
    assert info.state == "stopped" and info.choices == 2
    assert load_rollout(demo_ws, info.episode_id or 0).length == 20
    assert len(list_comparisons(demo_ws, demo_id=s.id)) == 2


def test_comparisons_round_trip_as_jsonl(demo_ws: Workspace, tmp_path: Path, template_ws: Path) -> None:
    import shutil

    s = DemoSession(demo_ws, parse_menu(demo_ws, "p1,p2,p3"), segment=8, seed=4)
    for k in (2, 0):
        s.previews()
        s.choose(k)
    s.stop()
    out = tmp_path / "c.jsonl"
    assert export_comparisons(demo_ws, out) == (4, 0)
    other_root = tmp_path / "other"
    shutil.copytree(template_ws, other_root)
    with Workspace.open(other_root) as other:
        assert import_comparisons(other, out) == 4
        a, b = list_comparisons(demo_ws), list_comparisons(other)
        assert [(c.source, c.better_label, c.worse_label) for c in a] == [
            (c.source, c.better_label, c.worse_label) for c in b
        ]
        x, y = load_segment(demo_ws, a[0].better), load_segment(other, b[0].better)
        assert np.array_equal(x.observations, y.observations) and np.array_equal(x.prefix, y.prefix)
        lines = out.read_text().splitlines()
        bad = json.loads(lines[1])
        bad["worse"]["observations"][3][0] += 0.5
        tampered = tmp_path / "bad.jsonl"
        tampered.write_text("\n".join([lines[0], json.dumps(bad)]) + "\n")
        with pytest.raises(PrimerError, match=r"bad.jsonl:2: worse: step 2 does not replay"):
            import_comparisons(other, tampered)
        (tmp_path / "junk.jsonl").write_text(lines[0] + "\n{nope\n")
        with pytest.raises(PrimerError, match=r"junk.jsonl:2: not JSON"):
            import_comparisons(other, tmp_path / "junk.jsonl")
        assert len(list_comparisons(other)) == 4  # all or nothing


def test_worker_processes_give_the_same_previews(demo_ws: Workspace) -> None:
    from core.feedback.preview_worker import PreviewPool

    menu = parse_menu(demo_ws, "p1,p2,p3,repeat:1")
    seeds = [11, 12, 13, 14]
    prefix = np.asarray(load_rollout(demo_ws, 1).actions[:30])
    local = PreviewRunner(demo_ws, menu)
    pool = PreviewPool(demo_ws.root, menu, workers=2)
    try:
        a = local.run(101, prefix, 20, seeds, thumb_width=120)
        b = pool.run(101, prefix, 20, seeds, thumb_width=120)
        pool.prefetch([(101, s.end_prefix) for s in b])
        c = pool.run(101, prefix, 20, seeds, thumb_width=120)
    finally:
        local.close()
        pool.close()
    for x, y, z in zip(a, b, c, strict=True):
        assert x.label == y.label and np.array_equal(x.actions, y.actions)
        assert np.array_equal(x.observations, y.observations) and np.array_equal(
            y.observations, z.observations
        )
        assert x.frames is not None and y.frames is not None and np.array_equal(x.frames, y.frames)
        assert x.frames.shape == (len(x.actions) + 1, 80, 120, 3)


def test_previews_asked_from_threads_at_once_each_get_their_own(demo_ws: Workspace) -> None:
    """Keys in a burst start previews from several threads at once: each gets the previews it
    asked for (the threads read each other's answers from the pipes, out of step, and the app
    died unpickling them)."""
    import threading

    from core.feedback.preview_worker import PreviewPool

    menu = parse_menu(demo_ws, "p1,p2,repeat:1")
    prefix = np.asarray(load_rollout(demo_ws, 1).actions[:10])
    pool = PreviewPool(demo_ws.root, menu, workers=2)
    got: dict[int, list[Segment]] = {}
    errors: list[BaseException] = []

    def ask(k: int) -> None:
        try:
            got[k] = pool.run(101 + k, prefix, 5 + k, [1, 2, 3])
        except BaseException as exc:  # said by the assertion below
            errors.append(exc)

    try:
        threads = [threading.Thread(target=ask, args=(k,)) for k in range(6)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=120)
    finally:
        pool.close()
    assert not errors and sorted(got) == list(range(6)), errors
    assert all(len(s.actions) == 5 + k for k, segs in got.items() for s in segs)


def test_a_preview_worker_killed_is_said_not_waited_for(demo_ws: Workspace) -> None:
    """kill -9 of a worker (the OOM killer, a person): the next previews end in EOFError at
    once (or its pipe is reset), which the screen says, instead of waiting for an answer that never comes."""
    import os
    import signal
    import time

    from core.feedback.preview_worker import PreviewPool

    menu = parse_menu(demo_ws, "p1,p2")
    pool = PreviewPool(demo_ws.root, menu, workers=2)
    try:
        os.kill(pool.procs[1].pid, signal.SIGKILL)
        t0 = time.monotonic()
        with pytest.raises((EOFError, OSError)):  # its pipe reset, or its end seen
            pool.run(101, np.zeros(0, np.int64), 5, [1, 2])
        assert time.monotonic() - t0 < 30
    finally:
        pool.close()


def test_schema_has_the_demonstration_tables(demo_ws_path: Path) -> None:
    db = sqlite3.connect(demo_ws_path / "primer.sqlite")
    names = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    assert {"demonstrations", "segments", "comparisons"} <= names


def test_previews_of_other_envs_use_their_own_renderer(tmp_path: Path) -> None:
    with Workspace.create(tmp_path / "cp", "CartPole-v1") as ws:
        menu = parse_menu(ws, "repeat:0,repeat:1")
        runner = PreviewRunner(ws, menu)
        try:
            left, right = runner.run(3, np.zeros(0, dtype=np.int64), 5, [0, 0], thumb_width=120)
        finally:
            runner.close()
    assert left.frames is not None and left.frames.shape == (6, 80, 120, 3)
    assert left.observations[-1][0] < right.observations[-1][0]  # pushed left vs right
    assert not np.array_equal(left.frames[-1], right.frames[-1])


def test_a_choice_the_workspace_refuses_changes_nothing(demo_ws: Workspace, demo_ws_path: Path) -> None:
    """Another process holds the write lock: the choice is refused, and the return, seconds and
    end of the demonstration are as before; the same choice afterwards stores once."""
    menu = parse_menu(demo_ws, "p1,p2")
    s = DemoSession(demo_ws, menu, segment=10, seed=12)
    s.previews()
    demo_ws.wait_for_writers(0.2)
    holder = sqlite3.connect(demo_ws_path / "primer.sqlite", isolation_level=None)
    holder.execute("BEGIN IMMEDIATE")
    with pytest.raises(PrimerError, match="busy"):
        s.choose(0, seconds=3.0)
    assert (s.ret, s.seconds, s.decision, s.done) == (0.0, 0.0, 0, False)
    holder.execute("ROLLBACK")
    holder.close()
    chosen = s.choose(0, seconds=2.0)
    demo = get_demo(demo_ws, s.id)
    assert (demo.choices, demo.seconds) == (1, 2.0) and demo.ret == pytest.approx(chosen.ret)
