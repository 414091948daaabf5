"""The env of a policy over primitives: one action runs a primitive to its end."""

import numpy as np
import pytest

from core.common.errors import PrimerError
from core.learn.discriminator import load_discriminator
from core.learn.options_env import OptionsEnv, menu_runs
from core.store.option_ends import GoalEnd, option_end
from core.store.workspace import Workspace
from tests.core.test_options import _option_primitive


@pytest.fixture
def menu(trained: Workspace) -> Workspace:
    _option_primitive(trained, "reach", GoalEnd(0.5, 2, 40), seed=1)
    _option_primitive(trained, "fixed", None, seed=2)
    return trained


def test_each_action_runs_its_primitive_to_its_end(menu: Workspace) -> None:
    env = OptionsEnv(menu.env_id, menu.env_kwargs, menu_runs(menu, ["reach", "fixed"]), segment=7)
    obs, _ = env.reset(seed=3)
    assert env.action_space.n == 2 and env.observation_space.contains(obs)
    steps, ended = 0, False
    for a in [0, 1, 0, 1, 1, 0] * 10:
        obs, reward, term, trunc, info = env.step(a)
        steps += info["run_steps"]
        assert reward == info["env_return"]  # no learned reward: the env's own
        if term or trunc:
            ended = True
            break
        if a == 1:
            assert info["run_steps"] == 7 and info["at_goal"] is None
        else:  # it ran until its goal held or to its cap
            assert 1 <= info["run_steps"] <= 40 and info["at_goal"] is not None
            assert info["at_goal"] or info["run_steps"] == 40
    assert ended or steps > 0
    env.close()


def test_a_run_is_exact_given_the_seed_and_the_choices(menu: Workspace) -> None:
    def path(choices: list[int]) -> list[np.ndarray]:
        env = OptionsEnv(menu.env_id, menu.env_kwargs, menu_runs(menu, ["reach", "fixed"]), segment=5)
        out = [env.reset(seed=11)[0]]
        for a in choices:
            obs, _, term, trunc, _ = env.step(a)
            out.append(obs)
            if term or trunc:
                break
        env.close()
        return out

    a, b = path([0, 1, 1, 0]), path([0, 1, 1, 0])
    assert len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))


def test_a_learned_reward_pays_the_sum_of_a_runs_steps(menu: Workspace) -> None:
    disc = load_discriminator(menu, "stable", 1)
    likely = menu_runs(menu, ["fixed"], deterministic=True)  # the same actions however it is seeded
    env = OptionsEnv(menu.env_id, menu.env_kwargs, likely, segment=6, scorer=disc)
    env.reset(seed=2)
    _, reward, *_ = env.step(0)
    # The same six steps again, one a run, scored by hand: what each step led to.
    again = OptionsEnv(menu.env_id, menu.env_kwargs, likely, segment=1)
    seen = [again.reset(seed=2)[0]]
    for _ in range(6):
        seen.append(again.step(0)[0])
    assert reward == pytest.approx(float(disc.score(np.asarray(seen[1:])).sum()), rel=1e-5)
    env.close()
    again.close()


def test_ppo_trains_on_it_and_a_bad_menu_is_refused(menu: Workspace) -> None:
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    env = OptionsEnv(menu.env_id, menu.env_kwargs, menu_runs(menu, ["reach", "fixed"]), segment=5)
    check_env(env, skip_render_check=True)
    venv = DummyVecEnv(
        [lambda: OptionsEnv(menu.env_id, menu.env_kwargs, menu_runs(menu, ["reach", "fixed"]), 5)]
    )
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=32, n_epochs=1, device="cpu", seed=0)
    model.learn(64)
    assert model.num_timesteps >= 64
    with pytest.raises(PrimerError, match="twice"):
        menu_runs(menu, ["reach", "reach"])
    with pytest.raises(PrimerError, match="no primitive"):
        menu_runs(menu, ["nope"])
    assert option_end(GoalEnd(0.5, 2, 40), np.asarray([0.9, 0.9]))[1]
