"""Shared fixtures: small real LunarLander workspaces, copied from one template per session."""

import os
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest

from core.store.episodes import record
from core.store.goals import add_goal
from core.store.workspace import Workspace

ENV_ID = "LunarLander-v3"


LONGEST_FIRST = (
    # Makes the shared tiny case study (`finished_casestudy`) first, on one worker ...
    "tests/core/test_compare.py::test_every_method_writes_its_row_and_a_stopped_run_resumes",
    # ... while another runs its stopped and resumed twin, which asks for it only at its end.
    "tests/core/test_casestudy.py::test_every_phase_and_a_stopped_run_resumes_to_the_same_models",
    "tests/core/test_any_env.py::test_the_whole_loop_from_the_cli[MiniGrid",
    "tests/core/test_any_env.py::",
    "tests/core/test_preference_job.py::test_a_job_stopped_in_its_second_learner_resumes_there",
    "tests/core/test_jobs_and_primitives.py::test_train_eval_export_record_via_cli",
    "tests/tui/test_tmux.py::",
    "tests/core/test_zygote.py::test_jobs_after_the_first_are_forked_warm_and_train_the_same_models",
    "tests/core/test_selection.py::test_resume_skips_finished_candidates",
    "tests/core/test_reward_model.py::test_ppo_on_the_learned_reward",
    "tests/core/test_reward_model.py::test_without_absorbing_ends_the_same_reward_teaches_hovering",
    "tests/core/test_jobs_and_primitives.py::test_kill_9_marks_failed_and_resume_reaches_the_total",
    "tests/core/test_compare.py::test_a_failing_seed_names_itself_and_the_others_rows_are_kept",
)
"""The longest tests, started first so that under `pytest -n N --dist loadgroup` (`make test`)
the workers end together instead of one running a long test alone at the end."""


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    def rank(item: pytest.Item) -> int:
        return next((i for i, p in enumerate(LONGEST_FIRST) if item.nodeid.startswith(p)), len(LONGEST_FIRST))

    items.sort(key=rank)  # stable: the others keep their order


@pytest.fixture(scope="session", autouse=True)
def sb3_log_dir(tmp_path_factory: pytest.TempPathFactory) -> None:
    """A PPO run without a TensorBoard folder logs to a new SB3-* folder in /tmp; keep those here."""
    os.environ.setdefault("SB3_LOGDIR", str(tmp_path_factory.mktemp("sb3")))


@pytest.fixture(scope="session")
def template_ws(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("template") / "ws"
    with Workspace.create(root, ENV_ID) as ws:
        record(ws, 6, seed=100)
        add_goal(ws, "stable")
        add_goal(ws, "off", features="obs+action")
    return root


@pytest.fixture
def ws_path(template_ws: Path, tmp_path: Path) -> Path:
    """A fresh copy of a workspace with 6 random episodes and goals `stable`, `off`."""
    dest = tmp_path / "ws"
    shutil.copytree(template_ws, dest)
    return dest


@pytest.fixture
def ws(ws_path: Path) -> Workspace:
    w = Workspace.open(ws_path)
    yield w  # type: ignore[misc]
    w.close()


@pytest.fixture
def run_cli(ws_path: Path, capsys: pytest.CaptureFixture[str]) -> Callable[..., tuple[int, str, str]]:
    """Run `primer ARGS -w ws_path` in-process; returns (exit code, stdout, stderr)."""
    from core.cli import main

    def run(*args: str) -> tuple[int, str, str]:
        code = main([*args, "-w", str(ws_path)])
        out, err = capsys.readouterr()
        return code, out, err

    return run


MENU = ["p1", "p2", "p3", "p4"]


@pytest.fixture(scope="session")
def demo_template(template_ws: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The template plus four untrained (random-network) primitives, `p1`..`p4`: real
    stochastic discrete policies, instant to make, enough to demonstrate with."""
    from stable_baselines3 import PPO

    from core.envs.env import make_env
    from core.learn.ppo import PPOConfig
    from core.learn.primitive_config import GoalConfig
    from core.learn.primitives import register_primitive

    root = tmp_path_factory.mktemp("demo-template") / "ws"
    shutil.copytree(template_ws, root)
    with Workspace.open(root) as ws:
        for i, name in enumerate(MENU):
            model = PPO("MlpPolicy", make_env(ENV_ID), seed=i, device="cpu", n_steps=64, batch_size=64)
            made = GoalConfig(ppo=PPOConfig(seed=i), steps=0, goal="", discriminator_version=0)
            register_primitive(ws, model, name, "goal", None, None, None, made, steps=0, seconds=0.0)
    return root


@pytest.fixture
def demo_ws_path(demo_template: Path, tmp_path: Path) -> Path:
    dest = tmp_path / "demo-ws"
    shutil.copytree(demo_template, dest)
    return dest


@pytest.fixture
def demo_ws(demo_ws_path: Path) -> Workspace:
    w = Workspace.open(demo_ws_path)
    yield w  # type: ignore[misc]
    w.close()
