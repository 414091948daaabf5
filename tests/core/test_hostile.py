"""Hostile and broken input, by category: each is refused with one line and exit 2, no
traceback, and the workspace exactly as it was."""

import errno
import hashlib
import io
import json
import os
import re
import shutil
import sqlite3
import subprocess
import sys
import time
import tracemalloc
import warnings
import zipfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

from core.common.errors import PrimerError
from core.common.seeds import DATA
from core.envs.env import make_env
from core.jobs.record import get_job
from core.store.goals import list_goals
from core.store.workspace import DB_NAME, Workspace
from tests.core.hostile import Run, assert_refused, refused_unchanged, snapshot

# -- crafted comparison files -------------------------------------------------------


def _segment(seed: int = 3, prefix: tuple[int, ...] = (0, 2), actions: tuple[int, ...] = (1, 2, 3)) -> dict:
    env = make_env("LunarLander-v3")
    obs, _ = env.reset(seed=seed)
    for a in prefix:
        obs, *_ = env.step(a)
    observations, rewards, term, trunc = [obs.tolist()], [], False, False
    for a in actions:
        obs, r, term, trunc, _ = env.step(a)
        observations.append(obs.tolist())
        rewards.append(float(r))
    env.close()
    return {
        "env_id": "LunarLander-v3",
        "seed": seed,
        "prefix": list(prefix),
        "actions": list(actions),
        "observations": observations,
        "rewards": rewards,
        "terminated": term,
        "truncated": trunc,
        "label": "p1",
        "rng_seed": None,
    }


def _line(**change: object) -> dict:
    return {
        "source": "judge",
        "who": "person",
        "seconds": 1.5,
        "better": _segment(),
        "worse": _segment(4),
    } | change


def _write(path: Path, *rows: dict | str) -> Path:
    path.write_text("".join((r if isinstance(r, str) else json.dumps(r)) + "\n" for r in rows))
    return path


def test_force_never_writes_over_another_workspace(run_cli: Run, ws_path: Path, tmp_path: Path) -> None:
    """`--export` with `--force` onto another workspace's database (or a new file in its folder):
    refused, the other workspace unchanged."""
    other = tmp_path / "other"
    Workspace.create(other, "LunarLander-v3").close()
    before = (other / DB_NAME).read_bytes()
    for target in (other / DB_NAME, other / "episodes" / "labels.jsonl"):
        code, _, err = run_cli("labels", "stable", "--export", str(target), "--force")
        assert code == 2 and f"inside the Primer workspace {other}" in err, err
    assert (other / DB_NAME).read_bytes() == before and not (other / "episodes" / "labels.jsonl").exists()


@pytest.mark.parametrize("name", ["../../../outside/pwn", "/tmp/outside/abs"])
def test_a_goal_name_primer_would_not_give_is_damage(run_cli: Run, ws_path: Path, name: str) -> None:
    """It names the goal's folders: a row renamed to climb out of them is refused where read,
    named by doctor, and nothing is trained or written for it."""
    conn = sqlite3.connect(ws_path / DB_NAME)
    with conn:
        conn.execute("UPDATE goals SET name = ? WHERE name = 'off'", (name,))
    conn.close()
    refused_unchanged(run_cli, ws_path, ("train-discriminator", name), "not one Primer gives a goal")
    code, out, _ = run_cli("doctor")
    assert code == 1 and "not one Primer gives a goal" in out, out
    assert not (ws_path / "models" / "discriminators" / "tmp").exists()


def test_a_valid_comparison_file_imports(run_cli: Run, tmp_path: Path) -> None:
    code, out, err = run_cli("comparisons", "import", str(_write(tmp_path / "ok.jsonl", _line())))
    assert code == 0 and "imported 1" in out, err
    saved = tmp_path / "bom.jsonl"  # as an editor that marks UTF-8 with a byte-order mark saves it
    saved.write_bytes(b"\xef\xbb\xbf" + json.dumps(_line(source="demo")).encode() + b"\n")
    code, out, err = run_cli("comparisons", "import", str(saved))
    assert code == 0 and "imported 1" in out, err


def test_a_comparison_stored_unchecked_with_other_states_is_said_when_the_true_one_comes(
    run_cli: Run, tmp_path: Path
) -> None:
    """Segments are matched by seed and actions; a copy stored with `--no-verify` that holds other
    states keeps out the one that replays, and the import says so instead of 'already held'."""
    tampered = _line()
    tampered["better"]["observations"][2][1] += 0.5
    code, out, err = run_cli(
        "comparisons", "import", str(_write(tmp_path / "t.jsonl", tampered)), "--no-verify"
    )
    assert code == 0 and "imported 1 comparison from" in out, err
    code, out, err = run_cli("comparisons", "import", str(_write(tmp_path / "ok.jsonl", _line())))
    assert code == 0 and "imported 0 comparisons" in out, err
    assert "1 of the comparisons the workspace holds already" in err and "`primer doctor`" in err, err
    code, out, err = run_cli("comparisons", "import", str(tmp_path / "t.jsonl"), "--no-verify")
    assert code == 0 and "imported 0" in out and "hold other states" not in err, err  # the same copy


def test_a_name_with_an_escape_is_quoted_with_its_escape_written_once(run_cli: Run) -> None:
    code, _, err = run_cli("config", "--ray-address", "\x1b[31m:1")
    assert code == 2 and "'\\x1b[31m:1'" in err and "\\\\x1b" not in err and "\x1b" not in err, err


def test_one_comparisons_file_imported_three_times_at_once_is_stored_once(
    ws_path: Path, tmp_path: Path
) -> None:
    """Each import found none of its lines stored before it wrote; the check inside the write
    keeps the second and third from storing them again (one judgement would weigh triple)."""
    path = _write(tmp_path / "c.jsonl", _line(), _line(source="demo", better=_segment(4), worse=_segment()))
    cmd = [
        sys.executable,
        "-m",
        "core",
        "comparisons",
        "import",
        str(path),
        "--no-verify",
        "-w",
        str(ws_path),
    ]
    root = Path(__file__).resolve().parents[2]
    procs = [
        subprocess.Popen(cmd, cwd=root, stdout=subprocess.PIPE, stderr=subprocess.PIPE) for _ in range(3)
    ]
    outs = [p.communicate(timeout=120) for p in procs]
    assert all(p.returncode == 0 for p in procs), outs
    with Workspace.open(ws_path) as ws:
        assert ws.query("SELECT COUNT(*) FROM comparisons")[0][0] == 2
        files = {r[0] for r in ws.query("SELECT DISTINCT path FROM segments")}
    assert {f"segments/{f.name}" for f in (ws_path / "segments").glob("*.npz")} == files  # no file of no row
    from core.store.comparisons import import_comparisons, load_segment, store_comparisons

    with Workspace.open(ws_path) as ws:
        assert import_comparisons(ws, path, verify=False) == 0
        (b, w), *_ = ws.query("SELECT better_id, worse_id FROM comparisons ORDER BY id")
        row = (load_segment(ws, int(b)), load_segment(ws, int(w)), "judge", "person", 1.5)
        # The check inside the write alone, as when another writer stored it after this one looked.
        assert store_comparisons(ws, [row], "import", unique=True) == 0
        assert ws.query("SELECT COUNT(*) FROM comparisons")[0][0] == 2


def test_crafted_comparison_files_are_refused(run_cli: Run, ws_path: Path, tmp_path: Path) -> None:
    good = _line()
    dup = json.loads(json.dumps(good))
    dup["better"]["observations"][1][1] = 0.5  # a copy of a line already seen, one number changed
    rewards = json.loads(json.dumps(good))
    rewards["better"]["rewards"][0] = 1000.0
    ended = json.loads(json.dumps(good))
    ended["worse"]["terminated"] = True
    bad_prefix = json.loads(json.dumps(good))
    bad_prefix["better"]["prefix"] = [0, 9]
    neg_prefix = json.loads(json.dumps(good))
    neg_prefix["better"]["prefix"] = [-1]
    label = json.loads(json.dumps(good))
    label["worse"]["label"] = "p1\nfake"
    huge = json.loads(json.dumps(good))
    huge["worse"]["observations"][2][0] = 1e300
    nested = json.loads(json.dumps(good))
    nested["better"]["rewards"] = [[r] for r in nested["better"]["rewards"]]
    text = json.loads(json.dumps(good))
    text["better"]["rewards"] = "1234"
    cases: list[tuple[list[dict | str], str]] = [
        ([nested], "'rewards' must be a list of numbers"),
        ([text], "'rewards' must be a list of numbers"),
        ([good, dup], ":2: better: step 0 does not replay"),
        ([rewards], "reward at step 0"),
        ([ended], "terminated=True"),
        ([json.dumps(good).replace('"seconds": 1.5', '"seconds": NaN')], "not JSON"),
        ([_line(seconds=-3)], "'seconds'"),
        ([_line(seconds=1e300)], "'seconds'"),
        ([bad_prefix], "'prefix': action 9"),
        ([neg_prefix], "'prefix': action -1"),
        ([_line(better=_segment() | {"seed": -1})], "'seed'"),
        ([_line(better=_segment() | {"seed": 2**70})], "'seed'"),
        ([_line(worse=_segment(4) | {"rng_seed": 2**80})], "'rng_seed' must be an integer from 0 to 2**63-1"),
        ([label], "control characters"),
        ([huge], "within float32's range"),
        ([_line(who="")], "'who'"),
        (
            [_line(better={k: v for k, v in _segment().items() if k != "observations"})],
            "has no 'observations'",
        ),
        ([_line(better=_segment() | {"observations": [[0.0] * 8, [0.0]]})], "rows of one length each"),
        ([_line(better=_segment() | {"observations": {"a": 1}})], "rows of one length each"),
        ([_line(better=_segment() | {"actions": [9] * len(_segment()["actions"])})], "action 9 at step 0"),
        (["[" * 100_000 + "]" * 100_000], "nested too deeply"),
        ([], "no comparisons"),
    ]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a warning would be a second line on a user's stderr
        for i, (rows, words) in enumerate(cases):
            path = _write(tmp_path / f"c{i}.jsonl", *rows)
            refused_unchanged(run_cli, ws_path, ("comparisons", "import", str(path)), words)
    # What the file says alone is checked without a replay too.
    nine = _segment() | {"actions": [9] * len(_segment()["actions"])}
    path = _write(tmp_path / "nine.jsonl", _line(better=nine))
    args = ("comparisons", "import", str(path), "--no-verify")
    refused_unchanged(run_cli, ws_path, args, "action 9 at step 0")
    (tmp_path / "latin1.jsonl").write_bytes(b'{"source": "judge", "who": "J\xe9r\xf4me"}\n')
    refused_unchanged(run_cli, ws_path, ("comparisons", "import", str(tmp_path / "latin1.jsonl")), "UTF-8")
    assert not list((ws_path / "segments").glob("*")) if (ws_path / "segments").exists() else True


# -- overwrites and temporary files --------------------------------------------------------


def test_outputs_never_overwrite_without_force_nor_the_workspace(
    run_cli: Run, ws_path: Path, tmp_path: Path
) -> None:
    keep = tmp_path / "keep.txt"
    keep.write_text("mine")
    db = str(ws_path / DB_NAME)
    cases = [
        (("export-episode", "1", "--out", db), "inside the workspace"),
        (("export-episode", "1", "--out", db, "--force"), "inside the workspace"),
        (("frame", "1", "0", "--out", str(ws_path / "f.png")), "inside the workspace"),
        (("export-episode", "1", "--out", str(keep)), "--force"),
        (("frame", "1", "0", "--out", str(keep)), "--force"),
        (("labels", "stable", "--export", str(keep)), "--force"),
        (("comparisons", "export", str(keep)), "--force"),
    ]
    for args, words in cases:
        refused_unchanged(run_cli, ws_path, args, words)
    assert keep.read_text() == "mine"
    code, _, err = run_cli("labels", "stable", "--export", str(keep), "--force")
    assert code == 2 and "no labels to export" in err and keep.read_text() == "mine", err  # none to write
    assert run_cli("label", "stable", "1", "0", "--positive")[0] == 0
    code, _, err = run_cli("labels", "stable", "--export", str(keep), "--force")
    assert code == 0 and json.loads(keep.read_text())["positive"] is True, err
    # Through a folder of the workspace linked elsewhere, the path is still the workspace's.
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (ws_path / "models").symlink_to(elsewhere, target_is_directory=True)
    for args in (
        ("frame", "1", "0", "--out", str(ws_path / "models" / "f.png")),
        ("export-episode", "1", "--out", str(ws_path / "models" / "e.npz")),
    ):
        code, _, err = run_cli(*args)
        assert code == 2 and "inside the workspace" in err, (args, err)
    assert not any(elsewhere.iterdir())


def test_planted_symlinks_are_never_written_through(run_cli: Run, tmp_path: Path) -> None:
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    out_dir = tmp_path / "d"
    out_dir.mkdir()
    for name in (".out.npz.tmp", f".out.npz.{os.getpid()}.tmp"):
        (out_dir / name).symlink_to(victim)
    assert run_cli("export-episode", "1", "--out", str(out_dir / "out.npz"))[0] == 0
    (out_dir / "link.png").symlink_to(victim)
    assert run_cli("frame", "1", "0", "--out", str(out_dir / "link.png"), "--force")[0] == 0
    assert victim.read_text() == "precious"
    assert not (out_dir / "link.png").is_symlink() and (out_dir / "out.npz").stat().st_size > 0


# -- bad output paths ---------------------------------------------------------------------


def test_bad_output_paths(run_cli: Run, ws_path: Path, tmp_path: Path) -> None:
    a_file = tmp_path / "file"
    a_file.write_text("x")
    cases = [
        (("frame", "1", "0", "--out", "."), "is a folder"),
        (("frame", "1", "0", "--out", ""), "empty"),
        (("frame", "1", "0", "--out", str(a_file / "x.png")), "not a folder"),
        (("labels", "stable", "--export", "/nope/x.jsonl"), "does not exist"),
        (("export-episode", "1", "--out", str(tmp_path / "missing" / "e.npz")), "does not exist"),
    ]
    for args, words in cases:
        refused_unchanged(run_cli, ws_path, args, words)
    from core.cli import main

    code = main(["init", "--env", "LunarLander-v3", "-w", str(a_file)])
    assert code == 2 and a_file.read_text() == "x"


def test_a_home_folder_that_does_not_exist(
    run_cli: Run, ws_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """`~user` of no user, as the workspace, in PRIMER_WORKSPACE, or as an output path."""
    from core.cli import main

    refused_unchanged(run_cli, ws_path, ("frame", "1", "0", "--out", "~nosuchuser/x.png"), "no such user")
    assert main(["episodes", "-w", "~nosuchuser/ws"]) == 2
    assert_refused((2, "", capsys.readouterr().err), "the workspace", "no such user")
    monkeypatch.setenv("PRIMER_WORKSPACE", "~nosuchuser/ws")
    assert main(["episodes"]) == 2
    assert_refused((2, "", capsys.readouterr().err), "PRIMER_WORKSPACE", "no such user")
    monkeypatch.setenv("PRIMER_WORKSPACE", "")  # a slip, as `-w ''` is: never the default workspace
    assert main(["init", "--env", "CartPole-v1"]) == 2
    assert_refused((2, "", capsys.readouterr().err), "PRIMER_WORKSPACE is set but empty")


def test_a_job_row_whose_config_is_not_json(run_cli: Run, ws_path: Path) -> None:
    """`jobs` and `job resume` say which job and column in one line; `doctor` finds it."""
    conn = sqlite3.connect(ws_path / DB_NAME)
    conn.execute(
        "INSERT INTO jobs (id, kind, name, state, config, created_at)"
        " VALUES (7, 'ppo', 'x', 'failed', 'not json', 0)"
    )
    conn.commit()
    conn.close()
    code, out, err = run_cli("jobs")  # the other jobs are listed (none here), the damaged one said
    assert code == 1 and "no other jobs" in out and "Traceback" not in err
    assert err.count("\n") == 1 and all(w in err for w in ("job 7", "config", "not JSON"))
    refused_unchanged(run_cli, ws_path, ("job", "resume", "7"), "job 7", "not JSON")
    _, out, _ = run_cli("doctor")
    assert "job 7: its config" in out


@pytest.mark.parametrize(
    ("sql", "words", "listing"),
    [
        (
            "INSERT INTO jobs (id, kind, name, state, config, created_at, started_at)"
            " VALUES (7, 'ppo', 'x', 'failed', '{}', 0, -1e308)",
            "job 7: its started_at",
            "jobs",
        ),
        (
            "INSERT INTO jobs (id, kind, name, state, config, created_at, step) VALUES (7, 'ppo', 'x',"
            " 'failed', '{}', 0, -5)",
            "job 7: its step",
            "jobs",
        ),
        ("UPDATE episodes SET seed = 1000000000000000000 WHERE id = 2", "episode 2: its seed", "episodes"),
        ("UPDATE episodes SET terminated = 5 WHERE id = 2", "episode 2: its terminated", "episodes"),
    ],
)
def test_numbers_no_row_of_primer_holds(
    run_cli: Run, ws_path: Path, sql: str, words: str, listing: str
) -> None:
    """A job's time before 1970 or after 1e11 s (it makes the job's duration), a 60-bit seed:
    the row is left out and named, never shown as a 309-digit duration or a cut seed. (An
    episode's creation time is only shown: `test_times_no_clock_can_show`.)"""
    conn = sqlite3.connect(ws_path / DB_NAME)
    with conn:
        conn.execute(sql)
    conn.close()
    code, out, err = run_cli(listing)
    assert code == 1 and words in err and err.count("\n") == 1, (out, err)
    assert "e+308" not in out and "1000000000000000000" not in out
    code, out, _ = run_cli("doctor")
    assert code == 1 and words.split(":")[0] in out


def test_the_workspace_env_changed_outside_primer(run_cli: Run, ws_path: Path) -> None:
    """meta's env_id set to another env: its episodes are refused where read, and `doctor`
    says how many are of which env, instead of a discriminator trained on the wrong inputs."""
    conn = sqlite3.connect(ws_path / DB_NAME)
    with conn:
        conn.execute("UPDATE meta SET value = 'CartPole-v1' WHERE key = 'env_id'")
    conn.close()
    refused_unchanged(
        run_cli, ws_path, ("label", "stable", "1", "0:7", "--positive"), "is of LunarLander-v3, not of"
    )
    code, out, err = run_cli("episodes")
    assert code == 1 and "no other episodes" in out and err.count("\n") == 6, err
    code, out, _ = run_cli("doctor")
    assert code == 1 and "6 episodes of 'LunarLander-v3', not of the workspace's env 'CartPole-v1'" in out


@pytest.mark.parametrize(
    ("settings", "words"),
    [('{"continuous": true}', "step() failed"), ('{"enable_wind": true}', "does not match a reset")],
)
def test_the_workspace_env_settings_changed_outside_primer(
    run_cli: Run, ws_path: Path, settings: str, words: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """meta's env settings changed to another action space, or to other dynamics: the stored
    episodes are records of another env, and `doctor` replays them and says so (three named,
    the rest counted; past its step budget it says how many it replayed)."""
    conn = sqlite3.connect(ws_path / DB_NAME)
    with conn:
        conn.execute("UPDATE meta SET value = ? WHERE key = 'env_kwargs'", (settings,))
    conn.close()
    code, out, _ = run_cli("doctor")
    assert code == 1 and out.count("does not replay under the workspace's env settings") == 3, out
    assert words in out and "3 more episodes do not replay either" in out, out
    monkeypatch.setattr("core.cli.doctor.REPLAY_STEPS", 1)
    code, out, _ = run_cli("doctor")
    assert code == 0 and "0 episodes replayed (1 env steps); 6 more were checked" in out, out


def test_numbers_too_long_for_their_reader(run_cli: Run, ws_path: Path, tmp_path: Path) -> None:
    """A 400-digit integer or a float past the largest double, in a labels or comparisons file:
    one line, before anything converts it."""
    big = "9" * 400
    label = '{"goal": "stable", "episode": 1, "step": 4, "positive": true, "created_at": %s}'
    for text, words in ((label % big, "400 digits"), (label % "1e999", "too large")):
        path = tmp_path / "labels.jsonl"
        path.write_text(text + "\n")
        refused_unchanged(run_cli, ws_path, ("labels", "import", str(path)), words)
    line = json.dumps(_line()).replace('"seconds": 1.5', f'"seconds": {big}')
    path = tmp_path / "comparisons.jsonl"
    path.write_text(line + "\n")
    refused_unchanged(run_cli, ws_path, ("comparisons", "import", str(path)), "400 digits")


def test_a_stored_job_config_past_its_bounds_is_not_resumed(run_cli: Run, ws_path: Path) -> None:
    """A row changed to 4.6e18 steps: `job resume` refuses it before anything is queued."""
    from core.jobs import create_job, get_job, update_job
    from core.jobs.kinds.goal_primitive import GoalPrimitiveSpec
    from core.learn.ppo import PPOConfig

    spec = GoalPrimitiveSpec(primitive="x", goal="stable", disc_version=1, steps=1024, ppo=PPOConfig())
    config = spec.to_json() | {"steps": 2**62 - 1}
    with Workspace.open(ws_path) as ws:
        job = create_job(ws, "ppo", "x", config, 1024)
        update_job(ws, job.id, state="failed")
    refused_unchanged(run_cli, ws_path, ("job", "resume", str(job.id)), "steps must be from 1 to")
    with Workspace.open(ws_path) as ws:
        assert get_job(ws, job.id).state == "failed"


@pytest.mark.parametrize(
    ("field", "value", "said"),
    [
        ("support_of", "foo", "support_of must be one of labels, positives"),
        ("support_of", 5, "support_of must be str"),
        ("members", 0, "members must be an integer from 1 to 32"),
        ("hidden", [64, 0], "hidden must be 1 to 8 widths"),
        ("holdout", 0.9, "holdout must be a number from 0.01 to 0.5"),
        ("max_epochs", 10**12, "max_epochs must be an integer from 1 to 100,000"),
    ],
)
def test_a_stored_discriminator_job_out_of_range_is_not_resumed(
    run_cli: Run, ws_path: Path, field: str, value: object, said: str
) -> None:
    """Refused before anything is queued, not met at the end of its fit; `doctor` names the row."""
    from core.jobs import create_job, get_job, update_job
    from core.jobs.kinds.discriminator import DiscriminatorSpec

    config = DiscriminatorSpec(goal="stable").to_json()
    config["discriminator"][field] = value
    with Workspace.open(ws_path) as ws:
        job = create_job(ws, "discriminator", "stable", config, 1)
        update_job(ws, job.id, state="failed")
    refused_unchanged(run_cli, ws_path, ("job", "resume", str(job.id)), said)
    code, out, _ = run_cli("doctor")
    assert code == 1 and f"job {job.id}" in out and said in out, out
    with Workspace.open(ws_path) as ws:
        assert get_job(ws, job.id).state == "failed"


# -- numbers: negative, huge, and ranges checked before they are expanded -----------------


def test_bad_numbers(run_cli: Run, ws_path: Path) -> None:
    cases = [
        (("record", "--episodes", "1", "--seed", "-1"), "seed"),
        (("record", "--episodes", "1", "--seed", str(2**63)), "seed"),
        (("record", "--episodes", "1", "--seed", "4294967296"), "seed"),
        (("record", "--episodes", "-3"), "episodes"),
        (("episode", "99999999999999999999"), "episode"),
        (("episode", "-1"), "episode"),
        (("label", "stable", "1", "0:1000000000", "--positive"), "outside"),
        (("label", "stable", "1", "0:99999999999999999999", "--positive"), "step range"),
        (("frame", "1", "0", "--width", "1000000000", "--out", "/tmp/never.png"), "width"),
        (("label-auto", "stable", "--preset", "lunarlander:stable", "--count", "-5"), "count"),
        (("record", "--episodes"), "expected one argument"),
    ]
    for args, words in cases:
        refused_unchanged(run_cli, ws_path, args, words)
    assert not Path("/tmp/never.png").exists()


def test_the_largest_data_seed_leaves_record_working(run_cli: Run) -> None:
    assert run_cli("record", "--episodes", "1", "--seed", str(DATA.stop - 1))[0] == 0
    code, out, err = run_cli("record", "--episodes", "1", "--json")
    assert code == 0, err
    assert json.loads(out)[0]["seed"] in DATA


def test_bad_ppo_settings_are_refused_before_queueing(run_cli: Run, ws_path: Path) -> None:
    base = ("train-primitive", "x", "--goal", "stable", "--steps", "100")
    for extra, words in (
        (("--n-envs", "-2"), "n-envs"),
        (("--n-envs", "0"), "n_envs"),
        (("--n-steps", "1", "--n-envs", "1"), "n_steps * n_envs"),
        (("--n-steps", "0"), "n_steps"),
    ):
        refused_unchanged(run_cli, ws_path, (*base, *extra), words)


# -- names ----------------------------------------------------------------------------------


def test_names_with_newlines_or_control_characters(run_cli: Run, ws_path: Path) -> None:
    for name in ("left\n", "le\nft", "a\tb", "x\x1b[31m", "", "import", "../up"):
        refused_unchanged(
            run_cli, ws_path, ("goal", "add", name), "goal name" if name != "import" else "reserved"
        )
    refused_unchanged(run_cli, ws_path, ("goal", "add", "left", "--description", "two\nlines"), "newlines")
    assert not [p for p in ws_path.rglob("*") if "\n" in p.name]


# -- presets -----------------------------------------------------------------------------


def test_presets_are_only_shipped_files(run_cli: Run, ws_path: Path, tmp_path: Path) -> None:
    evil = tmp_path / "evil.json"
    evil.write_text(json.dumps({"goals": {"g": {"all": []}}}))
    for preset in (f"{tmp_path}/evil:g", "../../../tmp/evil:g", "lunarlander:nope", "nocolon"):
        args = ("label-auto", "stable", "--preset", preset, "--count", "5")
        refused_unchanged(run_cli, ws_path, args, "preset")


@pytest.mark.parametrize(
    ("goal", "words"),
    [
        ({"all": []}, "non-empty"),
        ({"all": [{"obs": 99, "lt": 1}]}, "component 99"),
        ({"all": [{"obs": -1, "lt": 1}]}, "index"),
        ({"all": [{"obs": 1, "lt": "x"}]}, "finite number"),
        ({"all": [{"obs": 1, "lt": 1, "gt": 2}]}, "malformed"),
        ({"all": [{"action": 0, "eq": 0}]}, "obs+action"),
        ({"features": "pixels", "all": [{"obs": 1, "lt": 1}]}, "features"),
        ({"all": "everything"}, "non-empty"),
    ],
)
def test_malformed_presets(goal: dict, words: str, tmp_path: Path) -> None:
    from core.common.errors import PrimerError
    from core.store.presets import load_preset

    (tmp_path / "mine.json").write_text(json.dumps({"env_id": "LunarLander-v3", "goals": {"g": goal}}))
    with pytest.raises(PrimerError, match=re.escape(words)):
        p = load_preset("mine:g", tmp_path)
        p.holds(np.zeros((3, 8)), np.zeros(3))


# -- stored env ids ---------------------------------------------------------------------


def _set_meta(ws_path: Path, key: str, value: str) -> None:
    db = sqlite3.connect(ws_path / DB_NAME)
    db.execute("UPDATE meta SET value = ? WHERE key = ?", (value, key))
    db.commit()
    db.close()


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("env_id", "this:LunarLander-v3"),
        ("env_id", "NoSuchEnv-v0"),
        ("env_kwargs", "[1, 2]"),
        ("env_kwargs", "{nope"),
        ("env_kwargs", '{"enable_wind": true, "wind_power": NaN}'),
        ("env_kwargs", '{"turbulence_power": Infinity}'),
        ("env_kwargs", '{"enable_wind": "\\u001b]0;x\\u0007"}'),
    ],
)
def test_stored_env_ids_are_validated(
    run_cli: Run, ws_path: Path, key: str, value: str, capsys: pytest.CaptureFixture[str]
) -> None:
    _set_meta(ws_path, key, value)
    refused_unchanged(run_cli, ws_path, ("record", "--episodes", "1"), "environment")
    assert "Zen of Python" not in capsys.readouterr().out


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ('{"nosuch": 1}', "unexpected keyword argument 'nosuch'"),
        ('{"gravity": "down"}', "where LunarLander-v3 takes float"),
        ('{"gravity": 1e300}', "must be between -12 and 0"),
        ('{"enable_wind": true, "wind_power": 1e308}', "reset() failed"),
        ('{"enable_wind": "no"}', "where LunarLander-v3 takes bool"),
    ],
)
def test_stored_env_settings_the_env_refuses(run_cli: Run, ws_path: Path, kwargs: str, words: str) -> None:
    """Settings that are JSON but that the env's constructor refuses: one line, doctor finds them."""
    _set_meta(ws_path, "env_kwargs", kwargs)
    for args in (("record", "--episodes", "1"), ("frame", "1", "0", "--out", "/tmp/never.png")):
        refused_unchanged(run_cli, ws_path, args, words)
    code, out, _ = run_cli("doctor", "--json")
    assert code != 0 and any(words in f["problem"] for f in json.loads(out)["findings"]), out


# -- malformed imports -----------------------------------------------------------------------


def test_malformed_episode_files(run_cli: Run, ws_path: Path, tmp_path: Path) -> None:
    ok = tmp_path / "ok.npz"
    assert run_cli("export-episode", "2", "--out", str(ok))[0] == 0
    with np.load(ok) as data:
        good = {k: data[k] for k in data.files if k != "_sha256"}

    def variant(name: str, **change: np.ndarray) -> Path:
        path = tmp_path / f"{name}.npz"
        np.savez(path, **(good | change))
        return path

    n = len(good["actions"])
    cases = [
        (variant("range", actions=np.full(n, 7)), "action 7"),
        (variant("neg", actions=np.full(n, -1)), "action -1"),
        (variant("scalar", actions=np.asarray(1)), "arrays"),
        (variant("twod", actions=np.zeros((n, 2), dtype=np.int64)), "one integer per step"),
        (variant("obs", observations=np.zeros((n + 1, 3), dtype=np.float32)), "shape"),
        (variant("seed", seed=np.asarray(-5)), "seed"),
        (variant("flag", terminated=np.asarray([True, False])), "terminated"),
    ]
    truncated = tmp_path / "cut.npz"
    truncated.write_bytes(ok.read_bytes()[:200])
    empty = tmp_path / "empty.npz"
    empty.write_bytes(b"")
    cases += [(truncated, "cannot read"), (empty, "cannot read"), (tmp_path, "not a file")]
    for path, words in cases:
        refused_unchanged(run_cli, ws_path, ("import-episode", str(path)), words)


def test_episode_files_that_lie(run_cli: Run, ws_path: Path, tmp_path: Path) -> None:
    """Well-formed files whose fields are not what a replay of their actions gives."""
    ok = tmp_path / "ok.npz"
    assert run_cli("export-episode", "2", "--out", str(ok))[0] == 0
    with np.load(ok) as data:
        good = {k: data[k] for k in data.files if k != "_sha256"}
    assert bool(good["terminated"]) and not bool(good["truncated"])

    def variant(name: str, **change: np.ndarray | None) -> Path:
        path = tmp_path / f"{name}.npz"
        np.savez(path, **{k: v for k, v in (good | change).items() if v is not None})
        return path

    n = len(good["actions"])
    inf, big = good["rewards"].copy(), good["rewards"].copy()
    inf[3], big[-1] = np.inf, 1e6
    huge = good["observations"].astype(np.float64)
    huge[4, 0] = 1e300
    cut = {
        "actions": good["actions"][:5],
        "observations": good["observations"][:6],
        "rewards": good["rewards"][:5],
    }
    after = {
        "actions": np.concatenate([good["actions"], np.zeros(300, dtype=good["actions"].dtype)]),
        "observations": np.concatenate([good["observations"], np.repeat(good["observations"][-1:], 300, 0)]),
        "rewards": np.concatenate([good["rewards"], np.zeros(300)]),
    }
    cases = [
        (variant("inf", rewards=inf), "the reward at step 3 is inf"),
        (variant("big", rewards=big), f"the reward at step {n - 1} is 1000000.0"),
        (variant("neither", terminated=np.asarray(False)), "terminated=True, truncated=False"),
        (variant("cut", **cut), "but the env has not ended after its 5 actions"),
        (variant("after", **after), "300 more action(s) follow"),
        (variant("no-flag", terminated=None), "missing array 'terminated'"),
        (variant("escape", policy=np.asarray("ok\x1b]0;owned\x07")), "control characters"),
        (variant("long", policy=np.asarray("p" * 5000)), "at most 200 characters"),
        (variant("policy-array", policy=np.asarray(["a", "b"])), "'policy' must be one string"),
        (variant("huge", observations=huge), "within float32's range"),
    ]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a warning would be a second line on a user's stderr
        for path, words in cases:
            refused_unchanged(run_cli, ws_path, ("import-episode", str(path)), words)
    # Cut short and marked so (as a step cap marks it), the episode is what it says it is.
    code, _, err = run_cli(
        "import-episode",
        str(variant("capped", **cut, truncated=np.asarray(True), terminated=np.asarray(False))),
    )
    assert code == 0, err


def test_malformed_label_files(run_cli: Run, ws_path: Path, tmp_path: Path) -> None:
    row = {"goal": "stable", "episode": 1, "step": 0, "positive": True}
    cases = [
        (json.dumps(row | {"created_at": 1.0}).replace("1.0", "NaN"), "not valid JSON"),
        (json.dumps(row | {"episode": 2**70}), "out of range"),
        (json.dumps(row | {"step": -1}), "out of range"),
        ("[" * 100_000, "line too long"),  # a label's line is short
        ("[" * 30_000, "nested too deeply"),
        (json.dumps(row | {"source": "me\r\nyou"}), "control characters"),
        (json.dumps(row)[:-1] + ', "positive": false}', "appears twice"),
        (
            json.dumps(row) + "\n" + json.dumps(row | {"positive": False}),
            "labelled again, the other way (line 1)",
        ),
    ]
    for i, (text, words) in enumerate(cases):
        path = tmp_path / f"l{i}.jsonl"
        path.write_text(text + "\n")
        refused_unchanged(run_cli, ws_path, ("labels", "import", str(path)), words)
    (tmp_path / "bin.jsonl").write_bytes(b"\xff\xfe\x00garbage\n")
    refused_unchanged(run_cli, ws_path, ("labels", "import", str(tmp_path / "bin.jsonl")), "UTF-8")


# -- corrupt workspace files ---------------------------------------------------------------


def _episode_file(ws_path: Path, episode: int) -> Path:
    with Workspace.open(ws_path) as ws:
        return ws.path(ws.query("SELECT path FROM episodes WHERE id = ?", (episode,))[0]["path"])


def raw_snapshot(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_damaged_episode_files(run_cli: Run, ws_path: Path) -> None:
    f = _episode_file(ws_path, 2)
    f.write_bytes(f.read_bytes()[:300])
    refused_unchanged(run_cli, ws_path, ("frame", "2", "0", "--out", "/tmp/never.png"), "run `primer doctor`")
    refused_unchanged(run_cli, ws_path, ("import-episode", str(f)), "cannot read")
    # An episode file replaced by a shorter, well-formed one.
    g = _episode_file(ws_path, 3)
    with np.load(g) as data:
        arrays = {k: data[k] for k in data.files if k != "_sha256"}
    arrays["actions"], arrays["rewards"] = arrays["actions"][:10], arrays["rewards"][:10]
    arrays["observations"] = arrays["observations"][:11]
    np.savez(g, **arrays)
    refused_unchanged(run_cli, ws_path, ("frame", "3", "0", "--out", "/tmp/never.png"), "does not match")
    assert code_ok(run_cli("frame", "1", "0", "--out", str(ws_path.parent / "one.png")))


def _bomb(path: Path, gib: float = 1.0) -> Path:
    """A small zip whose one float32 array declares `gib` GiB (16 MiB of zeros follow: a reader
    that believes the header allocates all of it before it finds the data short)."""
    n = int(gib * 2**30)
    with (
        zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z,
        z.open("observations.npy", "w", force_zip64=True) as m,
    ):
        np.lib.format.write_array_header_1_0(m, {"descr": "<f4", "fortran_order": False, "shape": (n // 4,)})
        m.write(bytes(2**24))
    return path


def test_a_huge_length_beside_a_zero_is_refused(run_cli: Run, ws_path: Path, tmp_path: Path) -> None:
    """Shape (10**22, 0) declares no bytes, yet numpy overflows reading it."""
    odd = tmp_path / "odd.npz"
    with zipfile.ZipFile(odd, "w") as z, z.open("observations.npy", "w") as m:
        header = {"descr": "<f4", "fortran_order": False, "shape": (10**22, 0)}
        np.lib.format.write_array_header_1_0(m, header)
    refused_unchanged(run_cli, ws_path, ("import-episode", str(odd)), "declares a length out of range")
    _episode_file(ws_path, 2).write_bytes(odd.read_bytes())
    code, out, err = run_cli("doctor")
    assert code == 1 and "out of range" in out and "Traceback" not in err


def test_npz_bombs_are_refused_before_they_inflate(run_cli: Run, ws_path: Path, tmp_path: Path) -> None:
    bomb = _bomb(tmp_path / "bomb.npz")
    assert bomb.stat().st_size < 2**20
    tracemalloc.start()
    try:
        refused_unchanged(run_cli, ws_path, ("import-episode", str(bomb)), "256 MiB")
        # The same file in place of a stored episode.
        stored = _episode_file(ws_path, 2)
        stored.write_bytes(bomb.read_bytes())
        assert_refused(
            run_cli("frame", "2", "0", "--out", str(tmp_path / "f.png")), "256 MiB", "primer doctor"
        )
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 64 * 2**20, f"{peak / 2**20:.0f} MiB"
    png = tmp_path / "picture.npz"
    png.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(100))
    refused_unchanged(run_cli, ws_path, ("import-episode", str(png)), "not an .npz archive", "PNG")
    _, _, err = run_cli("import-episode", str(png))
    assert "allow_pickle" not in err and "primer doctor" not in err


def test_stored_paths_never_lead_out_of_the_workspace(run_cli: Run, ws_path: Path, tmp_path: Path) -> None:
    """Rows naming paths outside (`..`, absolute) and a subfolder linked elsewhere: nothing
    outside is read, written or removed, `doctor --repair` included, and each says why."""
    outside = tmp_path / "outside"
    (outside / "x").mkdir(parents=True)
    (outside / "x" / "model.zip").write_bytes(b"PK\x03\x04 not really a policy")
    shutil.copy(_episode_file(ws_path, 2), outside / "ep.npz")
    conn = sqlite3.connect(ws_path / DB_NAME)
    with conn:
        conn.execute(
            "INSERT INTO primitives (name, kind, path, config, steps, seconds, created_at)"
            " VALUES ('far', 'ppo', ?, '{}', 0, 0, 0)",
            (os.path.relpath(outside / "x", ws_path),),
        )
        conn.execute("UPDATE episodes SET path = ? WHERE id = 2", (str(outside / "ep.npz"),))
        conn.execute("UPDATE episodes SET path = ? WHERE id = 3", ("episodes/../../outside/ep.npz",))
    conn.close()
    before = raw_snapshot(outside)
    for episode in ("2", "3"):
        refused_unchanged(
            run_cli,
            ws_path,
            ("frame", episode, "0", "--out", str(tmp_path / "f.png")),
            "leads outside the workspace",
        )
    code, out, _ = run_cli("doctor", "--repair", "--json")
    found = {(f["kind"], f["path"]) for f in json.loads(out)["findings"]}
    assert code != 0 and ("outside", str(outside / "ep.npz")) in found
    assert ("outside", os.path.relpath(outside / "x", ws_path)) in found
    assert raw_snapshot(outside) == before

    # `episodes/` linked to a folder another workspace shares: its files are not this one's orphans.
    other = tmp_path / "other-episodes"
    shutil.copytree(ws_path / "episodes", other)
    (other / "theirs.npz").write_bytes((other / sorted(os.listdir(other))[0]).read_bytes())
    os.utime(other / "theirs.npz", (0, 0))
    shutil.rmtree(ws_path / "episodes")
    (ws_path / "episodes").symlink_to(other)
    before = raw_snapshot(other)
    refused_unchanged(
        run_cli, ws_path, ("frame", "1", "0", "--out", str(tmp_path / "g.png")), "symbolic link"
    )
    code, out, _ = run_cli("doctor", "--repair", "--json")
    assert code != 0 and ("outside", "episodes") in {
        (f["kind"], f["path"]) for f in json.loads(out)["findings"]
    }
    assert raw_snapshot(other) == before


def test_stored_evaluations_that_lie_are_run_again(tmp_path: Path) -> None:
    """A stored report in a shape the screens cannot read is treated as absent, never shown."""
    from core.learn.evaluation import _read

    good = {
        "primitive_id": 3,
        "primitive": "p",
        "episodes": 10,
        "seeds": [1, 10],
        "episode_length": 200.0,
        "config": {"seed": 1},
        "return": {"mean": 1.0, "ci95": [0.0, 2.0]},
        "success": {"rate": 0.5, "count": 5, "ci95": [0.4, 0.6], "name": "landing"},
        "hold_rate": {
            "mean": float("nan"),
            "ci95": [float("nan"), float("nan")],
            "preset": "lunarlander:stable",
            "window": [50, 400],
            "episodes_counted": 0,
            "steps_counted": 0,
        },
    }
    path = tmp_path / "r.json"
    path.write_text(json.dumps(good))
    assert _read(path, 3) is not None and _read(path, 4) is None
    lies: list[object] = [
        [good],
        good | {"success": {"rate": 5.0, "ci95": [0, 1]}},
        good | {"success": {"rate": "0.9", "ci95": [0, 1]}},
        good | {"return": {"mean": 1.0, "ci95": [1.0]}},
        good | {"hold_rate": "high"},
        good | {"sampled": {"success": {"rate": True, "ci95": [0, 1]}}},
        good | {"config": "all"},
        good | {"episode_length": 1e308},
        good | {"seeds": [10**99, 1]},
        good | {"episodes": 0},
        good | {"success": {"rate": 0.5, "count": -5, "ci95": [0.4, 0.6]}},
        {k: v for k, v in good.items() if k != "primitive"},
        good | {"hold_rate": {"mean": 0.5, "ci95": [0.4, 0.6]}},
        good | {"seeds": [1, 10, 20]},
        good | {"verdict": "all good"},
    ]
    for lie in lies:
        path.write_text(json.dumps(lie))
        assert _read(path, 3) is None, lie
    path.write_text("[" * 100_000)
    assert _read(path, 3) is None
    path.write_bytes(b"\xff\xfe")
    assert _read(path, 3) is None


def test_workspace_files_that_are_not_what_they_seem(run_cli: Run, ws_path: Path, tmp_path: Path) -> None:
    """A FIFO where an episode file belongs (reading would wait forever), an archive with a
    compression method zipfile lacks, one with the encryption flag set."""
    f = _episode_file(ws_path, 2)
    good = f.read_bytes()
    method, encrypted = bytearray(good), bytearray(good)
    at = good.index(b"PK\x01\x02")  # the first central directory entry, which zipfile believes
    method[at + 10 : at + 12] = (99).to_bytes(2, "little")  # its compression method
    encrypted[at + 8] |= 1  # its general-purpose flag: encrypted
    for name, data in (("method 99", bytes(method)), ("encrypted", bytes(encrypted))):
        f.write_bytes(data)
        refused_unchanged(
            run_cli, ws_path, ("frame", "2", "0", "--out", str(tmp_path / "f.png")), "cannot read"
        )
        code, out, _ = run_cli("doctor", "--json")
        assert code == 1 and "damaged" in out, name
    f.unlink()
    os.mkfifo(f)
    t0 = time.monotonic()
    refused_unchanged(
        run_cli, ws_path, ("frame", "2", "0", "--out", str(tmp_path / "f.png")), "not a regular file"
    )
    code, out, _ = run_cli("doctor", "--json")
    assert code == 1 and "not a regular file" in out and time.monotonic() - t0 < 60


def test_crafted_demonstration_rows(
    run_cli: Run, demo_ws_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from core.cli import main

    insert = (
        "INSERT INTO demonstrations (env_id, seed, start_step, segment, menu, policy_seed, who, pid,"
        " state, created_at) VALUES ('LunarLander-v3', 0, 0, 20, ?, 0, 'person', ?, ?, 0)"
    )
    menu = '[{"kind": "repeat", "name": "", "action": 0}]'
    for pid, state in ((2**62, "open"), (None, "ended")):  # open with a pid no process can have
        conn = sqlite3.connect(demo_ws_path / DB_NAME)
        with conn:
            conn.execute(insert, (menu, pid, state))
        conn.close()
        assert main(["demos", "-w", str(demo_ws_path)]) == 0, capsys.readouterr().err
    capsys.readouterr()
    conn = sqlite3.connect(demo_ws_path / DB_NAME)
    columns = (
        "menu",
        "seed",
        "policy_seed",
        "segment",
        "success",
        "seconds",
        "env_id",
        "episode_id",
        "start_step",
        "start_episode",
    )
    kept = {c: conn.execute(f"SELECT {c}, id FROM demonstrations").fetchall() for c in columns}
    conn.close()
    for column, value, words in (
        ("menu", '["p1"]', "menu item is malformed"),
        ("menu", '[{"kind": "shell", "name": "x"}]', "menu item is malformed"),
        ("menu", "[" * 100_000, "not JSON"),
        ("menu", "[]", "not one a demonstration could have"),
        ("menu", '[{"kind": "repeat", "action": 7}]', "not one a demonstration could have"),
        ("menu", json.dumps([{"kind": "repeat", "action": 0}] * 2), "not one a demonstration could have"),
        ("menu", json.dumps([{"kind": "repeat", "action": 0}] * 10), "not one a demonstration could have"),
        ("seed", -1, "not what Primer writes"),
        ("policy_seed", 2**40, "not what Primer writes"),
        ("segment", 0, "not what Primer writes"),
        ("success", 2, "not what Primer writes"),
        ("seconds", -5, "not what Primer writes"),
        ("env_id", "CartPole-v1", "not of the workspace's env"),
        ("episode_id", 999, "has no episode"),
        ("episode_id", 1, "is not its own"),
        ("start_step", 5, "is not a state of that episode"),
        ("start_episode", 1, "is not a state of that episode"),
    ):
        conn = sqlite3.connect(demo_ws_path / DB_NAME)
        with conn:
            conn.execute(f"UPDATE demonstrations SET {column} = ?", (value,))
        conn.close()
        # Every row damaged: each named in one line, none listed, exit 1 as every listing does.
        assert main(["demos", "-w", str(demo_ws_path)]) == 1
        captured = capsys.readouterr()
        assert "no other demonstrations" in captured.out and "Traceback" not in captured.err
        lines = captured.err.strip().splitlines()
        assert lines and all(words in line and line.startswith("primer: ") for line in lines), lines
        conn = sqlite3.connect(demo_ws_path / DB_NAME)
        with conn:  # each row as it was, so the next lie is the only one
            conn.executemany(f"UPDATE demonstrations SET {column} = ? WHERE id = ?", kept[column])
        conn.close()


def test_a_queued_job_of_a_backend_primer_lacks_is_never_started(run_cli: Run, ws_path: Path) -> None:
    from core.jobs.queue import pump

    class Launcher:
        started: list[int] = []

        def start(self, ws: Workspace, job: object) -> int:
            self.started.append(1)
            return 0

        def alive(self, ws: Workspace, job: object) -> bool:
            return False

    conn = sqlite3.connect(ws_path / DB_NAME)
    with conn:
        conn.execute(
            "INSERT INTO jobs (kind, name, state, config, created_at, backend)"
            " VALUES ('ppo', 'j', 'queued', '{}', 0, 'slurm')"
        )
    conn.close()
    launcher = Launcher()
    with Workspace.open(ws_path) as ws:
        pump(ws, launcher)  # type: ignore[arg-type]
    assert launcher.started == []
    code, out, _ = run_cli("job", "show", "1")
    assert code == 0 and "failed" in out and "'slurm' is none of Primer's" in out, out


@pytest.mark.parametrize("pid", [-1, 0, 1, 2**62, None])
def test_a_crafted_job_pid_is_never_signalled(
    run_cli: Run, ws_path: Path, pid: int | None, monkeypatch: pytest.MonkeyPatch
) -> None:
    """-1 would signal every process, 0 this process group, 1 init, and this test (None) is no job."""
    pid = os.getpid() if pid is None else pid
    sent: list[tuple[int, int]] = []
    real = os.kill

    def kill(target: int, sig: int) -> None:
        if sig != 0:
            sent.append((target, sig))
            return
        real(target, sig)

    monkeypatch.setattr(os, "kill", kill)
    conn = sqlite3.connect(ws_path / DB_NAME)
    with conn:
        conn.execute(
            "INSERT INTO jobs (kind, name, state, config, pid, created_at)"
            " VALUES ('ppo', 'j', 'running', '{}', ?, 0)",
            (pid,),
        )
    conn.close()
    for args in (("jobs",), ("job", "cancel", "1")):
        run_cli(*args)
    assert sent == []


def test_a_job_of_another_workspace_with_the_same_id_is_never_signalled(tmp_path: Path) -> None:
    """Workspace B's row names the pid of workspace A's running job 1, as B's own job 1."""
    from core.jobs import cancel_job, reconcile
    from core.jobs.queue import ProcessLauncher

    a, b = (Workspace.create(tmp_path / n, "LunarLander-v3") for n in "ab")
    # A process that reads as A's runner for job 1 (its command line ends the same way).
    code = "import time; time.sleep(60)"
    root_a = str(a.root.resolve())
    proc = subprocess.Popen([sys.executable, "-c", code, "-m", "core.jobs.runner", root_a, "1"])
    try:
        for ws in (a, b):
            with ws.transaction() as conn:
                conn.execute(
                    "INSERT INTO jobs (kind, name, state, config, pid, created_at)"
                    " VALUES ('ppo', 'j', 'running', '{}', ?, 0)",
                    (proc.pid,),
                )
        launcher = ProcessLauncher()
        job_a, job_b = (get_job(ws, 1) for ws in (a, b))
        assert launcher.alive(a, job_a) and not launcher.alive(b, job_b)
        assert reconcile(a, launcher) == []  # A's job lives on
        with pytest.raises(PrimerError, match="had already stopped"):
            cancel_job(b, 1, launcher)  # B's job is the one whose process is gone
        assert get_job(b, 1).state == "failed"
        assert proc.poll() is None and get_job(a, 1).state == "running"
    finally:
        proc.kill()
        proc.wait()
        a.close()
        b.close()


def code_ok(result: tuple[int, str, str]) -> bool:
    return result[0] == 0


@pytest.mark.parametrize(
    ("damage", "words"),
    [
        ("empty", "empty"),
        ("schema", "unknown schema version"),
        ("table", "lacks the tables"),
        ("pages", "damaged"),
        ("garbage", "not a Primer workspace"),
    ],
)
def test_damaged_databases(run_cli: Run, ws_path: Path, damage: str, words: str) -> None:
    db = ws_path / DB_NAME
    if damage == "empty":
        db.write_bytes(b"")
    elif damage == "schema":
        _set_meta(ws_path, "schema_version", "abc")
    elif damage == "table":
        conn = sqlite3.connect(db)
        conn.execute("DROP TABLE reward_models")
        conn.commit()
        conn.close()
    elif damage == "pages":
        conn = sqlite3.connect(db)
        conn.execute("PRAGMA journal_mode=DELETE")
        conn.close()
        raw = bytearray(db.read_bytes())
        for page in range(1, len(raw) // 4096):
            raw[page * 4096 : page * 4096 + 100] = os.urandom(100)
        db.write_bytes(bytes(raw))
    else:
        db.write_bytes(b"not a database " * 300)
    before = raw_snapshot(ws_path)
    for args in (("episodes",), ("record", "--episodes", "1"), ("goal", "add", "more")):
        assert_refused(run_cli(*args), words)
    assert raw_snapshot(ws_path) == before


def test_a_foreign_database_is_never_written(run_cli: Run, tmp_path: Path) -> None:
    """Another program's SQLite file at primer.sqlite: refused, its bytes and folder untouched."""
    from core.cli import main

    for i, schema in enumerate(
        ("CREATE TABLE users (name TEXT)", "CREATE TABLE meta (key TEXT, value TEXT)")
    ):
        root = tmp_path / f"foreign{i}"
        root.mkdir()
        conn = sqlite3.connect(root / DB_NAME)
        conn.execute(schema)
        conn.commit()
        conn.close()
        before = raw_snapshot(root)
        for args in (
            ("episodes",),
            ("record", "--episodes", "1"),
            ("doctor", "--repair"),
            ("init", "--env", "CartPole-v1"),
        ):
            code = main([*args, "-w", str(root)])
            assert code in (1, 2), args
            assert raw_snapshot(root) == before, args
        assert sorted(os.listdir(root)) == [DB_NAME]


def test_a_link_at_the_database_that_leads_nowhere(
    run_cli: Run, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from core.cli import main

    root = tmp_path / "looped"
    root.mkdir()
    (root / DB_NAME).symlink_to(root / DB_NAME)
    assert main(["episodes", "-w", str(root)]) == 2
    assert_refused((2, "", capsys.readouterr().err), "symbolic link; it leads nowhere")
    assert main(["init", "--env", "CartPole-v1", "-w", str(root)]) == 2
    assert_refused((2, "", capsys.readouterr().err), "is a symbolic link, not a workspace's database")
    assert (root / DB_NAME).is_symlink() and os.readlink(root / DB_NAME) == str(root / DB_NAME)
    # A link to another workspace's database: not opened, so its rows are never written here.
    other = tmp_path / "other"
    assert main(["init", "--env", "CartPole-v1", "-w", str(other)]) == 0
    (root / DB_NAME).unlink()
    (root / DB_NAME).symlink_to(other / DB_NAME)
    capsys.readouterr()
    before = raw_snapshot(other)
    assert main(["goal", "add", "via-link", "-w", str(root)]) == 2
    assert_refused((2, "", capsys.readouterr().err), "is a symbolic link")
    assert raw_snapshot(other) == before


def test_a_workspace_without_write_permission_still_reads(
    run_cli: Run, ws_path: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Opened read-only (as without permission): reads work, writes say why they cannot."""
    real = os.access

    def access(path: object, mode: int, **kw: object) -> bool:
        if mode & os.W_OK and str(path).startswith(str(ws_path)):
            return False
        return real(path, mode, **kw)  # type: ignore[arg-type]

    monkeypatch.setattr(os, "access", access)
    before = snapshot(ws_path)
    for args in (
        ("episodes",),
        ("labels", "stable"),
        ("frame", "1", "0", "--out", str(tmp_path / "f.png")),
        ("doctor",),
    ):
        code, _, err = run_cli(*args)
        assert code == 0, (args, err)
    for args in (("record", "--episodes", "1"), ("goal", "add", "more"), ("doctor", "--repair")):
        assert_refused(run_cli(*args), "read-only")
    assert snapshot(ws_path) == before


@contextmanager
def _mounted(*args: str) -> Iterator[None]:
    """`mount ARGS` for the test's length, or a skip where this machine cannot mount."""
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("mounting needs root")
    done = subprocess.run(["mount", *args], capture_output=True, text=True)
    if done.returncode:
        pytest.skip(f"cannot mount here: {done.stderr.strip()}")
    try:
        yield
    finally:
        subprocess.run(["umount", "-l", args[-1]], capture_output=True)


def test_a_read_only_file_system(
    run_cli: Run, ws_path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from core.cli import main

    ro = tmp_path / "ro"
    ro.mkdir()
    with _mounted("--bind", str(ws_path), str(ro)):
        subprocess.run(["mount", "-o", "remount,ro,bind", str(ro)], check=True)
        before = raw_snapshot(ro)
        for args in (("episodes",), ("frame", "1", "0", "--out", str(tmp_path / "f.png")), ("doctor",)):
            assert main([*args, "-w", str(ro)]) == 0, capsys.readouterr().err
        capsys.readouterr()
        for args in (("record", "--episodes", "1"), ("doctor", "--repair")):
            assert main([*args, "-w", str(ro)]) == 2
            assert_refused((2, "", capsys.readouterr().err), "read-only")
        assert raw_snapshot(ro) == before


def test_a_workspace_written_again_once_its_file_system_is(ws_path: Path, tmp_path: Path) -> None:
    """Opened on a read-only mount, refused a write; the mount made writable again, the same open
    workspace (an app's, open for hours) writes, without being opened again."""
    from core.store.goals import add_goal

    ro = tmp_path / "ro"
    ro.mkdir()
    with _mounted("--bind", str(ws_path), str(ro)):
        subprocess.run(["mount", "-o", "remount,ro,bind", str(ro)], check=True)
        with Workspace.open(ro) as ws:
            with pytest.raises(PrimerError, match="read-only"):
                add_goal(ws, "later")
            subprocess.run(["mount", "-o", "remount,rw,bind", str(ro)], check=True)
            add_goal(ws, "later")
    with Workspace.open(ws_path) as ws:
        assert "later" in [g.name for g in list_goals(ws)]


def test_a_database_replaced_under_an_open_workspace_is_not_written(ws_path: Path, tmp_path: Path) -> None:
    """Another file moved into `primer.sqlite`'s place: the open workspace's writes would go to
    the old file (gone with its last handle) and its log beside the new one; refused instead."""
    from core.store.goals import add_goal

    other = tmp_path / "other"
    shutil.copytree(ws_path, other)
    with Workspace.open(ws_path) as ws:
        for k in range(30):  # written before: in the log, which lies beside whatever file is there
            add_goal(ws, f"before{k}")
        os.replace(other / DB_NAME, ws_path / DB_NAME)
        with pytest.raises(PrimerError, match="replaced or removed by another program"):
            add_goal(ws, "lost")
        with pytest.raises(PrimerError, match="what it holds now was not read"):
            list_goals(ws)  # reads of the old file, beside the new one's log, are no answer either
        # Its log was emptied into the old file: nothing of it is applied to the new one.
        assert not (ws_path / f"{DB_NAME}-wal").exists() or (ws_path / f"{DB_NAME}-wal").stat().st_size == 0
        with pytest.raises(PrimerError, match="replaced or removed"):
            list_goals(ws)  # and it stays let go of, whatever is put back
    with Workspace.open(ws_path) as ws:  # the new file as it was moved there, whole
        assert ws.query("PRAGMA integrity_check")[0][0] == "ok"
        assert not {"lost", "before0"} & {g.name for g in list_goals(ws)}


def test_a_full_disk(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from core.cli import main

    disk = tmp_path / "disk"
    disk.mkdir()
    with _mounted("-t", "tmpfs", "-o", "size=600k", "tmpfs", str(disk)):
        root = str(disk / "ws")
        assert main(["init", "--env", "CartPole-v1", "-w", root]) == 0
        codes = [main(["record", "--episodes", "20", "-w", root]) for _ in range(8)]
        assert codes[0] == 0 and codes[-1] == 2
        err = capsys.readouterr().err
        assert "damaged" not in err and "full" in err.splitlines()[-1], err
        # What was stored before the disk filled is intact.
        assert main(["doctor", "-w", root]) == 0, capsys.readouterr().out


def test_stored_text_never_reaches_the_terminal_as_control_codes(run_cli: Run, ws_path: Path) -> None:
    nasty = "\x1b]0;owned\x07\x1b[2J\r\x9b1m"
    conn = sqlite3.connect(ws_path / DB_NAME)
    with conn:
        conn.execute("UPDATE episodes SET policy = ?, source = ? WHERE id = 1", (nasty + "p" * 500, nasty))
        conn.execute("UPDATE goals SET description = ? WHERE name = 'stable'", (nasty,))
    conn.close()
    for args in (("episodes",), ("goals",), ("labels", "stable")):
        code, out, err = run_cli(*args)
        assert code == 0, err
        assert not any(c in out for c in "\x1b\x07\r\x9b"), (args, out)
    code, out, _ = run_cli("episodes", "--json")
    assert code == 0 and json.loads(out)[0]["policy"].startswith(nasty)  # JSON keeps it, escaped
    assert "\x1b" not in out
    assert max(len(line) for line in run_cli("episodes")[1].splitlines()) < 300
    refused_unchanged(run_cli, ws_path, ("goal", "add", "bad\x1b[2Jname"), "goal name")


def test_a_job_progress_cell_of_the_wrong_type_is_put_back_not_left_for_sqlite3(
    demo_ws_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A job row a primitive refers to cannot be set aside; when its wrong cells only track
    progress (step, times), `--repair` copies the row and puts them back, instead of leaving
    every command refused until a person edits the database by hand."""
    from core.cli import main
    from core.jobs import create_job
    from core.jobs.kinds.goal_primitive import GoalPrimitiveSpec
    from core.learn.ppo import PPOConfig

    spec = GoalPrimitiveSpec(primitive="p1", goal="stable", disc_version=1, steps=1024, ppo=PPOConfig())
    with Workspace.open(demo_ws_path) as ws:
        job = create_job(ws, "ppo", "p1", spec.to_json(), total=100)
    conn = sqlite3.connect(demo_ws_path / DB_NAME)
    with conn:
        conn.execute("UPDATE primitives SET job_id = ? WHERE name = 'p1'", (job.id,))
        conn.execute("UPDATE jobs SET step = 'half', finished_at = 'later' WHERE id = ?", (job.id,))
    conn.close()

    def primer(*args: str) -> tuple[int, str, str]:
        code = main([*args, "-w", str(demo_ws_path)])
        return (code, *capsys.readouterr())

    code, _, err = primer("primitives")
    assert code == 2 and "holds text in step" in err
    code, out, _ = primer("doctor")
    assert code == 1 and "puts step back to 0, finished_at back to nothing" in out, out
    code, out, err = primer("doctor", "--repair")
    said = "put step back to 0, finished_at back to nothing; the row copied to"
    assert code == 0 and said in out, out + err
    (aside,) = (demo_ws_path / "orphans").glob("rows-*.jsonl")
    (kept,) = [json.loads(line) for line in aside.read_text().splitlines()]
    assert kept["row"]["step"] == "half" and kept["row"]["finished_at"] == "later"
    code, out, err = primer("primitives")
    assert code == 0 and "p1" in out, err
    with Workspace.open(demo_ws_path) as ws:
        (row,) = ws.query("SELECT step, total, finished_at FROM jobs WHERE id = ?", (job.id,))
    assert tuple(row) == (0, 100, None)


@pytest.mark.parametrize(
    ("sql", "words", "referred"),
    [
        (
            "UPDATE episodes SET length = 'long' WHERE id = (SELECT MIN(episode_id) FROM labels)",
            "of episodes holds text in length",
            True,
        ),
        (
            "UPDATE episodes SET return = 'x' WHERE id = (SELECT MIN(id) FROM episodes"
            " WHERE id NOT IN (SELECT episode_id FROM labels))",
            "of episodes holds text in return",
            False,
        ),
        ("UPDATE episodes SET seed = x'00' WHERE id = 1", "row 1 of episodes holds blob in seed", None),
        (
            "UPDATE goals SET created_at = 'now' WHERE name = 'stable'",
            "of goals holds text in created_at",
            True,
        ),
        (
            "UPDATE labels SET step = 'x' WHERE rowid = (SELECT MIN(rowid) FROM labels)",
            "labels holds text",
            False,
        ),
    ],
)
def test_rows_of_the_wrong_type_are_damage(
    run_cli: Run, ws_path: Path, sql: str, words: str, referred: bool | None
) -> None:
    """SQLite stores any value in any column: a number column holding text is found on open,
    named by row; `doctor` lists it and `--repair` sets it aside unless other rows refer to it."""
    run_cli("label-auto", "stable", "--preset", "lunarlander:stable", "--count", "4", "--random")
    conn = sqlite3.connect(ws_path / DB_NAME)
    with conn:
        n_labels = conn.execute("SELECT count(*) FROM labels").fetchone()[0]
        n_episodes = conn.execute("SELECT count(*) FROM episodes").fetchone()[0]
        if referred is None:
            referred = bool(conn.execute("SELECT 1 FROM labels WHERE episode_id = 1").fetchall())
        assert conn.execute(sql).rowcount == 1
    conn.close()
    for args in (("episodes",), ("labels", "stable"), ("goals",)):
        refused_unchanged(run_cli, ws_path, args, words, "primer doctor --repair")
    code, out, _ = run_cli("doctor", "--json")
    assert code == 1 and words in out and "--repair` sets it aside in orphans/" in out
    code, out, err = run_cli("doctor", "--repair")
    if referred:  # deleting it would take the rows that refer to it along: left, said why
        assert code == 1 and "not set aside" in out and "refer to it" in out, out
        refused_unchanged(run_cli, ws_path, ("episodes",), words)
        return
    assert code == 0, out + err
    (aside,) = (ws_path / "orphans").glob("rows-*.jsonl")
    assert f"copied to orphans/{aside.name}, then deleted" in out
    kept = [json.loads(line) for line in aside.read_text().splitlines()]
    table = kept[0]["table"]
    assert (
        len(kept) == 1
        and table in words
        and any(v in ("x", {"blob_hex": "00"}) for v in kept[0]["row"].values())
    )
    code, out, err = run_cli("labels", "stable", "--json")
    assert code == 0 and len(json.loads(out)) == n_labels - (table == "labels"), err
    code, out, err = run_cli("episodes", "--json")
    assert code == 0 and len(json.loads(out)) == n_episodes - (table == "episodes"), err
    assert run_cli("doctor")[0] == 0


def test_many_mistyped_rows_are_all_set_aside_and_a_big_one_is_left(run_cli: Run, ws_path: Path) -> None:
    """2,500 rows: listed up to 1,000 and counted past that; one `--repair` sets all aside in a
    file of its own. A row of 2 MB is left for a person, and `orphans` as a file is said."""
    conn = sqlite3.connect(ws_path / DB_NAME)
    with conn:
        insert = "INSERT INTO effort (kind, source, amount, context, created_at) VALUES ('l', 'h', ?, '', 1)"
        conn.executemany(insert, [("x",)] * 2500)
        conn.execute(insert, (b"\0" * 2_000_000,))
    conn.close()
    code, out, _ = run_cli("doctor")
    assert code == 1 and out.count("holds text in amount") == 1000 and "1,501 more such rows left" in out, (
        out[-500:]
    )
    (ws_path / "orphans").write_text("a file\n")
    code, out, _ = run_cli("doctor", "--repair")
    assert (
        code == 1
        and "orphans is not a folder; move it away first" in out
        and "1,501 more such rows left" in out
    )
    (ws_path / "orphans").unlink()
    code, out, _ = run_cli("doctor", "--repair")
    assert code == 1 and "1,500 more such rows set aside" in out and "not set aside: it holds 2,000,0" in out
    (aside,) = (ws_path / "orphans").glob("rows-*.jsonl")
    assert len(aside.read_text().splitlines()) == 2500
    conn = sqlite3.connect(ws_path / DB_NAME)
    assert conn.execute("SELECT count(*) FROM effort WHERE typeof(amount) != 'real'").fetchone()[0] == 1
    conn.close()


def test_rows_whose_copy_cannot_be_written_whole_are_kept(
    run_cli: Run, ws_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A file size limit or a full disk cuts the copy: no row is deleted, no half line left."""
    import core.cli.doctor as doctor

    conn = sqlite3.connect(ws_path / DB_NAME)
    with conn:
        insert = "INSERT INTO effort (kind, source, amount, context, created_at) VALUES ('l', 'h', ?, '', 1)"
        conn.executemany(insert, [(b"\1" * 100_000,)] * 4)
    conn.close()
    real = os.write
    calls = []

    def short(fd: int, data: bytes) -> int:  # what a file size limit does: part, then an error
        calls.append(len(data))
        if len(calls) > 1:
            raise OSError(errno.EFBIG, os.strerror(errno.EFBIG))
        return real(fd, bytes(data[: len(data) // 2]))

    monkeypatch.setattr(doctor.os, "write", short)
    code, out, _ = run_cli("doctor", "--repair")
    monkeypatch.undo()
    assert code == 1 and out.count("could not be written (File too large); the row is kept") == 4, out
    (aside,) = (ws_path / "orphans").glob("rows-*.jsonl")
    assert aside.read_bytes() == b""
    conn = sqlite3.connect(ws_path / DB_NAME)
    assert conn.execute("SELECT count(*) FROM effort WHERE typeof(amount) = 'blob'").fetchone()[0] == 4
    conn.close()


def test_text_that_is_not_utf8_in_a_row_hides_no_other(run_cli: Run, ws_path: Path) -> None:
    conn = sqlite3.connect(ws_path / DB_NAME)
    with conn:
        conn.execute("UPDATE episodes SET policy = CAST(x'1b5b33316dff41' AS TEXT) WHERE id = 2")
    conn.close()
    code, out, err = run_cli("episodes")
    assert code == 0 and "\\x1b[31m\ufffdA" in out and "\x1b" not in out, err


def test_doctor_names_every_row_a_listing_leaves_out(run_cli: Run, ws_path: Path) -> None:
    conn = sqlite3.connect(ws_path / DB_NAME)
    with conn:
        conn.execute(
            "INSERT INTO jobs (id, kind, name, state, config, created_at, started_at)"
            " VALUES (7, 'discriminator', 'x', 'failed', '{}', 0, 1e12)"
        )
        conn.execute("UPDATE episodes SET env_id = 'CartPole-v1' WHERE id = 2")
    conn.close()
    assert_refused(run_cli("label", "stable", "2", "0", "--positive"), "episode 2 is of CartPole-v1, not of")
    code, out, _ = run_cli("doctor")
    assert code == 1 and "job 7: its started_at" in out and "to 1e+11 s after it" in out, out
    assert "episode 2 is of CartPole-v1, not of the workspace's env LunarLander-v3" in out
    assert "run `primer doctor`" not in out


def test_a_mistyped_meta_row_is_never_deleted(run_cli: Run, ws_path: Path) -> None:
    conn = sqlite3.connect(ws_path / DB_NAME)
    with conn:
        conn.execute("UPDATE meta SET value = x'3132' WHERE key = 'created_at'")
    conn.close()
    refused_unchanged(run_cli, ws_path, ("episodes",), "of meta holds blob in value", "set that value back")
    code, out, _ = run_cli("doctor", "--repair")
    assert code == 1 and "set that value back" in out and not (ws_path / "orphans").exists()


def test_json_columns_that_are_not_what_primer_wrote(trained: Workspace, run_cli: Run, ws_path: Path) -> None:
    deep = "[" * 100_000 + "]" * 100_000
    for value, words in (
        (deep, "not JSON"),
        ("[1]", "not a JSON dict"),
        ('{"accuracy": "high"}', "not a rate from 0 to 1"),
        ('{"accuracy": 0.9}', "lack 'brier'"),  # what the list shows must be there
        (
            '{"accuracy": 0.9, "brier": 0.1, "n_train": 1e300, "n_holdout": 2.5}',
            "'n_holdout' in primer.sqlite is not a count",
        ),
        (
            '{"accuracy": 0.9, "brier": 0.1, "n_train": Infinity, "n_holdout": 2}',
            "'n_train' in primer.sqlite is not a count",
        ),
    ):
        conn = sqlite3.connect(ws_path / DB_NAME)
        with conn:
            conn.execute("UPDATE discriminators SET metrics = ?", (value,))
        conn.close()
        refused_unchanged(run_cli, ws_path, ("score", "stable", "1"), words)
        code, listed, err = run_cli("discriminators")  # the rest listed (none here), this one said
        assert code == 1 and "no other discriminators" in listed and words in err and err.count("\n") == 1
        code, out, _ = run_cli("doctor")  # what the app refuses, doctor finds
        assert code == 1 and words in out and "discriminator 1" in out, out
        assert "--repair" not in out  # which repairs nothing of this
    conn = sqlite3.connect(ws_path / DB_NAME)
    with conn:
        conn.execute(
            "INSERT INTO jobs (kind, name, state, config, created_at) VALUES ('ppo', 'j', 'failed', ?, 0)",
            (deep,),
        )
    conn.close()
    code, _, err = run_cli("jobs")  # the rest listed, this one said in one line
    assert code == 1 and "not JSON" in err and err.count("\n") == 1


def test_times_no_clock_can_show(run_cli: Run, ws_path: Path) -> None:
    run_cli("record", "--episodes", "1")
    conn = sqlite3.connect(ws_path / DB_NAME)
    with conn:
        conn.execute("UPDATE episodes SET created_at = 1e300")
    conn.close()
    code, out, err = run_cli("episode", "1")
    assert (code, err) == (0, "") and "—" in out


def test_text_that_is_not_utf8(run_cli: Run, ws_path: Path) -> None:
    before = snapshot(ws_path)
    for args in (
        ("goal", "add", "a\udcffb"),
        ("label-auto", "a\udcffb", "--preset", "lunarlander:stable", "--count", "9"),
        ("labels", "a\udcffb"),  # a goal or a file name: caught where it is used as text
    ):
        code, _, err = run_cli(*args)
        assert code == 2 and "not valid UTF-8 text" in err and "Traceback" not in err
    assert snapshot(ws_path) == before


def test_damaged_discriminator_files(trained: Workspace, ws_path: Path, run_cli: Run) -> None:
    from core.learn.discriminator import get_discriminator_info

    d = trained.path(get_discriminator_info(trained, "stable").path)
    weights = d / "model.safetensors"
    intact = weights.read_bytes()
    raw = bytearray(intact)
    raw[-20:] = os.urandom(20)
    weights.write_bytes(bytes(raw))
    refused_unchanged(run_cli, ws_path, ("score", "stable", "1"), "checksum")
    weights.write_bytes(intact)
    good = json.loads((d / "spec.json").read_text())
    bad_fields: list[tuple[dict, str]] = [
        ({"features": "pixels"}, "'features' must be one of obs, obs+action"),
        ({"features": "obs+action"}, "does not fit networks of 8 inputs"),
        ({"n_actions": 2**62}, "'n_actions' must be a whole number"),
        ({"obs_dim": 0}, "'obs_dim' must be a whole number"),
        ({"ignore": [999]}, "'ignore' must hold whole numbers"),
        ({"ignore": "01"}, "'ignore' must be a list"),
        ({"support": {"lo": [0.0], "hi": [1.0]}}, "'support' needs 'lo'"),
        ({"support": {**good["support"], "hi": [float("nan")] * len(good["support"]["hi"])}}, "finite"),
        ({"support_decay": -1}, "'support_decay' must be a number"),
        ({"support": {**good["support"], "lo": [-1e308] * len(good["support"]["lo"])}}, "float32's range"),
        (
            {"support": {**good["support"], "lo": good["support"]["hi"], "hi": good["support"]["lo"]}},
            "above its",
        ),
        ({"spec": {**good["spec"], "members": good["spec"]["members"] - 1}}, "holds members"),
        ({"spec": {**good["spec"], "dropout": 5.0}}, "implausible network shape"),
        # Plausible on its face, but a network of gigabytes: refused before it is built.
        ({"spec": {"dim": 65536, "hidden": [4096] * 8, "members": 64}}, "bytes of weights"),
        ({"spec": {**good["spec"], "hidden": "64"}}, "'spec.hidden' must be a list of whole numbers"),
        ({"spec": {**good["spec"], "dim": "8"}}, "'spec.dim' must be a whole number, not '8'"),
        ({"spec": []}, "no 'spec' object"),
        ({"spec": {**good["spec"], "dim": 1e400}}, "'spec.dim' must be a whole number, not inf"),
    ]
    for change, words in [*bad_fields, ([], "no 'spec' object"), ("x", "no 'spec' object")]:
        (d / "spec.json").write_text(json.dumps(good | change if isinstance(change, dict) else change))
        refused_unchanged(run_cli, ws_path, ("score", "stable", "1"), words, "spec.json")
        # A job that would read it is refused before it is queued, naming the workspace's file.
        train = ("train-primitive", "p", "--goal", "stable", "--steps", "2048", "--candidates", "1")
        refused_unchanged(run_cli, ws_path, train, words, str(d.relative_to(trained.root)))
        code, out, _ = run_cli("doctor", "--json")
        found = [f for f in json.loads(out)["findings"] if words in f["problem"]]
        # Reported at the file the problem names (the spec, or the weights that do not fit it).
        assert code != 0 and found and all(Path(f["path"]).name in f["problem"] for f in found), out
    (d / "spec.json").write_text('{"spec": {"dim": "many"')
    refused_unchanged(run_cli, ws_path, ("score", "stable", "1"), "cannot read")
    (d / "spec.json").write_text(json.dumps(good))
    data = weights.read_bytes()  # a tensor named twice in the weights' header (its checksum mended)
    size = int.from_bytes(data[:8], "little")
    header = json.loads(data[8 : 8 + size])
    name = next(k for k in header if k != "__metadata__")
    text = json.dumps(header)
    doubled = text[:-1] + f", {json.dumps(name)}: {json.dumps(header[name])}}}"
    doubled += " " * ((8 - len(doubled) % 8) % 8)
    crafted = len(doubled).to_bytes(8, "little") + doubled.encode() + data[8 + size :]
    weights.write_bytes(crafted)
    (d / "spec.json").write_text(json.dumps(good | {"sha256": hashlib.sha256(crafted).hexdigest()}))
    refused_unchanged(run_cli, ws_path, ("score", "stable", "1"), "appears twice")
    weights.write_bytes(data)
    twice = json.dumps(good).replace('"features": "obs"', '"features": "obs", "features": "obs+action"')
    assert twice.count('"features"') == 2
    (d / "spec.json").write_text(twice)
    refused_unchanged(run_cli, ws_path, ("score", "stable", "1"), "appears twice")


def test_snapshot_sees_changes(ws_path: Path, run_cli: Run) -> None:
    before = snapshot(ws_path)
    assert run_cli("goal", "add", "seen")[0] == 0
    assert snapshot(ws_path) != before


def test_the_demonstration_screen_without_a_terminal(
    demo_ws_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from core.cli import main

    assert main(["demo", "--primitives", "p1,p2", "-w", str(demo_ws_path)]) == 2
    assert_refused((2, "", capsys.readouterr().err), "needs a terminal")


# -- messages that say what is wrong -------------------------------------------------------


@pytest.mark.parametrize("kind", ["fifo", "folder"])
def test_a_database_that_is_not_a_file(tmp_path: Path, kind: str, capsys: pytest.CaptureFixture[str]) -> None:
    from core.cli import main

    db = tmp_path / DB_NAME
    os.mkfifo(db) if kind == "fifo" else db.mkdir()
    words = "not a regular file" if kind == "fifo" else "is a folder"
    for args in (["episodes"], ["doctor"]):
        code = main([*args, "-w", str(tmp_path)])
        out, err = capsys.readouterr()
        text = (err or out).strip()
        assert code in (1, 2) and words in text and "empty" not in text and "I/O" not in text, text
        assert "Traceback" not in err


OPTION = ("train-primitive", "x", "--goal", "stable", "--steps", "9", "--ends-at-goal")
"""A goal primitive that ends at its goal, its rule's flags to come."""


def test_messages_name_what_the_user_typed(run_cli: Run, tmp_path: Path) -> None:
    for args, words in (
        (("import-episode", ""), "the file name given is empty"),
        (("export", "x", "--out", ""), "the out name given is empty"),
        (("goal", "set", "stable", "--ignore", ""), "--ignore takes observation indices like 0,1, or none"),
        (
            ("train-primitive", "x", "--goal", "stable", "--steps", "9", "--end-prob", "0.5"),
            "--end-prob sets how",
        ),
        (("label", "stable", "1", "-3:-1", "--positive"), "bad range '-3:-1': steps and episode ids"),
        (("config", "--ray-address", "a\x1b[2Jb"), "without spaces or control characters"),
        (("job", "logs", "-1"), "ID must be from"),
        (("record", "--episodes", "-1"), "--episodes must be from 1 to 100,000"),
        (("eval", "x", "--episodes", "0"), "--episodes must be from 1 to 2,000"),
        # Negative numbers argparse would take for options: the value of the flag before them.
        ((*OPTION, "--end-prob", "-inf"), "invalid number value: '-inf'"),
        (("eval", "x", "--episodes", "-1e5"), "invalid whole number value: '-1e5'"),
        # An option an action of `comparisons` does not take is refused, not ignored.
        (
            ("comparisons", "export", str(tmp_path / "c.jsonl"), "--demo", "2"),
            "--demo: not for `primer comparisons export`",
        ),
        (
            ("comparisons", "import", str(tmp_path / "c.jsonl"), "--source", "demo"),
            "--source: not for `primer comparisons import`",
        ),
        (
            ("comparisons", "list", "extra.jsonl", "--force"),
            "FILE, --force: not for `primer comparisons list`",
        ),
        # A list with an empty entry is refused, not run without it.
        (
            ("train-primitive", "t", "--over", "a,,b", "--goal", "stable", "--steps", "9"),
            "--over 'a,,b' has an empty entry",
        ),
        (
            ("demo", "--primitives", "a,b,", "--scripted", "lunarlander:land"),
            "the menu 'a,b,' has an empty entry",
        ),
        (
            ("compare", "lunarlander", "-w", str(tmp_path / "c"), "--seeds", "0,,1"),
            "--seeds '0,,1' has an empty entry",
        ),
        (("goal", "add", "g2", "--ignore", "0,,1"), "the ignored components '0,,1' has an empty entry"),
        (("goal", "add", "g2", "--ignore", "0,0"), "the ignored components '0,0' name 0 twice"),
        # An option's flags name their own ranges, not the range of what Primer stores.
        (
            ("train-primitive", "t", "--over", "a", "--goal", "stable", "--steps", "9", "--segment", "-5"),
            "--segment must be from 1 to 1,000",
        ),
        ((*OPTION, "--end-hold", "-1"), "--end-hold must be from 1 to 1,000"),
        (
            ("demo", "--primitives", "x", "--ends-at-goal", "--end-max", "99999999999999999999"),
            "--end-max must be from 1 to 10,000",
        ),
        (("comparisons", "import", "--no-verify", str(tmp_path / "none.jsonl")), "no such file"),
    ):
        code, _, err = run_cli(*args)
        assert code == 2 and words in err and "Traceback" not in err, (args, err)


# -- the second pass: what opening and repairing a workspace may touch ----------------------

OLD = time.time() - 3600


def test_opening_a_workspace_touches_no_file_that_is_not_primers(tmp_path: Path) -> None:
    """A workspace may sit in a home folder: another program's hidden `.tmp` files, and names
    like Primer's own outside its folders, are left alone (and never searched for at depth)."""
    home = tmp_path / "home"
    foreign = [
        home / "otherapp" / ".settings.tmp",
        home / "otherapp" / ".x.npz.primer-999999999.abcdefgh.tmp",  # Primer's own shape, elsewhere
        home / ".report.2024.final.tmp",  # a name of the shape Primer used to give
        home / "models" / "mine" / ".backup.1999.old.tmp",
    ]
    for path in foreign:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text("theirs")
        os.utime(path, (OLD, OLD))
    Workspace.create(home, "CartPole-v1").close()
    mine = home / "episodes" / ".e.npz.primer-999999999.abcdefgh.tmp"
    mine.write_bytes(b"half")
    os.utime(mine, (OLD, OLD))
    with Workspace.open(home) as ws:
        assert ws.swept == [mine]
    assert all(p.read_text() == "theirs" for p in foreign)


def test_repair_removes_no_file_while_a_stored_path_leads_outside(run_cli: Run, ws_path: Path) -> None:
    with Workspace.open(ws_path) as ws:
        own = ws.path(ws.query("SELECT path FROM episodes WHERE id = 1")[0]["path"])
    conn = sqlite3.connect(ws_path / DB_NAME)
    with conn:
        conn.execute("UPDATE episodes SET path = '../../outside/victim.npz' WHERE id = 1")
    conn.close()
    os.utime(own, (OLD, OLD))
    code, out, err = run_cli("doctor", "--repair")
    assert code == 1 and "Traceback" not in err and own.exists(), out
    assert "not removed" in out and "outside" in out


def test_links_among_the_episodes_are_reported_never_followed_nor_removed(
    run_cli: Run, ws_path: Path
) -> None:
    zero, dangling = ws_path / "episodes" / "zero.npz", ws_path / "episodes" / "gone.npz"
    zero.symlink_to("/dev/zero")
    dangling.symlink_to(ws_path / "no-such-file.npz")
    for args in (("doctor",), ("doctor", "--repair")):
        code, out, err = run_cli(*args)
        assert code == 1 and "Traceback" not in err and err == "", err
        assert out.count("a symbolic link; left alone") == 2, out
        assert zero.is_symlink() and dangling.is_symlink()


def test_the_second_pass_messages(run_cli: Run, ws_path: Path, tmp_path: Path) -> None:
    for args, words in (
        (
            ("label-auto", "stable", "--preset", "lunarlander:stable", "--count", "5", "--episodes", "5:1"),
            "bad episode range",
        ),
        (
            ("label-auto", "stable", "--preset", "lunarlander:stable", "--count", "5", "--episodes", "a:b"),
            "episodes must be",
        ),
        (
            ("train-primitive", "x", "--goal", "stable", "--steps", "2048", "--enough", "0.5"),
            "--enough applies only with --reward",
        ),
        (
            ("train-primitive", "x", "--goal", "stable", "--steps", "2048", "--rounds", "3"),
            "--rounds applies only",
        ),
    ):
        refused_unchanged(run_cli, ws_path, args, words)
    from core.cli import main

    assert main(["episodes", "-w", " "]) == 2
    out = tmp_path / "cmp"
    assert main(["compare", "lunarlander", "-w", str(out), "--seeds", str(2**32)]) == 2
    assert not out.exists()  # refused before anything was written


def test_cancelling_a_job_whose_process_is_gone_says_so(run_cli: Run, ws_path: Path) -> None:
    other = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        conn = sqlite3.connect(ws_path / DB_NAME)
        with conn:
            conn.execute(
                "INSERT INTO jobs (kind, name, state, config, pid, created_at)"
                " VALUES ('ppo', 'j', 'running', '{}', ?, 0)",
                (other.pid,),
            )
        conn.close()
        refused = run_cli("job", "cancel", "1")
        assert refused[0] == 2 and "had already stopped" in refused[2] and "marked failed" in refused[2]
        assert other.poll() is None  # not the job's process: never signalled
        with Workspace.open(ws_path) as ws:
            assert get_job(ws, 1).state == "failed"
            assert f"({other.pid}) is gone (that number is another process's now)" in get_job(ws, 1).error
    finally:
        other.kill()
        other.wait()


def test_a_deeply_nested_stored_list_of_ignored_components(run_cli: Run, ws_path: Path) -> None:
    conn = sqlite3.connect(ws_path / DB_NAME)
    with conn:
        conn.execute("UPDATE goals SET ignored = ?", ("[" * 50_000 + "]" * 50_000,))
    conn.close()
    before = snapshot(ws_path)
    for args in (("goals",), ("goals", "--json")):  # each damaged row left out and said, as listings do
        code, _, err = run_cli(*args)
        lines = err.strip().splitlines()
        said = all("damaged list of ignored components" in line for line in lines)
        assert code == 1 and len(lines) == 2 and said, err
    assert snapshot(ws_path) == before


def test_output_that_cannot_be_written(ws_path: Path) -> None:
    """stdout closed (`>&-`) or a full device: one line, and the workspace keeps what was done."""
    base = [sys.executable, "-m", "core", "episodes", "-w", str(ws_path)]
    closed = subprocess.run(
        base,
        stdout=None,
        stderr=subprocess.PIPE,
        text=True,
        close_fds=True,
        check=False,
        preexec_fn=lambda: os.close(1),
    )
    assert closed.returncode == 0 and "Traceback" not in closed.stderr, closed.stderr
    with open("/dev/full", "w") as full:
        done = subprocess.run(base, stdout=full, stderr=subprocess.PIPE, text=True, check=False)
    assert done.returncode == 2 and "cannot write the output" in done.stderr and "disk" not in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr


def test_stored_text_prints_one_line_a_field(run_cli: Run, ws_path: Path) -> None:
    conn = sqlite3.connect(ws_path / DB_NAME)
    with conn:
        conn.execute(
            "INSERT INTO jobs (kind, name, state, config, error, created_at)"
            " VALUES ('ppo', 'a\nforged: yes', 'failed', '{}', 'first\nstate: done', 0)"
        )
        conn.execute("UPDATE labels SET source = 'auto\nlabels by a person: 999'")
    conn.close()
    code, out, _ = run_cli("job", "show", "1")
    assert code == 0 and "\nforged" not in out and "\nstate: done" not in out, out
    code, out, _ = run_cli("effort")
    assert code == 0 and out.count("labels by a person") == 1, out


def _one_choice_demonstrated(root: Path, seed: int) -> int:
    """A demonstration of `p1,p2` that chose once, 5 steps, stopped: its id."""
    from core.feedback.demonstration import DemoSession
    from core.feedback.previews import parse_menu

    with Workspace.open(root) as ws:
        session = DemoSession(ws, parse_menu(ws, "p1,p2"), segment=5, seed=seed)
        try:
            session.previews()
            session.choose(0)
            session.stop()
        finally:
            session.close()
    return session.id


def test_a_segment_row_naming_arrays_its_file_lacks(
    demo_ws_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from core.cli import main

    demo = _one_choice_demonstrated(demo_ws_path, seed=21)
    conn = sqlite3.connect(demo_ws_path / DB_NAME)
    with conn:
        assert conn.execute("UPDATE segments SET key = '../../x\x1b'").rowcount == 2
    conn.close()
    capsys.readouterr()
    assert main(["demos", "--verify", str(demo), "-w", str(demo_ws_path)]) == 2
    assert "lacks" in capsys.readouterr().err
    capsys.readouterr()
    code, out = main(["doctor", "-w", str(demo_ws_path)]), capsys.readouterr().out
    assert code == 1 and "lacks" in out and "\\x1b" in out and "\x1b" not in out, out


@pytest.mark.parametrize(
    "change, words",
    [
        ("option = 7", "of no item of the menu"),
        ("option = -1", "of no item of the menu"),
        ("env_id = 'CartPole-v1'", "not of the workspace's env"),
        ("seed = -1", "not what Primer writes"),
        ("rng_seed = 2e10", "not what Primer writes"),
        ("terminated = 2", "not what Primer writes"),
        ("length = length + 1", "do not match its row"),
        ("start_step = 3", "do not match its row"),
        ("decision = 9", "not 0 to 1"),
    ],
)
def test_crafted_segment_rows_are_said_by_verify(
    demo_ws_path: Path, capsys: pytest.CaptureFixture[str], change: str, words: str
) -> None:
    """Each a one-line answer naming the segment: a problem of the replay (exit 1), or damage
    that stops it (exit 2); never a traceback."""
    from core.cli import main

    demo = _one_choice_demonstrated(demo_ws_path, seed=21)
    conn = sqlite3.connect(demo_ws_path / DB_NAME)
    with conn:
        conn.execute(f"UPDATE segments SET {change} WHERE option = 1")
    conn.close()
    capsys.readouterr()
    code = main(["demos", "--verify", str(demo), "-w", str(demo_ws_path)])
    captured = capsys.readouterr()
    said = captured.out + captured.err
    assert code in (1, 2) and words in said and "Traceback" not in said, (code, said)


def _rewrite_segments(root: Path, change: Callable[[dict[str, np.ndarray]], None]) -> None:
    """Rewrite the one segments file of `root` (a demonstration's first decision) as Primer
    writes one (checksum and all), after `change`: a file consistent in itself that is not what
    its rows were made from."""
    from core.store.workspace import read_npz, write_npz_atomic

    (path,) = (root / "demos").glob("*/*.npz")
    arrays = read_npz(path)
    change(arrays)
    write_npz_atomic(path, arrays)


def _option_two_rewards(arrays: dict[str, np.ndarray]) -> np.ndarray:
    (key,) = [k for k in arrays if k.endswith("rewards")][1:2]
    return arrays[key]


@pytest.mark.parametrize(
    "change, doctor_says, verify_says",
    [
        ("sum", "sum to", "sum to"),
        ("swap", "is not what the replay gives", "its rewards are not what its replay gives"),
        ("row", "not what Primer writes", "not what Primer writes"),
    ],
)
def test_a_segment_file_or_row_that_lies_is_found_by_doctor_and_verify(
    demo_ws_path: Path, capsys: pytest.CaptureFixture[str], change: str, doctor_says: str, verify_says: str
) -> None:
    """Rewards changed in a file written as Primer writes one (its checksum matches): their sum
    no longer the row's return, or two steps swapped so it still is (only a replay shows it); a
    row claiming a length of -5."""
    from core.cli import main

    demo = _one_choice_demonstrated(demo_ws_path, seed=21)
    if change == "sum":
        _rewrite_segments(demo_ws_path, lambda a: _option_two_rewards(a).__setitem__(0, 1e3))
    elif change == "swap":

        def swap(a: dict[str, np.ndarray]) -> None:
            r = _option_two_rewards(a)
            r[[0, 1]] = r[[1, 0]]
            assert r[0] != r[1]

        _rewrite_segments(demo_ws_path, swap)
    else:
        conn = sqlite3.connect(demo_ws_path / DB_NAME)
        with conn:
            conn.execute("UPDATE segments SET length = -5 WHERE option = 1")
        conn.close()
    capsys.readouterr()
    code, out = main(["doctor", "-w", str(demo_ws_path)]), capsys.readouterr().out
    assert code == 1 and doctor_says in out and "Traceback" not in out, out
    assert "run `primer doctor`" not in out, out
    code = main(["demos", "--verify", str(demo), "-w", str(demo_ws_path)])
    captured = capsys.readouterr()
    said = captured.out + captured.err
    assert code in (1, 2) and verify_says in said and "Traceback" not in said, (code, said)


@pytest.mark.parametrize("change", ["other-arrays", "nan"])
def test_a_reward_model_is_not_trained_on_segments_that_lie(
    demo_ws_path: Path, capsys: pytest.CaptureFixture[str], change: str
) -> None:
    """A row pointed at the other option's arrays (same lengths), or observations of NaN in a
    file re-saved with its checksum: every reader refuses the segment, `train-reward` too,
    before a model is trained or stored."""
    from core.cli import main
    from core.feedback.demonstration import DemoSession
    from core.feedback.previews import parse_menu
    from core.store.workspace import read_npz, write_npz_atomic

    with Workspace.open(demo_ws_path) as ws:  # ten choices: the ten comparisons a model needs
        session = DemoSession(ws, parse_menu(ws, "p1,p2"), segment=2, seed=21)
        try:
            for _ in range(10):
                session.previews()
                session.choose(0)
            session.stop()
        finally:
            session.close()
    if change == "other-arrays":  # one row only: the others are sound
        conn = sqlite3.connect(demo_ws_path / DB_NAME)
        with conn:
            conn.execute("UPDATE segments SET key = 'o1_' WHERE option = 0 AND decision = 3")
        conn.close()
    else:
        path = sorted((demo_ws_path / "demos").glob("*/*.npz"))[3]
        arrays = read_npz(path)
        arrays["o0_observations"][:] = np.nan
        write_npz_atomic(path, arrays)
    capsys.readouterr()
    code = main(["train-reward", "r", "-w", str(demo_ws_path)])
    err = capsys.readouterr().err
    said = "sum to" if change == "other-arrays" else "NaN, infinite"
    assert code == 2 and said in err and "Traceback" not in err, err
    assert not (demo_ws_path / "models" / "rewards" / "r").exists()


def test_doctor_names_a_folder_linked_under_the_data_folders(
    demo_ws_path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A symbolic link to a folder under demos/, episodes/ or segments/ (no row names it) is
    said, and nothing is read, moved or removed through it."""
    from core.cli import main

    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "keep.npz").write_bytes(b"someone else's")
    for folder in ("demos", "episodes", "segments"):
        (demo_ws_path / folder).mkdir(exist_ok=True)
        (demo_ws_path / folder / "linked").symlink_to(elsewhere, target_is_directory=True)
    before = snapshot(elsewhere)
    capsys.readouterr()
    for args in (["doctor"], ["doctor", "--repair"]):
        code, out = main([*args, "-w", str(demo_ws_path)]), capsys.readouterr().out
        for folder in ("demos", "episodes", "segments"):
            assert f"{folder}/linked" in out and "a symbolic link; left alone" in out, out
        assert code == 1
    assert snapshot(elsewhere) == before


def test_an_export_of_nothing_says_why_and_writes_nothing(
    demo_ws_path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from core.cli import main

    _one_choice_demonstrated(demo_ws_path, seed=21)
    conn = sqlite3.connect(demo_ws_path / DB_NAME)
    with conn:  # as two menu items that took the same steps were stored before they were left out
        assert conn.execute("UPDATE comparisons SET worse_id = better_id").rowcount == 1
    conn.close()
    capsys.readouterr()
    code = main(["comparisons", "export", str(tmp_path / "c.jsonl"), "-w", str(demo_ws_path)])
    captured = capsys.readouterr()
    # Nothing is left to write, and an import would refuse an empty file: none is written.
    assert code == 2 and "no comparisons to export (1 of one segment twice" in captured.err, captured
    assert not (tmp_path / "c.jsonl").exists()
    code = main(
        ["comparisons", "export", str(tmp_path / "j.jsonl"), "--source", "judge", "-w", str(demo_ws_path)]
    )
    captured = capsys.readouterr()
    assert code == 2 and "no comparisons from judge to export: nothing was written" in captured.err, captured
    assert not (tmp_path / "j.jsonl").exists()
    code = main(["goal", "add", "empty", "--no-preset", "-w", str(demo_ws_path)])
    assert code == 0
    code = main(["labels", "empty", "--export", str(tmp_path / "l.jsonl"), "-w", str(demo_ws_path)])
    captured = capsys.readouterr()  # labels alike: an import refuses an empty file
    assert code == 2 and "no labels to export: nothing was written" in captured.err, captured
    assert not (tmp_path / "l.jsonl").exists()
    _one_choice_demonstrated(demo_ws_path, seed=22)  # one that teaches something beside it
    capsys.readouterr()
    code = main(["comparisons", "export", str(tmp_path / "c.jsonl"), "-w", str(demo_ws_path)])
    captured = capsys.readouterr()
    assert code == 0 and "wrote 1 comparison to" in captured.out, captured
    assert "left out 1 pair of one segment twice" in captured.err, captured.err


def test_doctor_does_not_send_the_person_to_doctor(run_cli: Run, trained: Workspace, ws_path: Path) -> None:
    from core.learn.discriminator import get_discriminator_info

    spec = trained.path(get_discriminator_info(trained, "stable").path) / "spec.json"
    good = json.loads(spec.read_text())
    spec.write_text(json.dumps(good | {"spec": {"dim": 65536, "hidden": [4096] * 8, "members": 64}}))
    code, out, _ = run_cli("doctor")
    assert code == 1 and "bytes of weights" in out and "primer doctor`" not in out, out


def test_record_names_the_ids_it_took() -> None:
    from core.cli.episodes_cmds import _spans

    assert _spans([8, 9, 10, 11, 14, 16, 17]) == "8..11, 14, 16..17"


def test_a_comparison_folder_with_planted_files(tmp_path: Path) -> None:
    """A link at config.json is replaced, never written through; a FIFO there is refused."""
    from core.common.errors import PrimerError
    from core.study.compare.run import check_config
    from core.study.compare.spec import CompareConfig

    cfg = CompareConfig(seeds=(0,), methods=("ppo-true",))
    victim = tmp_path / "victim.json"
    victim.write_text("mine")
    linked = tmp_path / "linked"
    linked.mkdir()
    (linked / "config.json").symlink_to(victim)
    with pytest.raises(PrimerError, match="not a comparison's settings"):
        check_config(linked, cfg)  # what the link leads to is read as settings: it is not
    (linked / "config.json").unlink()
    (linked / "config.json").symlink_to(tmp_path / "nowhere.json")
    check_config(linked, cfg)
    assert not (linked / "config.json").is_symlink() and not (tmp_path / "nowhere.json").exists()
    assert victim.read_text() == "mine"
    fifo = tmp_path / "fifo"
    fifo.mkdir()
    os.mkfifo(fifo / "config.json")
    with pytest.raises(PrimerError, match="not a comparison's settings"):
        check_config(fifo, cfg)


@pytest.mark.parametrize(
    ("change", "words"),
    [
        ({"success": 7.5}, "success must be a rate"),
        ({"success_sampled_ci95": [0.9, 0.1]}, "the lower first"),
        ({"ppo_steps": -5}, "ppo_steps must be a whole number"),
        ({"mean_return": 1e400}, "mean_return must be a finite number"),
        ({"wall_seconds": -1.0}, "wall_seconds must be a finite number >= 0"),
        ({"feedback": {"labels": 10**400}}, "an integer of 401 digits"),
        ({"feedback": {"labels": -1}}, "labels must be a whole number"),
        ({"feedback": {"bribes": 1}}, "feedback holds only"),
        ({"curve": [[1, 0.5]] * 300_000}, "at most 10000 points"),
        ({"curve": [[1, 2.0]]}, "curve success must be a rate"),
        ({"method": "oracle"}, "method must be one of"),
        ({"notes": "x" * 20_000}, "notes must be text"),
        ({"method": "bc"}, "it holds bc on seed 0, not primer on seed 0"),
        ({"seed": 7}, "it holds primer on seed 7, not primer on seed 0"),
    ],
)
def test_comparison_rows_that_lie_are_refused(tmp_path: Path, change: dict, words: str) -> None:
    """A row changed outside Primer is refused where it is read, never drawn as 750% nor as a
    300,000-point curve."""
    from core.study.compare.spec import Feedback, Row, load_row, save_row

    good = Row("primer", 0, 0.75, (0.7, 0.8), 0.5, (0.4, 0.6), 120.0, 100, Feedback(labels=5), 10, 3.0)
    save_row(tmp_path, good)
    assert load_row(tmp_path, "primer", 0) == good
    path = tmp_path / "seed-0" / "primer.json"
    path.write_text(json.dumps(good.to_json() | change))
    with pytest.raises(PrimerError, match=re.escape(words)):
        load_row(tmp_path, "primer", 0)


ROUND = {"round": 1, "steps": 1024, "return": 1.0, "reward_version": 2}
GOOD_PROGRESS = {"done": 1, "candidate": 1, "reward_version": 2, "rounds": [ROUND, ROUND | {"candidate": 1}]}


def _progress(change: dict | None = None, **rounds: object) -> str:
    return json.dumps(GOOD_PROGRESS | (change or {}) | ({"rounds": [ROUND | rounds]} if rounds else {}))


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("{" * 50_000, "damaged"),
        ("[]", "not a JSON object"),
        (_progress({"done": 9}), "'done' must be a whole number from 0 to 2"),
        (_progress({"candidate": -1}), "'candidate' must be"),
        (_progress(steps="9"), "'steps' must be"),
        (_progress(steps=2**62), "'steps' must be a whole number from 0 to"),
        (_progress(success=7.5), "rate from 0 to 1"),
        (_progress(**{"return": "high"}), "'return' must be a finite number"),
        (_progress(**{"return": float("inf")}), "'return' must be a finite number"),
        (_progress(learned=float("-inf")), "'learned' must be a finite number"),
        (_progress({"candidate": 0}, episode_length=float("inf")), "episode_length must be a finite number"),
        (_progress(success=float("nan")), "rate from 0 to 1"),
        (_progress({"rounds": [{"round": 1, "steps": 9, "reward_version": None}]}), "'return' must be"),
        (json.dumps({k: v for k, v in GOOD_PROGRESS.items() if k != "reward_version"}), "is missing"),
        (_progress({"done": 2, "candidate": 0, "rounds": []}), "'done' is 2, but the rounds list holds"),
        (_progress({"rounds": [ROUND] * 5}), "at most 4 rows"),
    ],
)
def test_a_preference_jobs_progress_file_that_lies(tmp_path: Path, text: str, words: str) -> None:
    """rounds.json changed outside Primer: the resumed job fails naming the file and the field."""
    from core.jobs.kinds.reward_primitive import RewardPrimitiveSpec, _read_state
    from core.learn.primitive_config import Round

    spec = RewardPrimitiveSpec(primitive="x", steps=1000, reward="r", rounds=2, candidates=2)
    path = tmp_path / "rounds.json"
    path.write_text(json.dumps(GOOD_PROGRESS))
    assert _read_state(path, spec).rounds[0] == Round(round=1, steps=1024, mean_return=1.0, reward_version=2)
    path.write_text(text)
    with pytest.raises(PrimerError, match=re.escape(words)):
        _read_state(path, spec)


# -- round three: links inside stored folders, numbers too long to read, words that act ----


def _plant_in_new_jobs(monkeypatch: pytest.MonkeyPatch, plant: Callable[[Path], None]) -> None:
    """`plant(folder)` into each new job's own folder once its row exists, before it starts (a
    folder there before the row is a removed job's, set aside at creation)."""
    import core.jobs.queue as queue
    from core.jobs.record import job_dir

    real = queue.create_job

    def create(ws: Workspace, *args: Any, **kwargs: Any) -> Any:
        job = real(ws, *args, **kwargs)
        folder = job_dir(ws, job.id)
        folder.mkdir(parents=True, exist_ok=True)
        plant(folder)
        return job

    monkeypatch.setattr(queue, "create_job", create)


@pytest.mark.parametrize("zygote", ["on", "off"])
def test_a_jobs_log_planted_as_a_link_is_never_written_through(
    trained: Workspace, run_cli: Run, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, zygote: str
) -> None:
    """The job's process would write its output there: it writes nowhere, and the job fails
    saying why; the file the link leads to is unchanged, and none is created."""
    monkeypatch.setenv("PRIMER_ZYGOTE", zygote)
    victim, absent = tmp_path / "victim.txt", tmp_path / "absent.txt"
    victim.write_text("precious")

    def plant(folder: Path) -> None:
        (folder / "stderr.log").symlink_to(victim)
        (folder / "other.log").symlink_to(absent)

    _plant_in_new_jobs(monkeypatch, plant)
    code, _, err = run_cli(
        "train-primitive", "z", "--goal", "stable", "--steps", "64", "--candidates", "1", "--wait"
    )
    assert code == 1 and "symbolic link" in err, err
    assert victim.read_text() == "precious" and not absent.exists()


def test_a_job_refused_for_a_link_at_its_folder_leaves_no_queued_row(
    trained: Workspace, run_cli: Run, ws_path: Path, tmp_path: Path
) -> None:
    """A link planted where the next job's folder goes: the command that would queue the job is
    refused, and no row is left for a later listing or the app to start."""
    outside = tmp_path / "outside"
    outside.mkdir()
    (ws_path / "jobs").mkdir(exist_ok=True)
    next_id = int(trained.query("SELECT COALESCE(MAX(id), 0) + 1 AS n FROM jobs")[0]["n"])
    (ws_path / "jobs" / str(next_id)).symlink_to(outside)
    for args in (
        ("train-discriminator", "stable"),
        ("train-primitive", "z", "--goal", "stable", "--steps", "64", "--candidates", "1"),
    ):
        code, _, err = run_cli(*args)
        assert code == 2 and "symbolic link" in err, err
        assert trained.query("SELECT id FROM jobs") == [], args
    assert list(outside.iterdir()) == []


def test_files_inside_a_stored_folder_are_never_read_through_links(
    demo_ws_path: Path, tmp_path: Path
) -> None:
    """A primitive's policy file swapped for a link to a copy outside: nothing reads it, and
    `doctor` names the link (and leaves it)."""
    from core.cli import main

    folder = demo_ws_path / "models" / "primitives" / "p1"
    outside = tmp_path / "copy"
    shutil.copytree(folder, outside)
    (folder / "policy.json").unlink()
    (folder / "policy.json").symlink_to(outside / "policy.json")

    def run(*args: str) -> int:
        return main([*args, "-w", str(demo_ws_path)])

    for args in (("eval", "p1", "--episodes", "1"), ("export", "p1", "--out", str(tmp_path / "p1.zip"))):
        assert run(*args) == 2, args
    assert not (tmp_path / "p1.zip").exists()
    assert run("doctor", "--repair") == 1
    assert (folder / "policy.json").is_symlink() and (outside / "policy.json").exists()


def test_a_jobs_log_in_the_app_writes_out_what_would_act_on_the_terminal(ws: Workspace) -> None:
    from core.jobs.record import create_job, job_dir
    from tui.screens.job_log import job_log_text

    job = create_job(ws, "ppo", "n\x1b[2J", {}, 1)
    folder = job_dir(ws, job.id)
    folder.mkdir(parents=True)
    (folder / "stderr.log").write_bytes(b"x \x1b]0;PWNED\x07 \x1b[41mRED\x1b[0m\n")
    events = [
        {"step": 1, "total": 2, "metrics": {"\x1b[31mkey": 1.0, "nan": float("nan")}},
        {"step": "9", "total": 2, "metrics": {}},  # a line no job writes: left out
        {"step": 1, "total": 2, "metrics": [1]},
        {},  # nor these: a job writes its step and total in every line, never past its total
        {"event": "\x1b[2J", "time": 1},
        {"step": 999999, "total": 2, "metrics": {"x": 1e308}},
    ]
    (folder / "events.jsonl").write_text("\n".join(json.dumps(e) for e in events) + "\n")
    text = job_log_text(ws, get_job(ws, job.id)).plain
    assert "\x1b" not in text and "\x07" not in text and "PWNED" in text and "\\x1b[2J" in text
    assert "1 events" in text
    (folder / "stderr.log").unlink()
    (folder / "stderr.log").symlink_to("/etc/hostname")
    assert "(a symbolic link, not followed)" in job_log_text(ws, get_job(ws, job.id)).plain


def test_integers_too_long_to_read_are_refused_or_skipped_in_one_line(
    trained: Workspace, run_cli: Run, monkeypatch: pytest.MonkeyPatch
) -> None:
    """5,000 digits (past Python's limit for reading an integer) in the job settings, in
    `$PRIMER_JOB_OPTIONS` and in a job's events: one line each, or the line left out."""
    from core.jobs.record import create_job, job_dir

    big = "1" * 5000
    job = create_job(trained, "ppo", "n", {}, 1)
    job_dir(trained, job.id).mkdir(parents=True)
    lines = [f'{{"step": {big}, "total": 1}}', '{"step": 1, "total": 1, "metrics": {"x": NaN, "y": 2}}']
    (job_dir(trained, job.id) / "events.jsonl").write_text("\n".join(lines) + "\n")
    code, out, err = run_cli("job", "logs", str(job.id), "--json")  # strict JSON: no NaN
    assert code == 0 and json.loads(out) == [{"step": 1, "total": 1, "metrics": {"y": 2}}], err
    assert err.count("\n") == 1 and "1 line of it is not a progress event" in err
    # What a command carries to its job processes (a command itself starts without it).
    from core.jobs.settings import OPTIONS_VAR, job_settings

    monkeypatch.setenv(OPTIONS_VAR, f'{{"ray_cpus": {big}}}')
    with pytest.raises(PrimerError, match=f"\\${OPTIONS_VAR} is not JSON"):
        job_settings(trained)
    monkeypatch.delenv(OPTIONS_VAR)
    with trained.transaction() as db:
        db.execute("INSERT OR REPLACE INTO meta VALUES ('jobs', ?)", (f'{{"slots": {big}}}',))
    for args in (("jobs",), ("config",), ("config", "--slots", "2")):
        assert_refused(run_cli(*args), "job settings are damaged", "--reset")


def test_doctor_keeps_a_file_whose_row_names_it_wrongly(run_cli: Run, ws_path: Path) -> None:
    """An episode row whose path was changed (its file now looks unreferenced): `--repair`
    removes no file while a row names one that is missing, as that may be its only copy."""
    with Workspace.open(ws_path) as ws:
        rel = ws.query("SELECT path FROM episodes WHERE id = 1")[0]["path"]
        with ws.transaction() as db:
            db.execute("UPDATE episodes SET path = upper(path) WHERE id = 1")
    old = time.time() - 3600  # long past the age at which an unreferenced file is an orphan
    os.utime(ws_path / rel, (old, old))
    code, out, _ = run_cli("doctor", "--repair")
    assert code == 1 and "names a missing file" in out and "not removed" in out
    assert (ws_path / rel).exists()
    # A row pointed at another row's file: its own file is kept too (set aside, not deleted).
    with Workspace.open(ws_path) as ws, ws.transaction() as db:
        db.execute("UPDATE episodes SET path = (SELECT path FROM episodes WHERE id = 2) WHERE id = 1")
    data = (ws_path / rel).read_bytes()
    run_cli("doctor", "--repair")
    assert (ws_path / "orphans" / rel).read_bytes() == data


def test_doctor_names_the_rows_the_commands_send_it_for(
    demo_ws_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A primitive whose config is not its kind's, one of an unknown kind, and a demonstration
    whose menu is not JSON: the commands that read them say `primer doctor`, which names each."""
    from core.cli import main

    with Workspace.open(demo_ws_path) as ws, ws.transaction() as db:
        db.execute("UPDATE primitives SET config = 'not json' WHERE name = 'p1'")
        db.execute("UPDATE primitives SET kind = 'bogus' WHERE name = 'p2'")
        db.execute("UPDATE goals SET preset = 'nope:nope' WHERE id = (SELECT MIN(id) FROM goals)")
        db.execute(
            "INSERT INTO demonstrations (env_id, seed, start_step, segment, menu, policy_seed, who, state,"
            " created_at) VALUES ('LunarLander-v3', 0, 0, 10, 'not json', 0, 'person', 'stopped', 0)"
        )
    conn = sqlite3.connect(demo_ws_path / DB_NAME)  # foreign keys unchecked, as another program may
    with conn:
        conn.execute("UPDATE primitives SET goal_id = 999 WHERE name = 'p4'")
    conn.close()
    assert main(["primitives", "-w", str(demo_ws_path)]) == 1  # the sound ones listed, these said
    listed = capsys.readouterr()
    assert "primer doctor" in listed.err and "p3" in listed.out and "p1" not in listed.out
    assert "no goal 999" in listed.err and "p4" not in listed.out
    assert main(["doctor", "-w", str(demo_ws_path)]) == 1
    out = capsys.readouterr().out
    assert "primitive 'p1'" in out or "primitive 1" in out
    assert "unknown kind 'bogus'" in out and "demonstration" in out
    assert "its preset cannot be read (no preset file" in out and "nope.json" in out


def test_an_error_line_is_bounded(run_cli: Run, tmp_path: Path) -> None:
    """A goal name of ten million characters in a labels file: the error line stays short."""
    f = tmp_path / "labels.jsonl"
    f.write_text(json.dumps({"goal": "g" * 10_000_000, "episode": 1, "step": 0, "positive": True}) + "\n")
    code, _, err = run_cli("labels", "import", str(f))
    assert code == 2 and len(err) < 2100 and err.count("\n") == 1, len(err)


def test_a_workspace_given_as_a_file_or_a_link_to_nowhere_is_named_so(
    tmp_path: Path, ws_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from core.cli import main

    loop = tmp_path / "loop"
    loop.mkdir()
    (loop / DB_NAME).symlink_to(loop / DB_NAME)
    walled = tmp_path / "walled"
    shutil.copytree(ws_path, walled)
    (walled / f"{DB_NAME}-wal").unlink(missing_ok=True)
    (walled / f"{DB_NAME}-wal").symlink_to(tmp_path / "elsewhere")
    cases = (
        (walled, f"{DB_NAME}-wal is a symbolic link; remove it"),
        (ws_path / DB_NAME, "is the database of the workspace in its folder"),
        (Path("/etc/hostname"), "is a file; -w takes a workspace's folder"),
        (loop, "is a symbolic link; it leads nowhere"),
    )
    for root, words in cases:
        for command in ("episodes", "doctor"):
            code = main([command, "-w", str(root)])
            said = capsys.readouterr()
            if command == "doctor" and root == walled:  # a problem doctor reports, not a refusal
                assert code == 1 and words in said.out and not said.err, said
                continue
            assert code == 2 and words in said.err and said.err.count("\n") == 1, (command, said.err)


def test_an_npz_declaring_a_negative_length_is_refused_in_one_line(run_cli: Run, tmp_path: Path) -> None:
    import io

    buf = io.BytesIO()
    np.save(buf, np.zeros(3))
    header = buf.getvalue().replace(b"'shape': (3,)", b"'shape': (-1, 9223372036854775808)")
    with zipfile.ZipFile(tmp_path / "neg.npz", "w") as z:
        z.writestr("actions.npy", header)
    assert_refused(run_cli("import-episode", str(tmp_path / "neg.npz")), "negative length")


def test_an_evaluation_of_a_read_only_workspace_is_shown_not_kept(
    demo_ws_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from core.cli import main

    real = os.access

    def access(path: object, mode: int, **kw: object) -> bool:
        if mode & os.W_OK and str(path).startswith(str(demo_ws_path)):
            return False
        return real(path, mode, **kw)  # type: ignore[arg-type]

    monkeypatch.setattr(os, "access", access)
    before = snapshot(demo_ws_path)
    assert main(["eval", "p1", "--episodes", "2", "--json", "-w", str(demo_ws_path)]) == 0
    assert json.loads(capsys.readouterr().out)["episodes"] == 2
    assert snapshot(demo_ws_path) == before


def test_an_evaluation_that_cannot_be_kept_is_shown_and_said(
    demo_ws_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A plain file where the stored evaluations' folder belongs: the figures are printed, and
    that they were not kept is said on stderr."""
    from core.cli import main

    (demo_ws_path / "models" / "evaluations").write_text("not a folder")
    assert main(["eval", "p1", "--episodes", "2", "--json", "-w", str(demo_ws_path)]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["episodes"] == 2
    assert captured.err.count("was not kept in models/evaluations") == 1, captured.err
    assert (demo_ws_path / "models" / "evaluations").read_text() == "not a folder"
    # The doctor it sends the person to names the file, and --repair sets it aside.
    assert main(["doctor", "-w", str(demo_ws_path)]) == 1
    assert "models/evaluations: is a file where Primer keeps a folder" in capsys.readouterr().out
    main(["doctor", "--repair", "-w", str(demo_ws_path)])
    assert (demo_ws_path / "orphans" / "models" / "evaluations").read_text() == "not a folder"
    capsys.readouterr()
    assert main(["eval", "p1", "--episodes", "2", "-w", str(demo_ws_path)]) == 0
    assert "not kept" not in capsys.readouterr().err


def test_stored_job_settings_that_lie_are_damage_that_doctor_names(run_cli: Run, ws_path: Path) -> None:
    with Workspace.open(ws_path) as ws, ws.transaction() as db:
        db.execute("INSERT OR REPLACE INTO meta VALUES ('jobs', '{\"slots\": NaN}')")
    assert_refused(run_cli("jobs"), "job settings are damaged", "--reset")
    code, out, _ = run_cli("doctor")
    assert code == 1 and "job settings are damaged" in out


def test_a_primitive_config_with_negative_counts_is_refused(demo_ws_path: Path) -> None:
    with Workspace.open(demo_ws_path) as ws:
        with ws.transaction() as db:
            db.execute(
                "UPDATE primitives SET config = ? WHERE name = 'p1'",
                (json.dumps({"ppo": {}, "steps": -1, "goal": "x", "discriminator_version": 1}),),
            )
        from core.learn.primitives import list_primitives

        with pytest.raises(PrimerError, match="steps must not be negative"):
            list_primitives(ws)


def test_a_jobs_log_planted_as_a_hard_link_is_not_written_to(
    trained: Workspace, run_cli: Run, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from core.jobs.queue import _log_file

    shared = tmp_path / "shared.txt"
    shared.write_text("precious")
    planted: list[Path] = []

    def plant(folder: Path) -> None:
        os.link(shared, folder / "stderr.log")
        assert _log_file(trained, int(folder.name)) == Path(os.devnull)  # where the job writes
        planted.append(folder)

    _plant_in_new_jobs(monkeypatch, plant)
    args = ("--goal", "stable", "--steps", "64", "--candidates", "1", "--wait")
    run_cli("train-primitive", "z", *args)
    assert shared.read_text() == "precious" and planted
    (planted[0] / "stderr.log").unlink()
    assert _log_file(trained, int(planted[0].name)) == planted[0] / "stderr.log"


def test_round_four_links_on_the_way_to_orphans_hard_links_and_temporary_looking_names(
    run_cli: Run, ws_path: Path, trained: Workspace, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """`orphans/` linked elsewhere: nothing moved there. A job's events file planted as a hard
    link: the job refuses to run. A row's file named like a dead writer's temporary: kept."""
    outside = tmp_path / "outside"
    outside.mkdir()
    (ws_path / "orphans").symlink_to(outside)
    stray = ws_path / "episodes" / "stray.npz"
    shutil.copyfile(next((ws_path / "episodes").glob("*.npz")), stray)
    old = time.time() - 7200
    os.utime(stray, (old, old))
    code, out, _ = run_cli("doctor", "--repair")
    assert code == 1 and "not moved" in out and stray.exists() and not any(outside.iterdir())
    # A hard link in a job's folder.
    shared = tmp_path / "shared.txt"
    shared.write_text("precious")
    _plant_in_new_jobs(monkeypatch, lambda folder: os.link(shared, folder / "events.jsonl"))
    from core.jobs import wait_job
    from core.jobs.kinds.discriminator import discriminator_spec, submit_discriminator

    job = wait_job(trained, submit_discriminator(trained, discriminator_spec(trained, "stable")).id)
    assert job.state == "failed" and "hard link" in job.error and shared.read_text() == "precious"
    # A row's file whose name looks like a dead writer's temporary.
    with Workspace.open(ws_path) as ws:
        rel = ws.query("SELECT path FROM episodes WHERE id = 1")[0]["path"]
        odd = "episodes/.ep.npz.primer-4000000.abcdefgh.tmp"
        os.replace(ws_path / rel, ws_path / odd)
        with ws.transaction() as db:
            db.execute("UPDATE episodes SET path = ? WHERE id = 1", (odd,))
    os.utime(ws_path / odd, (old, old))
    run_cli("episodes")
    run_cli("doctor", "--repair")
    assert (ws_path / odd).exists()


# -- round five: stored marks, folders and counts that lie, a full disk ----------------------


def test_a_seed_mark_too_long_to_read_is_ignored(run_cli: Run, ws_path: Path) -> None:
    """`meta.next_seed` of 5,000 digits (past what Python reads as an int): the episodes say
    which seeds are used, and recording goes on after them."""
    with Workspace.open(ws_path) as ws, ws.transaction() as db:
        db.execute("INSERT OR REPLACE INTO meta VALUES ('next_seed', ?)", ("9" * 5000,))
        top = int(db.execute("SELECT MAX(seed) FROM episodes").fetchone()[0])
    code, _, err = run_cli("record", "--episodes", "1")
    assert code == 0, err
    with Workspace.open(ws_path) as ws:
        assert int(ws.query("SELECT MAX(seed) FROM episodes")[0][0]) == top + 1


def test_a_model_row_pointing_at_another_folder_is_refused_before_anything_is_queued(
    demo_ws_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A reward model row whose folder is a primitive's: refused where the row is read, in one
    line, with no job queued; doctor names it."""
    with Workspace.open(demo_ws_path) as ws, ws.transaction() as db:
        db.execute(
            "INSERT INTO reward_models (name, version, path, config, metrics, created_at)"
            " VALUES ('r', 1, 'models/primitives/p1', '{}', '{\"accuracy\": 1, \"n_train\": 1,"
            ' "n_holdout": 1}\', 0)'
        )
    from core.cli import main

    before = snapshot(demo_ws_path)
    code = main(["train-primitive", "t", "--reward", "r", "--steps", "64", "-w", str(demo_ws_path)])
    assert_refused((code, "", capsys.readouterr().err), "'models/primitives/p1', not its own")
    assert snapshot(demo_ws_path) == before
    assert main(["doctor", "-w", str(demo_ws_path)]) == 1
    assert "not its own 'models/rewards/r/v1'" in capsys.readouterr().out
    # The listing names it and lists the rest (none here), exit 1: not a refusal of them all.
    assert main(["reward-models", "-w", str(demo_ws_path)]) == 1
    listed = capsys.readouterr()
    assert "no other reward models" in listed.out and "not its own" in listed.err, listed


def test_round_five_rows_doctor_names(
    run_cli: Run, trained: Workspace, ws_path: Path, tmp_path: Path
) -> None:
    """A job config whose steps are infinite, damaged case study settings, and a FIFO planted in
    a job's folder: `doctor` names each, and reading none of them hangs."""
    from core.jobs import wait_job
    from core.jobs.kinds.discriminator import discriminator_spec, submit_discriminator

    job = wait_job(trained, submit_discriminator(trained, discriminator_spec(trained, "stable")).id)
    with trained.transaction() as db:
        config = json.loads(db.execute("SELECT config FROM jobs WHERE id = ?", (job.id,)).fetchone()[0])
        config["discriminator"]["max_epochs"] = 1e309
        db.execute("UPDATE jobs SET config = ? WHERE id = ?", (json.dumps(config), job.id))
        db.execute("INSERT OR REPLACE INTO meta VALUES ('casestudy', '[1, 2]')")
    os.mkfifo(ws_path / "jobs" / str(job.id) / "planted")
    code, out, _ = run_cli("doctor")
    assert code == 1, out
    assert f"job {job.id}:" in out and "max_epochs" in out
    assert "case study settings are damaged" in out
    assert "planted: not a regular file" in out
    assert_refused(run_cli("job", "resume", str(job.id)), "max_epochs")
    assert_refused(run_cli("casestudy", "lunarlander"), "case study settings are damaged")


def test_names_say_what_they_name(demo_ws_path: Path) -> None:
    from core.learn.primitives import check_new_primitive

    with Workspace.open(demo_ws_path) as ws, pytest.raises(PrimerError, match=r"^primitive name 'bad name'"):
        check_new_primitive(ws, "bad name")


def test_a_workspace_path_no_folder_can_be_made_at_says_why(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """-w through a loop of two links, or under a file: not "create one with init", which fails."""
    from core.cli import main

    (tmp_path / "a").symlink_to(tmp_path / "b")
    (tmp_path / "b").symlink_to(tmp_path / "a")
    (tmp_path / "file").write_text("x")
    for where, words in ((tmp_path / "a", "leads nowhere"), (tmp_path / "file" / "sub", "is a file")):
        assert main(["episodes", "-w", str(where)]) == 2
        err = capsys.readouterr().err
        assert words in err and "primer init" not in err, err


def test_a_full_disk_still_reads_and_says_it_is_full(
    ws_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """SQLite cannot make its shared memory on a full disk, even to read: the workspace opens
    for reading from the file alone (its log being empty), and a write says the disk is full."""
    import core.store.workspace as workspace

    real = workspace._connect

    def no_room(path: Path, writable: bool = True) -> sqlite3.Connection:
        if writable:
            raise sqlite3.OperationalError("disk I/O error")
        return real(path, writable)

    monkeypatch.setattr(workspace, "_connect", no_room)
    monkeypatch.setattr(workspace, "_full", lambda db: True)
    from core.cli import main

    assert main(["episodes", "-w", str(ws_path)]) == 0
    assert "record" in capsys.readouterr().out
    before = snapshot(ws_path)
    assert main(["goal", "add", "more", "-w", str(ws_path)]) == 2
    assert "is full" in capsys.readouterr().err
    assert snapshot(ws_path) == before


def test_a_primer_database_lacking_tables_is_refused_before_it_is_migrated(tmp_path: Path) -> None:
    from core.store.schema import SCHEMA_VERSION

    ws = Workspace.create(tmp_path / "w", "CartPole-v1")
    ws.close()
    db = tmp_path / "w" / DB_NAME
    conn = sqlite3.connect(db)
    conn.execute("DROP TABLE segments")  # made by migration 3: a version-3 workspace has it
    conn.execute("UPDATE meta SET value = '3' WHERE key = 'schema_version'")
    conn.commit()
    conn.close()
    assert SCHEMA_VERSION > 1
    with pytest.raises(PrimerError, match="lacks the tables segments"):
        Workspace.open(tmp_path / "w")
    conn = sqlite3.connect(db)
    assert conn.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()[0] == "3"
    conn.close()


def test_a_jobs_progress_never_passes_its_total(trained: Workspace, run_cli: Run) -> None:
    """PPO stops only after whole rollouts: a 64-step primitive runs one rollout of 16 x 128,
    and its job counts against that, never "2048 of 64"."""
    code, _, err = run_cli(
        "train-primitive", "z", "--goal", "stable", "--steps", "64", "--candidates", "1", "--wait"
    )
    assert code == 0, err
    job = get_job(trained, int(trained.query("SELECT MAX(id) FROM jobs")[0][0]))
    assert job.state == "done" and job.step == job.total == 16 * 128, job


def test_an_events_line_is_one_line_to_print(ws: Workspace) -> None:
    """A planted events line with a metric of a million characters, and a thousand metrics:
    what is read of it is bounded, so `job logs` prints one short line."""
    from core.jobs.record import MAX_METRICS, MAX_WORDS, create_job, job_dir, read_events

    job = create_job(ws, "ppo", "x", {}, 1)
    folder = job_dir(ws, job.id)
    folder.mkdir(parents=True)
    metrics = {"big": "x" * 10**6, "k" * 10**4: 1.0} | {f"m{i}": i for i in range(1000)}
    (folder / "events.jsonl").write_text(
        json.dumps({"step": 1, "total": 2, "metrics": metrics, "junk": [0] * 10**5})
    )
    (event,) = read_events(ws, job.id)
    assert set(event) == {"step", "total", "metrics"} and len(event["metrics"]) == MAX_METRICS
    assert all(len(k) <= MAX_WORDS and len(str(v)) <= MAX_WORDS for k, v in event["metrics"].items())


# -- round six: an env that breaks its API, imports that repeat, weights and logs that lie --------


class _Broken(gym.Env):  # type: ignore[type-arg]
    """A Gymnasium env that answers out of the API as `how` says."""

    def __init__(self, how: str) -> None:
        self.how = how
        self.observation_space = gym.spaces.Box(-1, 1, (2,), np.float32)
        self.action_space = gym.spaces.Discrete(2)

    def reset(self, **kwargs: object) -> object:  # type: ignore[override]
        if self.how == "reset raises":
            raise ValueError("boom")
        if self.how == "reset exits":
            raise SystemExit(3)
        return 5 if self.how == "reset no tuple" else (np.zeros(2, np.float32), {})

    def step(self, action: object) -> object:  # type: ignore[override]
        obs, reward = np.zeros(2, np.float32), 1.0
        if self.how == "shape":
            obs = np.zeros(7, np.float32)
        if self.how == "nan obs":
            obs = np.full(2, np.nan, np.float32)
        if self.how == "text reward":
            reward = "abc"  # type: ignore[assignment]
        if self.how == "inf reward":
            reward = float("inf")
        if self.how == "two values":
            return obs, reward
        return obs, reward, False, False, {}


@pytest.mark.parametrize(
    ("how", "words"),
    [
        ("reset raises", "reset() failed (ValueError: boom)"),
        ("reset exits", "reset() failed (SystemExit: 3)"),
        ("reset no tuple", "it must give (observation, info)"),
        ("shape", "its observation has shape (7,)"),
        ("nan obs", "its observation must be finite numbers"),
        ("text reward", "its reward must be a number"),
        ("inf reward", "its reward must be finite"),
        ("two values", "it must give (observation, reward, terminated, truncated, info)"),
    ],
)
def test_an_env_breaking_gymnasiums_api_is_one_line_naming_the_call(how: str, words: str) -> None:
    from core.envs.checked import CheckedEnv

    env = CheckedEnv(_Broken(how), "Mine-v0")
    with pytest.raises(PrimerError, match=re.escape(words)) as caught:
        env.reset(seed=0)
        env.step(0)
    assert str(caught.value).startswith("the env Mine-v0: ")


def test_a_users_env_without_a_time_limit_still_ends(monkeypatch: pytest.MonkeyPatch) -> None:
    """An env that never terminates (no time limit of its own): cut, as truncated, so a recording,
    an evaluation or a preview always ends."""
    import core.envs.checked as checked

    class Endless(gym.Env):  # type: ignore[type-arg]
        observation_space = gym.spaces.Box(-1, 1, (2,), np.float32)
        action_space = gym.spaces.Discrete(2)
        metadata = {"render_modes": ["rgb_array"]}

        def __init__(self, render_mode: str | None = None) -> None:
            self.render_mode = render_mode

        def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple:
            return np.zeros(2, np.float32), {}

        def step(self, action: int) -> tuple:
            return np.zeros(2, np.float32), 0.0, False, False, {}

    gym.register("PrimerEndless-v0", entry_point=Endless)
    monkeypatch.setattr(checked, "MAX_EPISODE_STEPS", 50)
    try:
        env = make_env("PrimerEndless-v0")
        env.reset(seed=0)
        steps, truncated = 0, False
        while not truncated:
            _, _, _, truncated, _ = env.step(0)
            steps += 1
        assert steps == 50
    finally:
        del gym.envs.registry["PrimerEndless-v0"]


def test_a_kit_whose_wrapper_hides_the_time_limit_is_cut_at_the_bound(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The spec says 500 steps, the kit's wrapper never ends an episode: cut at the bound."""
    import core.envs.checked as checked
    import core.envs.env as env_module

    class Endless(gym.Wrapper):  # type: ignore[type-arg]
        def step(self, action: object) -> tuple:
            obs, reward, _, _, info = self.env.unwrapped.step(action)
            return obs, reward, False, False, info

    class Kit:
        def wrap(self, env: gym.Env) -> gym.Env:  # type: ignore[type-arg]
            return Endless(env)

    monkeypatch.setattr(env_module, "_kit", lambda env_id: Kit())
    monkeypatch.setattr(checked, "MAX_EPISODE_STEPS", 40)
    env = make_env("CartPole-v1")
    env.reset(seed=0)
    steps, truncated = 0, False
    while not truncated:
        _, _, _, truncated, _ = env.step(0)
        steps += 1
    assert steps == 40


def test_a_shipped_env_with_a_stored_endless_limit_is_cut_at_the_bound(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """MiniGrid's own limit from the workspace's stored settings (max_steps of 1e9) ends no
    recording: the bound cuts a shipped env's episodes too."""
    import core.envs.checked as checked

    monkeypatch.setattr(checked, "MAX_EPISODE_STEPS", 30)
    env = make_env("MiniGrid-Empty-5x5-v0", {"max_steps": 10**9})
    env.reset(seed=0)
    steps, truncated = 0, False
    while not truncated:
        _, _, terminated, truncated, _ = env.step(0)  # turning left never reaches the goal
        assert not terminated
        steps += 1
    assert steps == 30


def test_a_row_claiming_an_endless_episode_is_refused_in_one_line(run_cli: Run, ws_path: Path) -> None:
    with Workspace.open(ws_path) as ws, ws.transaction() as db:
        db.execute("UPDATE episodes SET length = ? WHERE id = 2", (2**63 - 1,))
    for args in (
        ("suggest", "stable", "--count", "2"),
        ("label-auto", "stable", "--preset", "lunarlander:stable", "--count", "5"),
    ):
        refused_unchanged(run_cli, ws_path, args, "episode 2", "is not from 0 to 1,000,000 steps")
    code, out, _ = run_cli("doctor")
    assert code == 1 and "is not from 0 to 1,000,000 steps" in out


def test_suggestions_before_any_label_of_a_goal_that_ignores_components(run_cli: Run, ws_path: Path) -> None:
    """A goal ignoring components 0 and 1, with no label yet: suggest picks at random."""
    assert run_cli("goal", "add", "level", "--ignore", "0,1")[0] == 0
    code, out, err = run_cli("suggest", "level", "--count", "2")
    assert code == 0 and len(out.strip().splitlines()) == 3, err


def test_a_fifo_in_a_jobs_folder_fails_the_job_never_hangs_it(
    trained: Workspace, monkeypatch: pytest.MonkeyPatch
) -> None:
    from core.jobs import wait_job
    from core.jobs.kinds.discriminator import discriminator_spec, submit_discriminator

    _plant_in_new_jobs(monkeypatch, lambda folder: os.mkfifo(folder / "events.jsonl"))
    job = wait_job(trained, submit_discriminator(trained, discriminator_spec(trained, "stable")).id)
    assert job.state == "failed" and "not a regular file" in job.error, job


def test_a_label_already_saved_is_never_changed_by_an_import(run_cli: Run, tmp_path: Path) -> None:
    assert run_cli("label", "stable", "1", "2", "--positive")[0] == 0
    same = {"goal": "stable", "episode": 1, "step": 2, "positive": True, "source": "other", "created_at": 0}
    new = same | {"step": 3}
    path = _write(tmp_path / "l.jsonl", same, new)
    code, out, _ = run_cli("labels", "import", str(path))
    assert code == 0 and "imported 1 label from" in out
    other_way = _write(tmp_path / "o.jsonl", same | {"positive": False}, same | {"step": 4})
    code, _, err = run_cli("labels", "import", str(other_way))
    assert code == 2 and "labelled the other way in the workspace" in err
    code, out, _ = run_cli("--json", "labels", "stable")
    rows = {r["step"]: r for r in json.loads(out) if r["episode"] == 1}
    assert rows[2]["positive"] is True and rows[2]["source"] != "other" and 4 not in rows


def test_comparisons_imported_twice_count_once_and_lines_that_say_nothing_are_refused(
    run_cli: Run, tmp_path: Path
) -> None:
    path = _write(tmp_path / "c.jsonl", _line(), _line())
    code, out, err = run_cli("comparisons", "import", str(path))
    assert code == 0 and "imported 1" in out, err
    code, out, _ = run_cli("comparisons", "import", str(path))
    assert code == 0 and "imported 0" in out and "has every comparison in it already" in out
    assert_refused(
        run_cli("comparisons", "import", str(_write(tmp_path / "s.jsonl", _line(worse=_segment())))),
        "same segment",
    )
    assert_refused(
        run_cli("comparisons", "import", str(_write(tmp_path / "x.jsonl", _line(extra=1)))),
        "unknown field 'extra'",
    )


def test_an_import_says_the_comparisons_that_oppose_one_held(run_cli: Run, tmp_path: Path) -> None:
    first = _write(tmp_path / "a.jsonl", _line())
    assert run_cli("comparisons", "import", str(first))[0] == 0
    flipped = _line(better=_segment(4), worse=_segment())
    code, out, err = run_cli("comparisons", "import", str(_write(tmp_path / "b.jsonl", flipped)))
    assert code == 0 and "imported 1" in out and "1 of the comparisons imported say the opposite" in err, err
    code, out, err = run_cli("comparisons", "import", str(_write(tmp_path / "c.jsonl", _line(source="demo"))))
    assert code == 0 and "imported 1" in out and "opposite" not in err, err  # agreeing, another source


def test_weights_of_nan_are_refused_even_with_a_matching_checksum(trained: Workspace) -> None:
    from safetensors.torch import load, save

    from core.common.fileio import sha256_bytes
    from core.learn.discriminator import get_discriminator_info, load_discriminator
    from core.learn.nets import SPEC, WEIGHTS

    folder = trained.folder(get_discriminator_info(trained, "stable").path)
    tensors = load((folder / WEIGHTS).read_bytes())
    first = next(iter(tensors))
    tensors[first] = tensors[first] * float("nan")
    data = save(tensors)
    (folder / WEIGHTS).write_bytes(data)
    spec = json.loads((folder / SPEC).read_text())
    spec["sha256"] = sha256_bytes(data)
    (folder / SPEC).write_text(json.dumps(spec))
    with pytest.raises(PrimerError, match="NaN or infinite weights"):
        load_discriminator(trained, "stable")


@pytest.mark.parametrize(
    ("change", "words"),
    [({"dtype": "float16"}, "dtype 'float16'"), ({"n_steps": 10**11}, "'n_steps' must be")],
)
def test_a_policy_file_asking_for_what_no_policy_has_is_refused(
    demo_ws_path: Path, change: dict, words: str
) -> None:
    from core.learn.policy_store import CONFIG, load_ppo

    folder = demo_ws_path / "models" / "primitives" / "p1"
    config = json.loads((folder / CONFIG).read_text())
    if "dtype" in change:
        config["observation_space"]["dtype"] = change["dtype"]
    else:
        config["ppo"]["n_steps"] = change["n_steps"]
    (folder / CONFIG).write_text(json.dumps(config))
    with pytest.raises(PrimerError, match=re.escape(words)):
        load_ppo(folder)


def test_a_job_log_past_what_is_read_is_read_by_its_end(ws: Workspace) -> None:
    import core.jobs.record as record

    job = record.create_job(ws, "ppo", "x", {}, 1)
    folder = record.job_dir(ws, job.id)
    folder.mkdir(parents=True)
    lines = [json.dumps({"step": i, "total": 999, "metrics": {}}) for i in range(1000)]
    (folder / "events.jsonl").write_text("\n".join(lines) + "\n")
    events, left_out = record.read_event_log(ws, job.id, limit=2000)
    assert events[-1]["step"] == 999 and 0 < len(events) < 1000
    assert "only its last" in left_out and "not a progress event" not in left_out  # said, not silent


def test_a_followed_job_log_is_parsed_once_as_it_grows(ws: Workspace) -> None:
    """A screen polling a job's log parses what was appended since its last read, at most the
    end `limit` of it: a 40 MB line planted in it is never parsed at every poll."""
    import core.jobs.record as record

    job = record.create_job(ws, "ppo", "x", {}, 1)
    folder = record.job_dir(ws, job.id)
    folder.mkdir(parents=True)
    log = folder / "events.jsonl"

    def lines(steps: range) -> str:
        return "".join(json.dumps({"step": i, "total": 999, "metrics": {}}) + "\n" for i in steps)

    log.write_text(lines(range(10)) + '{"step": 10, "tot')  # a line being written
    follower = record.EventFollower(ws, job.id, limit=5000)
    assert [e["step"] for e in follower.read()] == list(range(10))
    with log.open("a") as fh:
        fh.write('al": 999, "metrics": {}}\n' + lines(range(11, 13)))
    assert [e["step"] for e in follower.read()][-3:] == [10, 11, 12] and follower.offset == log.stat().st_size
    with log.open("a") as fh:  # more at once than is read: its end alone, from a whole line
        fh.write("x" * 20_000 + "\n" + lines(range(13, 200)))
    steps = [e["step"] for e in follower.read()]
    assert steps[-1] == 199 and steps[0] > 13 and steps == list(range(steps[0], 200))
    log.write_text(lines(range(3)))  # replaced by a shorter one: read again from its start
    assert [e["step"] for e in follower.read()] == [0, 1, 2]


def test_a_file_system_refusing_a_write_is_said_in_words(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import errno

    from core.common.fileio import write_bytes_atomic

    target = tmp_path / "f.bin"
    target.write_bytes(b"kept")
    for code, words in ((errno.ENOSPC, "the disk is full"), (errno.EROFS, "read-only")):

        def refuse(src: object, dst: object, code: int = code) -> None:
            raise OSError(code, os.strerror(code))

        monkeypatch.setattr(os, "replace", refuse)
        with pytest.raises(PrimerError, match=words):
            write_bytes_atomic(target, b"new")
        monkeypatch.undo()
        assert target.read_bytes() == b"kept" and [p.name for p in tmp_path.iterdir()] == ["f.bin"]


def test_policy_weights_of_nan_are_refused_even_with_a_matching_checksum(demo_ws_path: Path) -> None:
    from safetensors.torch import load, save

    from core.common.fileio import sha256_bytes
    from core.learn.policy_store import CONFIG, load_ppo

    folder = demo_ws_path / "models" / "primitives" / "p1"
    config = json.loads((folder / CONFIG).read_text())
    tensors = load((folder / config["weights"]).read_bytes())
    key = next(k for k in tensors if k.startswith("policy/"))
    tensors[key] = tensors[key] * float("nan")
    data = save(tensors)
    (folder / config["weights"]).write_bytes(data)
    config["sha256"] = sha256_bytes(data)
    (folder / CONFIG).write_text(json.dumps(config))
    with pytest.raises(PrimerError, match="NaN or infinite weights"):
        load_ppo(folder)


# -- round seven: SQL planted in the database, side files that are not files ----------------------


@pytest.mark.parametrize(
    "planted",
    [
        "CREATE TRIGGER hang BEFORE INSERT ON episodes BEGIN SELECT count(*) FROM"
        " (WITH RECURSIVE r(x) AS (SELECT 1 UNION ALL SELECT x + 1 FROM r) SELECT x FROM r); END",
        "ALTER TABLE goals RENAME TO goals_real; CREATE VIEW goals AS SELECT * FROM goals_real WHERE"
        " (SELECT count(*) FROM (WITH RECURSIVE r(x) AS (SELECT 1 UNION ALL SELECT x + 1 FROM r)"
        " SELECT x FROM r))",
    ],
)
def test_a_view_or_trigger_planted_in_the_database_is_refused_never_run(
    run_cli: Run, ws_path: Path, planted: str
) -> None:
    """A recursive trigger on inserts, or a table replaced by a recursive view: either would never
    end; both are refused in one line before any statement runs them, by doctor too."""
    conn = sqlite3.connect(ws_path / DB_NAME)
    conn.executescript(planted)
    conn.close()
    for args in (("episodes",), ("goals",), ("record", "--episodes", "1")):
        refused_unchanged(run_cli, ws_path, args, "Primer never makes")
    code, out, _ = run_cli("doctor")
    assert code == 1 and "Primer never makes" in out


@pytest.mark.parametrize("side", ["-wal", "-shm"])
def test_a_database_side_file_that_is_a_fifo_is_named(run_cli: Run, ws_path: Path, side: str) -> None:
    os.mkfifo(ws_path / (DB_NAME + side))
    assert_refused(run_cli("episodes"), f"{DB_NAME}{side} is not a regular file")
    code, out, err = run_cli("doctor")  # a problem doctor reports, not a refusal of it
    assert code == 1 and f"{DB_NAME}{side} is not a regular file" in out and not err


def test_a_database_hard_linked_from_another_folder_is_refused(
    run_cli: Run, ws_path: Path, tmp_path: Path
) -> None:
    """Two folders sharing one database would each add rows naming their own files."""
    other = tmp_path / "other"
    other.mkdir()
    os.link(ws_path / DB_NAME, other / DB_NAME)
    before = (ws_path / DB_NAME).read_bytes()
    for args in (("episodes",), ("record", "--episodes", "1")):
        assert_refused(run_cli(*args), "hard link to a database file elsewhere")
    from core.cli import main

    assert main(["record", "--episodes", "1", "-w", str(other)]) == 2
    assert (ws_path / DB_NAME).read_bytes() == before
    code, out, _ = run_cli("doctor")
    assert code == 1 and "hard link" in out


def test_observations_float32_cannot_hold_and_buffers_an_env_reuses() -> None:
    """1e300 in a float64 observation would be stored as inf: refused. An env handing out one
    buffer it changes in place: each step's observation is Primer's own copy."""
    from core.envs.checked import CheckedEnv

    class Wide(_Broken):
        def __init__(self) -> None:
            super().__init__("")
            self.observation_space = gym.spaces.Box(-np.inf, np.inf, (2,), np.float64)
            self.buffer = np.zeros(2)

        def step(self, action: object) -> object:  # type: ignore[override]
            self.buffer += 1
            return self.buffer, 0.0, False, False, {}

    env = CheckedEnv(Wide(), "Mine-v0")
    first = env.step(0)[0]
    second = env.step(0)[0]
    assert first[0] == 1 and second[0] == 2
    env.env.buffer[:] = 1e300  # type: ignore[attr-defined]
    env.env.buffer -= 1  # type: ignore[attr-defined]
    with pytest.raises(PrimerError, match="finite numbers float32 can hold"):
        env.step(0)


def test_a_users_env_picture_that_is_not_rgb_is_one_line() -> None:
    from core.envs.checked import CheckedEnv

    class Floaty(_Broken):
        render_mode = "rgb_array"

        def render(self) -> object:
            return np.zeros((4, 4, 3), np.float32)

    with pytest.raises(
        PrimerError, match=re.escape("the env Mine-v0: render() answered out of Gymnasium's API")
    ):
        CheckedEnv(Floaty(""), "Mine-v0").render()


def test_sqlite_side_files_hard_linked_elsewhere_are_refused(
    run_cli: Run, ws_path: Path, tmp_path: Path
) -> None:
    """A hard link at `primer.sqlite-wal`: SQLite would write the other file too."""
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    for side in ("-wal", "-shm"):
        os.link(victim, ws_path / (DB_NAME + side))
        for args in (("episodes",), ("record", "--episodes", "1"), ("doctor",)):
            code, out, err = run_cli(*args)
            assert code in (1, 2) and "hard link" in out + err, (args, out, err)
        assert victim.read_text() == "precious"
        (ws_path / (DB_NAME + side)).unlink()


def test_a_stored_time_limit_past_the_bound_is_cut_at_it(monkeypatch: pytest.MonkeyPatch) -> None:
    import core.envs.checked as checked

    monkeypatch.setattr(checked, "MAX_EPISODE_STEPS", 30)
    env = make_env("Pendulum-v1", {"max_episode_steps": 10**12})
    env.reset(seed=0)
    steps, truncated = 0, False
    while not truncated:
        _, _, _, truncated, _ = env.step(env.action_space.sample())
        steps += 1
    assert steps == 30


def test_doctor_names_hard_links_and_fifos_among_the_episodes(
    run_cli: Run, ws_path: Path, tmp_path: Path
) -> None:
    episode = next((ws_path / "episodes").glob("*.npz"))
    shutil.copyfile(episode, tmp_path / "copy.npz")
    os.link(tmp_path / "copy.npz", ws_path / "episodes" / "shared.npz")
    os.mkfifo(ws_path / "episodes" / "pipe")
    code, out, _ = run_cli("doctor")
    assert (
        code == 1 and "episodes/shared.npz: a hard link" in out and "episodes/pipe: not a regular file" in out
    )


def test_actions_numbered_from_one_are_refused_when_the_env_is_checked() -> None:
    from core.envs.env import validate_env

    class FromOne(_Broken):
        metadata = {"render_modes": ["rgb_array"]}

        def __init__(self, render_mode: str | None = None) -> None:
            super().__init__("")
            self.render_mode = render_mode
            self.action_space = gym.spaces.Discrete(2, start=1)

    gym.register("PrimerFromOne-v0", entry_point=FromOne)
    try:
        with pytest.raises(PrimerError, match="numbers its actions from 1"):
            validate_env("PrimerFromOne-v0")
    finally:
        del gym.envs.registry["PrimerFromOne-v0"]


def test_round_seven_small_refusals() -> None:
    """A kit raising past Exception is said in one line; indices only in ASCII digits."""
    from core.envs.kits import GenericKit
    from core.envs.kits.guard import Guarded
    from core.store.goals import parse_ignore

    class Odd(BaseException):
        pass

    class Deep(GenericKit):
        name = "deep"

        def focus(self, obs: object) -> None:
            raise Odd("down there")

    with pytest.raises(PrimerError, match=re.escape("'deep': focus() failed (Odd: down there)")):
        Guarded(Deep()).focus(None)  # type: ignore[arg-type]
    for text in ("٣", "1_0", "9" * 40):
        with pytest.raises(PrimerError, match="indices like 0,1"):
            parse_ignore(text, 8)
    assert parse_ignore(" 0, 3 ", 8) == (0, 3)


def test_two_resumes_of_one_job_at_once_run_it_once(ws: Workspace, monkeypatch: pytest.MonkeyPatch) -> None:
    """The second resume read the job as failed, but the first has queued it meanwhile: the
    second is told, and the job is not queued again (two runners would share its folder)."""
    import dataclasses

    import core.jobs.queue as queue
    from core.jobs.record import create_job, update_job

    job = create_job(ws, "ppo", "x", {}, 1)
    update_job(ws, job.id, state="failed")
    stale = dataclasses.replace(get_job(ws, job.id))
    update_job(ws, job.id, state="running")  # the other resume got there first
    real = queue.get_job
    calls = iter([stale])
    monkeypatch.setattr(queue, "get_job", lambda w, i: next(calls, None) or real(w, i))
    monkeypatch.setattr(queue, "reconcile", lambda w, launcher=None: None)
    with pytest.raises(PrimerError, match="another command resumed it"):
        queue.resume_job(ws, job.id)
    assert get_job(ws, job.id).state == "running"


def test_a_damaged_job_row_hides_no_other_in_primer_jobs(run_cli: Run, ws_path: Path) -> None:
    conn = sqlite3.connect(ws_path / DB_NAME)
    with conn:
        for name, config in (("bad", "not json"), ("fine", "{}")):
            conn.execute(
                "INSERT INTO jobs (kind, name, state, config, created_at) VALUES ('ppo', ?, 'failed', ?, 0)",
                (name, config),
            )
    conn.close()
    code, out, err = run_cli("jobs")
    assert code == 1 and "fine" in out and "bad" not in out
    assert "job 1: its config in primer.sqlite is not JSON" in err and "Traceback" not in err


def test_a_seed_workspace_holding_a_link_is_not_copied_by_compare(ws_path: Path, tmp_path: Path) -> None:
    """`compare` copies a seed's workspace for each method: a link planted in it would copy
    what it leads to (a home folder); refused, naming it, and nothing is copied."""
    from core.study.compare.workspaces import copy_demonstrated

    (tmp_path / "outside").mkdir()
    (tmp_path / "outside" / "secret.txt").write_text("secret")
    os.symlink(tmp_path / "outside", ws_path / "episodes" / "zz-link")
    with pytest.raises(PrimerError, match="zz-link is a symbolic link"):
        copy_demonstrated(ws_path, tmp_path / "copy")
    assert not (tmp_path / "copy").exists()
    os.unlink(ws_path / "episodes" / "zz-link")
    os.symlink(tmp_path / "outside", tmp_path / "linked-copy")
    with pytest.raises(PrimerError, match="the copy's folder"):
        copy_demonstrated(ws_path, tmp_path / "linked-copy")
    assert (tmp_path / "outside" / "secret.txt").read_text() == "secret"


def test_demonstration_rows_that_no_demonstration_writes(run_cli: Run, demo_ws_path: Path) -> None:
    """A menu that is not JSON, a negative count, a return of 1e999: that row is named, the
    rest listed (exit 1); a primitive claiming -5 PPO steps is named by `primitives`."""
    from core.cli import main

    def run(*args: str) -> tuple[int, str, str]:
        import contextlib
        import io

        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main([*args, "-w", str(demo_ws_path)])
        return code, out.getvalue(), err.getvalue()

    for seed in (60, 61):
        _one_choice_demonstrated(demo_ws_path, seed)
    conn = sqlite3.connect(demo_ws_path / DB_NAME)
    with conn:
        conn.execute("UPDATE demonstrations SET choices = -3 WHERE id = (SELECT MIN(id) FROM demonstrations)")
        conn.execute("UPDATE primitives SET steps = -5 WHERE id = (SELECT MIN(id) FROM primitives)")
    conn.close()
    code, out, err = run("demos")
    assert code == 1 and err.count("\n") == 1 and "counts, return or seconds" in err, (out, err)
    assert len(out.strip().splitlines()) >= 2  # the header and the other demonstration
    code, out, err = run("primitives")
    assert code == 1 and "its steps or seconds" in err and "-5" not in out


def test_a_comparison_writes_through_no_link(tmp_path: Path) -> None:
    """`DIR/seed-K` linked elsewhere: refused, nothing written there."""
    from core.study.compare.spec import seed_dir

    (tmp_path / "canary").mkdir()
    (tmp_path / "cmp").mkdir()
    os.symlink(tmp_path / "canary", tmp_path / "cmp" / "seed-0")
    with pytest.raises(PrimerError, match="seed-0 is a symbolic link"):
        seed_dir(tmp_path / "cmp", 0)
    assert list((tmp_path / "canary").iterdir()) == []


def test_a_stored_rate_past_one_is_refused_not_drawn(trained: Workspace, run_cli: Run, ws_path: Path) -> None:
    conn = sqlite3.connect(ws_path / DB_NAME)
    with conn:
        conn.execute("UPDATE discriminators SET metrics = json_set(metrics, '$.accuracy', 7.5)")
    conn.close()
    code, out, err = run_cli("discriminators")
    assert code == 1 and "7.5" not in out and "not a rate from 0 to 1" in err, (out, err)


def test_a_comparisons_file_too_long_is_refused_before_any_replay(
    run_cli: Run, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import core.store.comparisons as comparisons

    def never(*args: object) -> None:
        raise AssertionError("a segment was replayed")

    monkeypatch.setattr(comparisons, "MAX_IMPORTED", 3)
    monkeypatch.setattr(comparisons, "_replay", never)
    f = tmp_path / "c.jsonl"
    f.write_text("{}\n\n" * 4)
    code, _, err = run_cli("comparisons", "import", str(f))
    assert code == 2 and "more than 3 comparisons in one file" in err, err


def test_a_librarys_warning_reaches_the_terminal_as_one_line_without_escapes(
    capsys: pytest.CaptureFixture[str],
) -> None:
    from core.cli import _said_warning

    _said_warning(
        UserWarning("\x1b[33mWARN: The obs is\nnot within the space.\x1b[0m \x1b]0;t\x07"), UserWarning
    )
    err = capsys.readouterr().err
    assert err == "primer: warning: WARN: The obs is not within the space. \\x1b]0;t\\x07\n", err


def test_a_jobs_error_quoting_a_files_text_reaches_the_terminal_written_out(
    capsys: pytest.CaptureFixture[str],
) -> None:
    import argparse

    from core.cli.train_cmds import finish
    from core.jobs.record import Job

    job = Job(
        id=1,
        kind="ppo",
        name="j",
        state="failed",
        config={},
        pid=None,
        step=0,
        total=1,
        metrics={},
        result={},
        error="cannot read array \x1b]0;OWNED\x07\x1b[2J.npy\nmore",
        created_at=0.0,
        started_at=None,
        finished_at=None,
    )
    assert finish(job, argparse.Namespace(json=False)) == 1
    err = capsys.readouterr().err
    assert "\x1b" not in err and "\\x1b]0;OWNED\\x07" in err and "more" not in err, err


@pytest.mark.parametrize("settings", [{"size": 20000}, {"width": 5, "height": 10**6}])
def test_a_stored_minigrid_size_too_large_is_refused_before_the_grid_is_made(
    settings: dict, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A 20000x20000 grid took 5 s and gigabytes to make: the env is never made."""
    import core.envs.env as env_module

    def never(*args: object, **kwargs: object) -> None:
        raise AssertionError("the env was made")

    monkeypatch.setattr(env_module.gym, "make", never)
    with pytest.raises(PrimerError, match="more than the 1,315"):
        make_env("MiniGrid-DoorKey-5x5-v0" if "size" in settings else "MiniGrid-Empty-5x5-v0", settings)


def test_half_a_surrogate_pair_in_an_imported_line_is_named_by_file_and_line(
    run_cli: Run, tmp_path: Path
) -> None:
    f = tmp_path / "l.jsonl"
    f.write_text('{"goal": "\\ud800", "episode": 1, "step": 0, "positive": true}\n')
    code, _, err = run_cli("labels", "import", str(f))
    assert code == 2 and f"{f}:1:" in err and "surrogate" in err, err
    pair = tmp_path / "p.jsonl"  # a whole pair is one character, read as such
    pair.write_text('{"goal": "\\ud83d\\ude00", "episode": 1, "step": 0, "positive": true}\n')
    code, _, err = run_cli("labels", "import", str(pair))
    assert code == 2 and "no character" not in err and "no goal" in err, err


def test_an_array_header_too_large_is_said_as_such_not_as_a_pickle(run_cli: Run, tmp_path: Path) -> None:
    import struct
    import zipfile

    header = "{'descr': '<f4', 'fortran_order': False, 'shape': (1,), }"
    header = header + " " * (1_000_000 - len(header)) + "\n"
    f = tmp_path / "big-header.npz"
    with zipfile.ZipFile(f, "w") as z:
        z.writestr(
            "observations.npy",
            b"\x93NUMPY\x02\x00" + struct.pack("<I", len(header)) + header.encode() + bytes(4),
        )
    code, _, err = run_cli("import-episode", str(f))
    assert code == 2 and "larger than any plain array needs" in err and "unpickle" not in err, err


def test_an_episode_file_of_many_arrays_is_refused_before_they_are_read(
    run_cli: Run, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import zipfile

    ok = tmp_path / "ok.npz"
    assert run_cli("export-episode", "2", "--out", str(ok))[0] == 0
    many = tmp_path / "many.npz"
    with zipfile.ZipFile(ok) as src, zipfile.ZipFile(many, "w") as z:
        for name in src.namelist():
            z.writestr(name, src.read(name))
        buf = io.BytesIO()
        np.save(buf, np.zeros(1))
        for i in range(5000):
            z.writestr(f"x{i}.npy", buf.getvalue())
    import core.store.workspace as workspace

    def never(data: object) -> None:
        raise AssertionError("the arrays were looked at")

    monkeypatch.setattr(workspace, "_check_declared", never)  # the first look at any array
    code, _, err = run_cli("import-episode", str(many))
    assert code == 2 and "5,0" in err and "at most 32" in err, err


def test_effort_rows_primer_could_not_have_written_count_nowhere_and_are_named(
    run_cli: Run, ws_path: Path
) -> None:
    from core.store.effort import SECONDS, log_effort

    with Workspace.open(ws_path) as ws:
        log_effort(ws, SECONDS, 12.0, context="label")
    conn = sqlite3.connect(ws_path / DB_NAME)
    with conn:
        insert = (
            "INSERT INTO effort (kind, source, amount, context, created_at) VALUES (?, 'person', ?, ?, 1)"
        )
        conn.executemany(
            insert,
            [
                ("seconds", 1e999, "label"),
                ("seconds", -5.0, "label"),
                ("\x1b[31mk", 3.0, "label"),
                ("seconds", 3.0, "\x1b[2J"),
            ],
        )
    conn.close()
    code, out, err = run_cli("effort")
    assert code == 1 and "seconds (label): 12" in out and "inf" not in out and "\x1b" not in out + err
    assert "4 effort rows not as Primer writes them" in err and "id 2, 3, 4, 5" in err
    code, out, _ = run_cli("effort", "--json")
    assert code == 1 and json.loads(out)["seconds"] == {"label": 12.0}
    code, out, _ = run_cli("doctor")
    assert code == 1 and "4 effort rows not as Primer writes them" in out


@pytest.mark.parametrize("member", ["a.npy", "notes.txt"])
def test_an_npz_member_that_is_no_array_is_said_as_such(tmp_path: Path, member: str) -> None:
    import zipfile

    from core.store.workspace import read_npz

    path = tmp_path / "x.npz"
    with zipfile.ZipFile(path, "w") as z:
        z.writestr(member, "hi")
    with pytest.raises(PrimerError, match="is not an array"):
        read_npz(path)


def test_an_exported_segment_from_an_episodes_start_imports_in_a_continuous_env() -> None:
    """A demonstration's first decision starts at step 0: its prefix is an empty list, which
    numpy reads as shape (0,), and a continuous env's import refused Primer's own export."""
    from gymnasium import spaces

    from core.store.comparisons import _actions

    box = spaces.Box(-2.0, 2.0, shape=(1,), dtype=np.float32)
    assert _actions([], "prefix", box).shape == (0, 1)
    assert _actions([[0.5], [-1.0]], "prefix", box).shape == (2, 1)
    for bad in ([0.5], [[0.5, 1.0]], [[float("nan")]], [[]]):
        with pytest.raises(PrimerError, match="must be a list of finite actions"):
            _actions(bad, "prefix", box)


def test_flags_that_would_be_dropped_doubled_or_misnamed_are_refused(
    run_cli: Run, ws_path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Each in one line, exit 2, naming the flag's own range or why; nothing started."""
    from core.cli import main

    empty = tmp_path / "empty"
    empty.mkdir()
    link = tmp_path / "link"
    link.symlink_to(empty, target_is_directory=True)
    for folder, methods, said in (
        (ws_path, "bc", "is a workspace"),
        (link, "bc", "symbolic link"),
        (tmp_path / "c", "bc,bc", "twice"),
    ):
        code = main(["compare", "lunarlander", "-w", str(folder), "--seeds", "0", "--methods", methods])
        assert_refused((code, *capsys.readouterr()), said)
    assert not any(empty.iterdir()) and not (tmp_path / "c").exists() and not (ws_path / "seed-0").exists()
    for args, said in (
        (("train-reward", "r", "--comparisons", ""), "takes sources among"),
        (("train-reward", "r", "--comparisons", "demo,demo"), "each source once"),
        (("train-reward", "r", "--members", "-1"), "from 1 to 32"),
        (("train-primitive", "t", "--reward", "r", "--steps", "64", "--rounds", "-1"), "from 1 to 1,000"),
        (
            ("train-primitive", "t", "--reward", "r", "--steps", "64", "--judge-pairs", "-1"),
            "from 0 to 100,000",
        ),
    ):
        assert_refused(run_cli(*args), said)


def test_judged_pairs_with_one_round_are_refused(run_cli: Run, demo_ws_path: Path) -> None:
    from core.cli import main

    assert main(["train-reward", "r", "--from-demos", "-w", str(demo_ws_path)]) in (0, 2)
    for flag in ("--judge-pairs", "--rule-pairs"):
        code = main(
            [
                "train-primitive",
                "t",
                "--reward",
                "r",
                "--steps",
                "64",
                "--rounds",
                "1",
                flag,
                "5",
                "-w",
                str(demo_ws_path),
            ]
        )
        assert code == 2


def test_flags_that_do_not_apply_or_name_nothing_are_refused(run_cli: Run, ws_path: Path) -> None:
    """Each says what is wrong in one line; nothing is labelled or stored."""
    for args, said in (
        (("label-auto", "stable", "--count", "5", "--uniform", "--start", "3"), "--start is for suggested"),
        (
            ("label-auto", "stable", "--count", "5", "--random", "--per-round", "4"),
            "--per-round is for suggested",
        ),
        (("label-auto", "stable", "--count", "5", "--uniform", "--ignore", ""), "--ignore is for suggested"),
        (("label-auto", "stable", "--count", "5", "--per-round", "0"), "--per-round must be from 1"),
        (("label-auto", "stable", "--count", "5", "--episodes", "100:200"), "no episodes 100:200"),
        (("comparisons", "--source", ""), "--source takes sources among demo, judge, rule"),
        (("comparisons", "--source", "demo,demo"), "--source names each source once"),
        (("comparisons", "--demo", "99"), "no demonstration 99: `primer demos` lists them"),
    ):
        refused_unchanged(run_cli, ws_path, args, said)


def test_a_job_refused_for_a_linked_jobs_folder_leaves_no_job_behind(
    trained: Workspace, run_cli: Run, ws_path: Path, tmp_path: Path
) -> None:
    """Refused before its row is made: restoring the folder later starts nothing on its own."""
    outside = tmp_path / "outside-jobs"
    if (ws_path / "jobs").exists():
        (ws_path / "jobs").rename(outside)
    outside.mkdir(exist_ok=True)
    (ws_path / "jobs").symlink_to(outside, target_is_directory=True)
    for args in (
        ("train-discriminator", "stable"),
        ("train-primitive", "q", "--goal", "stable", "--steps", "2048", "--candidates", "1"),
    ):
        refused_unchanged(run_cli, ws_path, args, "symbolic link")
    (ws_path / "jobs").unlink()
    outside.rename(ws_path / "jobs")
    code, out, _ = run_cli("jobs", "--json")
    assert code == 0 and json.loads(out) == [], out


def test_files_of_blank_lines_are_refused_without_reading_them_to_the_end(
    run_cli: Run, ws_path: Path, tmp_path: Path
) -> None:
    """A 40 MiB file of newlines is refused once it has more blank lines than a person's edits
    leave, not read to its end (which would then say the file holds nothing)."""
    nothing = tmp_path / "blank.jsonl"
    with open(nothing, "wb") as fh:
        fh.write(b"\n" * (40 * 2**20))
    for args in (("labels", "import", str(nothing)), ("comparisons", "import", str(nothing))):
        refused_unchanged(run_cli, ws_path, args, "more than 100,000 blank lines")


@pytest.mark.parametrize("keep", [100, 40_000])
def test_a_truncated_database_is_refused_with_no_file_made_beside_it(
    run_cli: Run, ws_path: Path, keep: int
) -> None:
    db = ws_path / DB_NAME
    db.write_bytes(db.read_bytes()[:keep])
    before = hashlib.sha256(db.read_bytes()).hexdigest()
    for args in (("episodes",), ("goals",), ("jobs",), ("doctor",), ("record", "--episodes", "1")):
        code, _, err = run_cli(*args)
        assert code != 0 and "Traceback" not in err, (args, err)
        assert sorted(p.name for p in ws_path.iterdir() if p.name.startswith(DB_NAME)) == [DB_NAME], args
    assert hashlib.sha256(db.read_bytes()).hexdigest() == before


@pytest.mark.parametrize(
    "damage",
    [
        '{"num_timesteps": 5000}',
        '{"num_timesteps": -5}',
        '{"num_timesteps": 64, "env_steps": 1e400}',
        "[1,",
        "weights",
        "no policy",
        "linked state",
        "linked folder",
        "a file",
        "another run's",
        "a forged count",
        "more steps than its updates",
        "its settings edited",
    ],
)
def test_a_checkpoint_a_resume_cannot_go_on_from_is_refused_and_doctor_names_it(
    trained: Workspace, run_cli: Run, ws_path: Path, tmp_path: Path, damage: str
) -> None:
    """`job resume` reads the stopped job's checkpoints before it queues anything, bounded by
    that job's own steps, and `doctor` reads them the same way and says so (exit 2, job kept)."""
    from stable_baselines3 import PPO

    from core.envs.env import make_env
    from core.jobs import create_job, get_job, update_job
    from core.jobs.kinds.goal_primitive import GoalPrimitiveSpec
    from core.jobs.kinds.training import save_checkpoint
    from core.learn.policy_store import CONFIG
    from core.learn.ppo import PPOConfig, ppo_kwargs

    cfg = PPOConfig(n_envs=1, n_steps=64, batch_size=64)
    spec = GoalPrimitiveSpec(primitive="x", goal="stable", disc_version=1, steps=2048, ppo=cfg)
    job = create_job(trained, "ppo", "x", spec.to_json(), spec.total())
    update_job(trained, job.id, state="failed")
    ckpt = ws_path / "jobs" / str(job.id) / "checkpoint"
    ckpt.mkdir(parents=True)
    seed = cfg.seed + 1 if damage == "another run's" else cfg.seed  # the seed of another candidate
    model = PPO("MlpPolicy", make_env("LunarLander-v3"), **ppo_kwargs(replace(cfg, seed=seed)))
    save_checkpoint(model, ckpt, 0)
    if damage == "another run's":
        code, out, _ = run_cli("doctor")
        assert code == 1 and "not this run's: it was trained with seed 1, the run has 0" in out, out
        refused_unchanged(run_cli, ws_path, ("job", "resume", str(job.id)), "seed")
        return
    code, out, _ = run_cli("doctor")
    assert code == 0 and "no problems" in out, out  # a sound one passes
    outside = tmp_path / "outside"
    if damage == "weights":
        weights = next(ckpt.glob("policy-*.safetensors"))
        weights.write_bytes(weights.read_bytes()[:100])
    elif damage == "no policy":
        (ckpt / "policy.json").unlink()
        (ckpt / "state.json").write_text('{"num_timesteps": 64}')
    elif damage == "linked state":
        outside.write_text("not json")
        (ckpt / "state.json").unlink()
        (ckpt / "state.json").symlink_to(outside)
    elif damage == "linked folder":
        shutil.move(ckpt, outside)
        ckpt.symlink_to(outside)
    elif damage == "a file":
        shutil.rmtree(ckpt)
        ckpt.write_text("x")
    elif damage == "its settings edited":  # a resume would go on with them, the records not
        config = json.loads((ckpt / CONFIG).read_text())
        (ckpt / CONFIG).write_text(json.dumps({**config, "ppo": {**config["ppo"], "learning_rate": 0.9}}))
    elif damage == "more steps than its updates":  # ten rollouts counted, one epoch of each made
        config = json.loads((ckpt / CONFIG).read_text())
        (ckpt / CONFIG).write_text(json.dumps({**config, "num_timesteps": 640, "n_updates": 10}))
        (ckpt / "state.json").write_text('{"num_timesteps": 640}')
    elif damage == "a forged count":  # both counts say a finished run; no update was made
        config = json.loads((ckpt / CONFIG).read_text())
        (ckpt / CONFIG).write_text(json.dumps({**config, "num_timesteps": 2048}))
        (ckpt / "state.json").write_text('{"num_timesteps": 2048}')
    else:
        (ckpt / "state.json").write_text(damage)
    code, out, _ = run_cli("doctor")
    assert code == 1 and f"jobs/{job.id}/checkpoint" in out, out
    assert "linked" in damage or "job resume" in out, out  # a link is named as one, left alone
    refused_unchanged(run_cli, ws_path, ("job", "resume", str(job.id)), "checkpoint")
    assert get_job(trained, job.id).state == "failed"


def test_doctor_names_a_job_folder_no_row_names_and_repair_sets_it_aside(run_cli: Run, ws_path: Path) -> None:
    """A job's row removed outside Primer leaves its folder: doctor names it (it said "no
    problems"), and --repair moves it under orphans/, never deleting it."""
    folder = ws_path / "jobs" / "77"
    folder.mkdir(parents=True)
    (folder / "events.jsonl").write_text('{"step": 1, "total": 2}\n')
    for path in (folder / "events.jsonl", folder):
        os.utime(path, (0, 0))
    code, out, _ = run_cli("doctor")
    assert code == 1 and "jobs/77" in out and "a job's folder no row refers to" in out, out
    code, out, _ = run_cli("doctor", "--repair")
    assert "moved to" in out and not folder.exists(), out
    assert [p.read_text() for p in (ws_path / "orphans").rglob("events.jsonl")] == [
        '{"step": 1, "total": 2}\n'
    ]


def test_doctor_names_a_file_in_a_job_folders_place_and_an_empty_goal_folder_and_a_link_blocks_nothing(
    run_cli: Run, ws_path: Path, tmp_path: Path
) -> None:
    """A file where a job's folder would be, and a goal's models folder left empty, are named
    and set aside by --repair; a link planted beside them (no stored path goes through it) is
    named and left alone, and does not stop the repair of the others."""
    planted = [ws_path / "jobs" / "96", ws_path / "models" / "discriminators" / "zzz"]
    planted[0].parent.mkdir(parents=True, exist_ok=True)
    planted[0].write_text("x")
    planted[1].mkdir(parents=True)
    (tmp_path / "elsewhere").mkdir()
    (ws_path / "jobs" / "link").symlink_to(tmp_path / "elsewhere")
    for path in planted:
        os.utime(path, (0, 0))
    code, out, _ = run_cli("doctor")
    assert code == 1 and "jobs/96" in out and "a file where a job's folder belongs" in out, out
    assert "models/discriminators/zzz" in out and "an empty folder no row refers to" in out, out
    code, out, _ = run_cli("doctor", "--repair")
    assert "not removed" not in out and not any(p.exists() for p in planted), out
    assert (ws_path / "jobs" / "link").is_symlink() and "jobs/link" in out
