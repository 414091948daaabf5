"""A policy over primitives: trained as a job, then evaluated, recorded and previewed as one policy."""

import importlib.util
import json
import sqlite3
import subprocess
import sys
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from core.learn.discriminator import load_discriminator
from core.learn.evaluation import EvalConfig, run_episodes
from core.learn.options_env import OptionsEnv, menu_runs
from core.learn.over_policy import OverPolicy, load_any_policy
from core.learn.primitive_config import OverConfig
from core.learn.primitives import get_primitive
from core.store.option_ends import GoalEnd
from core.store.workspace import DB_NAME, Workspace
from tests.core.test_options import _option_primitive

Run = Callable[..., tuple[int, str, str]]
TINY = ("--steps", "128", "--n-envs", "2", "--n-steps", "32", "--segment", "6")


def test_a_policy_over_primitives_trains_and_acts_as_one_policy(trained: Workspace, run_cli: Run) -> None:
    _option_primitive(trained, "reach", GoalEnd(0.5, 2, 30), seed=1)
    _option_primitive(trained, "fixed", None, seed=2)
    code, out, err = run_cli(
        "train-primitive", "top", "--over", "reach,fixed", "--goal", "stable", *TINY, "--wait", "--json"
    )
    assert code == 0, err
    job = json.loads(out)
    assert job["state"] == "done" and job["result"]["primitive"] == "top"
    info = get_primitive(trained, "top")
    config = info.config_as(OverConfig)
    assert info.kind == "over" and config.menu == ("reach", "fixed") and config.segment == 6
    assert config.reward == "goal" and config.reward_name == "stable" and config.reward_version == 1
    # Its env steps are every step of every run: more than its decisions, each a run of 1-30.
    assert config.env_steps is not None and config.steps < config.env_steps <= 30 * job["step"]
    assert job["result"]["env_steps"] == config.env_steps
    # As one policy, its most likely actions are those of its env's runs, step for step.
    policy = load_any_policy(trained, "top", deterministic=True)
    assert isinstance(policy, OverPolicy)
    [episode] = run_episodes(trained, policy, EvalConfig(episodes=1, seed=1_000_003))
    env = OptionsEnv(trained.env_id, trained.env_kwargs, menu_runs(trained, ["reach", "fixed"], True), 6)
    obs, _ = env.reset(seed=1_000_003)
    flat, t, done, decisions = np.asarray(episode["obs"]), 0, False, 0
    while not done:
        choice = int(policy.top.act_batch(np.asarray(obs)[None])[0])
        obs, _, term, trunc, step = env.step(choice)
        t, done, decisions = t + step["run_steps"], term or trunc, decisions + 1
        assert np.array_equal(flat[t], obs)  # each run ends where the flat policy's does
    env.close()
    assert t == len(episode["actions"]) and decisions > 1
    # primer eval, record and a scripted demonstration take it as any primitive.
    code, out, err = run_cli("eval", "top", "--episodes", "2", "--json")
    assert code == 0 and json.loads(out)["hold_rate"]["preset"] == "lunarlander:stable", err
    code, out, err = run_cli("record", "--episodes", "1", "--policy", "top", "--json")
    assert code == 0 and json.loads(out)[0]["policy"] == "top", err
    code, _, err = run_cli(
        "demo", "--scripted", "lunarlander:land", "--primitives", "top,fixed", "--episodes", "1", "--json"
    )
    assert code == 0, err


def test_what_a_policy_over_primitives_does_not_take_is_refused(trained: Workspace, run_cli: Run) -> None:
    _option_primitive(trained, "reach", GoalEnd(0.5, 2, 30), seed=1)
    _option_primitive(trained, "fixed", None, seed=2)
    for args, said in (
        (("--over", "reach,reach", "--goal", "stable", *TINY), "different primitives"),
        (("--over", "reach,nope", "--goal", "stable", *TINY), "no primitive 'nope'"),
        (("--over", "reach", "--goal", "stable", *TINY, "--ends-at-goal"), "not for a policy over"),
        (("--over", "reach", "--goal", "stable", *TINY, "--rounds", "2"), "not for a policy over"),
        (("--goal", "stable", "--steps", "64", "--segment", "4"), "--segment is for a policy over"),
        (("--over", "reach", "--reward", "nope", *TINY), "reward model"),
    ):
        code, _, err = run_cli("train-primitive", "t2", *args)
        assert code == 2 and said in err and "Traceback" not in err, (args, err)
    code, _, err = run_cli(
        "train-primitive", "top", "--over", "reach,fixed", "--goal", "stable", *TINY, "--wait"
    )
    assert code == 0, err
    code, _, err = run_cli("train-primitive", "t3", "--over", "top,nope", "--goal", "stable", *TINY)
    assert code == 2 and "no primitive 'nope'" in err
    code, _, err = run_cli("export", "top", "--out", str(trained.root.parent / "top.npz"))
    assert code == 2 and "must end in .zip" in err
    # Its stored record changed underneath is refused where it is read, by eval and export alike.
    out = str(trained.root.parent / "top.zip")
    for change, said in (
        ("json_set(config, '$.segment', 0)", "its segment must be from 1 to 1,000"),
        ("json_set(config, '$.menu', json('[]'))", "but its menu has 0 primitives"),
    ):
        conn = sqlite3.connect(trained.root / DB_NAME)
        with conn:
            before = conn.execute("SELECT config FROM primitives WHERE name = 'top'").fetchone()[0]
            conn.execute(f"UPDATE primitives SET config = {change} WHERE name = 'top'")
        for args in (("eval", "top", "--episodes", "1"), ("export", "top", "--out", out)):
            code, _, err = run_cli(*args)
            assert code == 2 and said in err and "Traceback" not in err, (change, args, err)
        with conn:
            conn.execute("UPDATE primitives SET config = ? WHERE name = 'top'", (before,))
        conn.close()


def test_an_exported_policy_over_primitives_runs_without_primer_as_primer_runs_it(
    trained: Workspace, run_cli: Run, tmp_path: Path
) -> None:
    _option_primitive(trained, "reach", GoalEnd(0.5, 2, 30), seed=1)
    _option_primitive(trained, "fixed", None, seed=2)
    code, _, err = run_cli(
        "train-primitive", "top", "--over", "reach,fixed", "--goal", "stable", *TINY, "--wait"
    )
    assert code == 0, err
    out = tmp_path / "top.zip"
    code, said, err = run_cli("export", "top", "--out", str(out))
    assert code == 0 and "run_over.load(" in said and "PPO.load" not in said, (said, err)
    with zipfile.ZipFile(out) as bundle:
        names = set(bundle.namelist())
        manifest = json.loads(bundle.read("manifest.json"))
        runner = bundle.read("run_over.py")
    assert names == {"manifest.json", "top.zip", "menu/0.zip", "menu/1.zip", "ends/0.npz", "run_over.py"}
    assert [(m["name"], m["end"] is None) for m in manifest["menu"]] == [("reach", False), ("fixed", True)]
    assert manifest["segment"] == 6 and manifest["menu"][0]["end"]["hold"] == 2
    (tmp_path / "run_over.py").write_bytes(runner)
    # It imports nothing of Primer's: numpy and Stable-Baselines3 run it.
    check = (
        "import sys, run_over; p = run_over.load('top.zip'); p.reset(); p.act([0.0] * 8);"
        " print(sorted(m for m in sys.modules if m == 'core' or m.startswith(('core.', 'tui'))))"
    )
    done = subprocess.run(
        [sys.executable, "-c", check], cwd=tmp_path, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0 and done.stdout.strip() == "[]", done.stderr[-2000:]
    # Its most likely actions are Primer's, step for step, runs ending where Primer's end.
    spec = importlib.util.spec_from_file_location("run_over", tmp_path / "run_over.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    exported = module.load(out)
    ours = load_any_policy(trained, "top", deterministic=True)
    for seed in (1_000_003, 1_000_004):
        [episode] = run_episodes(trained, ours, EvalConfig(episodes=1, seed=seed))
        exported.reset()
        acts = [exported.act(o) for o in np.asarray(episode["obs"])[:-1]]
        assert acts == [int(a) for a in episode["actions"]]
    # Its goal's probability is the discriminator's, state for state.
    disc = load_discriminator(trained, "stable")
    states = np.asarray(episode["obs"])
    theirs = [exported.menu[0][2](o, None) for o in states]
    assert np.allclose(theirs, disc.prob(states), atol=1e-5) and max(theirs) > 0


def test_policies_over_primitives_compose_level_by_level(
    trained: Workspace, run_cli: Run, tmp_path: Path
) -> None:
    from core.learn.options_env import MenuRun
    from core.learn.over_policy import MAX_LEVEL, level_of

    _option_primitive(trained, "reach", GoalEnd(0.5, 2, 30), seed=1)
    _option_primitive(trained, "fixed", None, seed=2)
    menus = {"one": "reach,fixed", "two": "one,fixed", "three": "two,reach"}
    for name, menu in menus.items():
        code, _, err = run_cli("train-primitive", name, "--over", menu, "--goal", "stable", *TINY, "--wait")
        assert code == 0, (name, err)
    assert [level_of(trained, n) for n in ("fixed", "one", "two", "three")] == [0, 1, 2, 3] and MAX_LEVEL == 3
    code, _, err = run_cli("train-primitive", "four", "--over", "three,fixed", "--goal", "stable", *TINY)
    assert code == 2 and "3 levels deep" in err and "Traceback" not in err
    # Level 2 acts as its env of runs does, each run of `one` a fixed segment of its own choices.
    two = load_any_policy(trained, "two", deterministic=True)
    assert isinstance(two, OverPolicy)
    runs = [
        MenuRun("one", load_any_policy(trained, "one", deterministic=True)),
        *menu_runs(trained, ["fixed"], True),
    ]
    [episode] = run_episodes(trained, two, EvalConfig(episodes=1, seed=1_000_005))
    env = OptionsEnv(trained.env_id, trained.env_kwargs, runs, 6)
    obs, _ = env.reset(seed=1_000_005)
    flat, t, done = np.asarray(episode["obs"]), 0, False
    while not done:
        choice = int(two.top.act_batch(np.asarray(obs)[None])[0])
        obs, _, term, trunc, step = env.step(choice)
        t, done = t + step["run_steps"], term or trunc
        assert np.array_equal(flat[t], obs)
    env.close()
    assert t == len(episode["actions"])
    # eval, a demonstration's menu and export take the top level as any primitive.
    code, out, err = run_cli("eval", "three", "--episodes", "1", "--json")
    assert code == 0 and json.loads(out)["hold_rate"]["preset"] == "lunarlander:stable", err
    code, _, err = run_cli(
        "demo",
        "--scripted",
        "lunarlander:land",
        "--primitives",
        "three,one,fixed",
        "--episodes",
        "1",
        "--json",
    )
    assert code == 0, err
    out_zip = tmp_path / "three.zip"
    code, _, err = run_cli("export", "three", "--out", str(out_zip))
    assert code == 0, err
    with zipfile.ZipFile(out_zip) as bundle:
        manifest = json.loads(bundle.read("manifest.json"))
        (tmp_path / "run_over.py").write_bytes(bundle.read("run_over.py"))
    assert manifest["version"] == 2 and [(m["name"], m["kind"]) for m in manifest["menu"]] == [
        ("two", "over"),
        ("reach", "primitive"),
    ]
    spec = importlib.util.spec_from_file_location("run_over_nested", tmp_path / "run_over.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    exported = module.load(out_zip)
    ours = load_any_policy(trained, "three", deterministic=True)
    for seed in (1_000_006, 1_000_007):
        [episode] = run_episodes(trained, ours, EvalConfig(episodes=1, seed=seed))
        exported.reset()
        acts = [exported.act(o) for o in np.asarray(episode["obs"])[:-1]]
        assert acts == [int(a) for a in episode["actions"]]
    # A stored menu edited to name its own top level is refused where it is read, not recursed.
    conn = sqlite3.connect(trained.root / DB_NAME)
    with conn:
        cycle = """json_set(config, '$.menu', json('["three", "fixed"]'))"""
        conn.execute(f"UPDATE primitives SET config = {cycle} WHERE name = 'one'")
    conn.close()
    for args in (
        ("eval", "three", "--episodes", "1"),
        ("export", "three", "--out", str(tmp_path / "again.zip"), "--force"),
        ("train-primitive", "five", "--over", "one", "--goal", "stable", *TINY),
    ):
        code, _, err = run_cli(*args)
        assert code == 2 and "levels deep" in err and "Traceback" not in err, (args, err)


def test_a_checkpoints_env_steps_are_read_back_checked(tmp_path: Path) -> None:
    from core.common.errors import PrimerError
    from core.jobs.kinds.training import checkpoint_env_steps

    state = tmp_path / "state.json"
    assert checkpoint_env_steps(tmp_path, 0) == 0  # no checkpoint yet
    state.write_text(json.dumps({"num_timesteps": 256}))
    assert checkpoint_env_steps(tmp_path, 256) == 256  # written before they were counted: one a step
    state.write_text(json.dumps({"num_timesteps": 256, "env_steps": 4100}))
    assert checkpoint_env_steps(tmp_path, 256) == 4100
    for bad in (-1, 1.5, "many", 2**70):
        state.write_text(json.dumps({"num_timesteps": 256, "env_steps": bad}))
        with pytest.raises(PrimerError, match="env_steps must be a whole number"):
            checkpoint_env_steps(tmp_path, 256)
