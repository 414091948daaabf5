"""The whole loop from the CLI on envs other than LunarLander, on tiny budgets: CartPole (discrete
actions, the generic kit), Pendulum (continuous actions) and MiniGrid's DoorKey (a dict
observation its kit flattens, success from the kit): record, label, discriminator, goal
primitive, scripted demonstrations with previews, reward model, reward primitive, evaluation,
cloning and export."""

import json
from pathlib import Path

import numpy as np
import pytest
from stable_baselines3 import PPO

from core.cli import main
from core.envs.env import make_env

TINY_PPO = ("--n-envs", "2", "--n-steps", "64")


def cli(ws: Path, capsys: pytest.CaptureFixture[str], *args: str) -> dict | list:
    code = main([*args, "-w", str(ws), "--json"])
    out, err = capsys.readouterr()
    assert code == 0, f"{args}: {err}"
    return json.loads(out)


@pytest.mark.parametrize(
    ("env_id", "goal", "plan", "menu"),
    [
        # The generic kit's discrete actions: LunarLander's tests go the same way; `make test-slow` runs it.
        pytest.param(
            "CartPole-v1", "upright", "cartpole:balance", "p1,p2,repeat:0,repeat:1", marks=pytest.mark.slow
        ),
        ("Pendulum-v1", "up", "pendulum:swing-up", "p1,p2"),  # no repeat: its actions are continuous
        ("MiniGrid-DoorKey-5x5-v0", "key", "minigrid-doorkey:reach", "p1,p2,repeat:2,repeat:3"),
    ],
)
def test_the_whole_loop_from_the_cli(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], env_id: str, goal: str, plan: str, menu: str
) -> None:
    ws = tmp_path / "ws"
    cli(ws, capsys, "init", "--env", env_id)
    cli(ws, capsys, "record", "--episodes", "8")
    added = cli(ws, capsys, "goal", "add", goal)
    assert isinstance(added, dict) and added["preset"] == f"{plan.split(':')[0]}:{goal}"  # the env's preset
    cli(ws, capsys, "label-auto", goal, "--count", "60", "--random")
    disc = cli(ws, capsys, "train-discriminator", goal)
    assert isinstance(disc, dict) and 0.0 <= disc["metrics"]["accuracy"] <= 1.0
    for name, seed in (("p1", "0"), ("p2", "1")):
        job = cli(
            ws,
            capsys,
            "train-primitive",
            name,
            "--goal",
            goal,
            "--steps",
            "256",
            "--seed",
            seed,
            "--candidates",
            "1",
            "--wait",
            *TINY_PPO,
        )
        assert isinstance(job, dict) and job["state"] == "done", job
    demo = cli(
        ws,
        capsys,
        "demo",
        "--scripted",
        plan,
        "--primitives",
        menu,
        "--episodes",
        "2",
        "--segment",
        "20",
        "--depth",
        "1",
    )
    items = len(menu.split(","))
    assert isinstance(demo, dict) and demo["comparisons"] == demo["choices"] * (items - 1) >= 10
    check = cli(ws, capsys, "demos", "--verify", str(demo["demos"][0]["id"]))
    assert check  # the stored previews replay exactly
    model = cli(ws, capsys, "train-reward", "task")
    assert isinstance(model, dict) and model["name"] == "task"
    job = cli(
        ws,
        capsys,
        "train-primitive",
        "t",
        "--reward",
        "task",
        "--steps",
        "256",
        "--rounds",
        "2",
        "--judge-pairs",
        "4",
        "--wait",
        *TINY_PPO,
    )
    assert isinstance(job, dict) and job["state"] == "done", job
    report = cli(ws, capsys, "eval", "t", "--episodes", "3")
    assert isinstance(report, dict) and report["episodes"] == 3 and "return" in report["sampled"]
    # CartPole and Pendulum do not say what a success is; MiniGrid's kit does (reaching the goal).
    assert ("success" in report) == env_id.startswith("MiniGrid")
    bc = cli(ws, capsys, "train-primitive", "bc", "--bc")
    assert isinstance(bc, dict)
    out = tmp_path / "t.zip"
    assert main(["export", "t", "--out", str(out), "-w", str(ws)]) == 0
    capsys.readouterr()
    env = make_env(env_id)
    action, _ = PPO.load(out, device="cpu").predict(env.reset(seed=0)[0], deterministic=True)
    assert env.action_space.contains(
        np.asarray(action, dtype=env.action_space.dtype).reshape(env.action_space.shape)
    )
