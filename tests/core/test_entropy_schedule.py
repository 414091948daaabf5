"""The entropy bonus falls from `ent_coef` to `ent_coef_final` over a run, update by update."""

from pathlib import Path
from typing import Any

import pytest
from stable_baselines3 import PPO

from core.common.errors import PrimerError
from core.jobs.kinds.training import PPOProgress
from core.learn.ppo import PPOConfig, ent_coef_at, make_vec_env, ppo_kwargs


def test_the_schedule_is_linear_and_stays_where_none_is_set() -> None:
    cfg = PPOConfig(ent_coef=0.01, ent_coef_final=0.0)
    assert [ent_coef_at(cfg, s, 100) for s in (0, 50, 100, 200)] == pytest.approx([0.01, 0.005, 0.0, 0.0])
    assert ent_coef_at(PPOConfig(ent_coef=0.02), 50, 100) == 0.02
    assert ent_coef_at(PPOConfig(ent_coef=0.01, ent_coef_final=-0.01), 75, 100) == pytest.approx(-0.005)
    with pytest.raises(PrimerError, match="ent_coef_final"):
        PPOConfig(ent_coef_final=-2.0)


class Work:
    """What PPOProgress needs of a job's work context."""

    def __init__(self, folder: Path) -> None:
        self.dir, self.cancel_requested, self.seen = folder, False, []

    def progress(self, step: int, **_: Any) -> None:
        self.seen.append(step)

    def saved(self) -> None:
        pass


def test_each_update_gets_the_bonus_of_its_place_in_the_run(tmp_path: Path) -> None:
    cfg = PPOConfig(n_envs=2, n_steps=64, batch_size=64, n_epochs=1, ent_coef=0.04, ent_coef_final=0.0)
    model = PPO("MlpPolicy", make_vec_env("LunarLander-v3", {}, cfg), **ppo_kwargs(cfg))
    used: list[float] = []
    train = model.train

    def spy() -> None:
        used.append(model.ent_coef)
        train()

    model.train = spy  # type: ignore[method-assign]
    total = 4 * 128
    model.learn(total, callback=PPOProgress(Work(tmp_path), entropy=(cfg, total)))  # type: ignore[arg-type]
    assert used == pytest.approx([0.03, 0.02, 0.01, 0.0])
