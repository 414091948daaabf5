"""A goal primitive's policy sharpened by a temperature after training: most likely actions kept,
sampled ones closer to them, stored in the policy's own weights."""

from collections.abc import Callable
from dataclasses import replace

import numpy as np
import pytest
import torch
from gymnasium import spaces
from stable_baselines3 import PPO

from core.common.errors import PrimerError
from core.jobs import wait_job
from core.learn.policy_store import load_ppo
from core.learn.primitive_config import GoalConfig
from core.learn.primitives import get_primitive, load_model
from core.learn.temperature import GOAL_TEMPERATURE, check_temperature, sharpen
from core.store.workspace import Workspace
from tests.core.ppo_helpers import TINY, ppo_spec, start

Run = Callable[..., tuple[int, str, str]]


class _Box:
    """A one-step env with the given action space (PPO is only built, never trained)."""

    def __init__(self, action_space: spaces.Space) -> None:  # type: ignore[type-arg]
        import gymnasium as gym

        class Env(gym.Env):  # type: ignore[type-arg]
            observation_space = spaces.Box(-1, 1, (3,), np.float32)

            def reset(self, *, seed=None, options=None):  # type: ignore[no-untyped-def]
                return np.zeros(3, np.float32), {}

            def step(self, action):  # type: ignore[no-untyped-def]
                return np.zeros(3, np.float32), 0.0, True, False, {}

        Env.action_space = action_space
        self.env = Env()


def _model(action_space: spaces.Space) -> PPO:  # type: ignore[type-arg]
    model = PPO("MlpPolicy", _Box(action_space).env, n_steps=8, batch_size=8, seed=0, device="cpu")
    with torch.no_grad():  # logits far from uniform, as after training
        for p in model.policy.action_net.parameters():
            p.mul_(20.0)
    return model


def _dist(model: PPO, obs: np.ndarray) -> torch.distributions.Distribution:
    with torch.no_grad():
        return model.policy.get_distribution(torch.as_tensor(obs)).distribution


def test_a_categorical_policy_keeps_its_most_likely_action_and_samples_closer_to_it() -> None:
    obs = np.random.default_rng(0).uniform(-1, 1, (64, 3)).astype(np.float32)
    model = _model(spaces.Discrete(4))
    before = _dist(model, obs).probs.numpy()
    after = _dist(sharpen(model, 0.5), obs).probs.numpy()
    assert (before.argmax(1) == after.argmax(1)).all()
    # p ** (1 / T), renormalised: T = 0.5 squares the probabilities.
    expect = before**2 / (before**2).sum(1, keepdims=True)
    assert np.allclose(after, expect, atol=1e-5)
    assert (after.max(1) >= before.max(1) - 1e-7).all()
    assert (after.max(1) > before.max(1) + 1e-3).any()


def test_a_gaussian_policy_keeps_its_mean_and_narrows_by_the_root_of_t() -> None:
    obs = np.zeros((2, 3), np.float32)
    model = _model(spaces.Box(-1, 1, (2,), np.float32))
    before = _dist(model, obs)
    after = _dist(sharpen(model, 0.25), obs)
    assert torch.allclose(before.mean, after.mean)
    assert torch.allclose(after.stddev, before.stddev * 0.5, rtol=1e-5)


def test_one_leaves_the_policy_as_it_is_and_out_of_range_is_refused() -> None:
    model = _model(spaces.Discrete(3))
    w = model.policy.action_net.weight.clone()
    assert sharpen(model, 1.0) is model and torch.equal(model.policy.action_net.weight, w)
    for bad in (0.0, 0.001, 1.5, float("nan"), float("inf"), True, "0.5", None):
        with pytest.raises(PrimerError, match=r"from 0\.01 to 1"):
            check_temperature("--temperature", bad)
    with pytest.raises(PrimerError, match="temperature"):
        GoalConfig(ppo=TINY, steps=1, goal="g", discriminator_version=1, temperature=2.0)


def test_the_job_stores_the_kept_policy_sharpened_and_its_checkpoint_as_ppo_left_it(
    trained: Workspace,
) -> None:
    spec = ppo_spec(trained, "sharp", 512)
    assert spec.temperature == GOAL_TEMPERATURE == 0.5
    job = wait_job(trained, start(trained, spec).id)
    assert job.state == "done", job.error
    info = get_primitive(trained, "sharp")
    assert isinstance(info.config, GoalConfig) and info.config.temperature == 0.5
    kept = load_model(trained, info).policy.action_net
    trained_as = load_ppo(trained.root / "jobs" / str(job.id) / "checkpoint").policy.action_net
    assert torch.allclose(kept.weight, trained_as.weight * 2) and torch.allclose(
        kept.bias, trained_as.bias * 2
    )

    plain = wait_job(trained, start(trained, replace(ppo_spec(trained, "plain", 512), temperature=1.0)).id)
    assert plain.state == "done", plain.error
    info = get_primitive(trained, "plain")
    assert isinstance(info.config, GoalConfig) and info.config.temperature == 1.0
    stored = load_model(trained, info).policy.action_net
    as_left = load_ppo(trained.root / "jobs" / str(plain.id) / "checkpoint").policy.action_net
    assert torch.equal(stored.weight, as_left.weight)


def test_the_cli_sets_the_temperature_for_a_goal_and_refuses_it_elsewhere(
    trained: Workspace, run_cli: Run
) -> None:
    code, _, err = run_cli(
        "train-primitive", "t", "--goal", "stable", "--steps", "64", "--temperature", "1.5"
    )
    assert code == 2 and "from 0.01 to 1" in err, err
    code, _, err = run_cli("train-primitive", "t", "--reward", "r", "--steps", "64", "--temperature", "0.5")
    assert code == 2 and "--temperature" in err and "--goal" in err, err
    code, _, err = run_cli(
        "train-primitive", "t", "--over", "a,b", "--goal", "stable", "--steps", "64", "--temperature", "0.5"
    )
    assert code == 2 and "--temperature" in err, err


def test_a_job_stored_before_the_temperature_resumes_as_ppo_left_its_policy(trained: Workspace) -> None:
    from core.jobs.kinds.goal_primitive import GoalPrimitiveSpec

    raw = ppo_spec(trained, "old", 512).to_json()
    assert raw.pop("temperature") == GOAL_TEMPERATURE
    assert GoalPrimitiveSpec.from_json(raw).temperature == 1.0
    assert GoalPrimitiveSpec.from_json(raw | {"temperature": 0.25}).temperature == 0.25
