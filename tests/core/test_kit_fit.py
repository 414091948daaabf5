"""An env kit's settings for its goals' discriminators (`EnvKit.discriminator_fit`)."""

from typing import Any

import pytest

from core.common.errors import PrimerError
from core.envs import kits as envkits
from core.envs.kits import GenericKit
from core.envs.kits import registry as reg
from core.learn.discriminator import DiscriminatorConfig, discriminator_config


@pytest.fixture
def fresh_registry(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(reg, "_registered", [])
    monkeypatch.setattr(reg, "_loaded", None)


def test_minigrid_fits_its_goals_longer_and_other_envs_take_the_default() -> None:
    grid = discriminator_config("MiniGrid-DoorKey-8x8-v0", (1, 2))
    assert (grid.patience, grid.max_epochs, grid.normalize, grid.ignore) == (400, 4000, False, (1, 2))
    assert discriminator_config("LunarLander-v3") == DiscriminatorConfig()


class Fitting(GenericKit):
    name = "fitting"

    def __init__(self, answer: Any) -> None:
        self.answer = answer

    def handles(self, env_id: str) -> bool:
        return env_id.startswith("CartPole")

    def discriminator_fit(self) -> Any:
        return self.answer


@pytest.mark.parametrize(
    ("answer", "words"),
    [
        ({"patience": 0}, "patience must be an integer from 1"),
        ({"epochs": 5}, "unknown setting epochs"),
        ([("patience", 5)], "a dict of discriminator settings by name"),
        ({"hidden": "wide"}, "hidden"),
        ({"normalize": "no"}, "normalize"),
        ({"ignore": [0, 1]}, "ignore is each goal's own setting"),
    ],
)
def test_a_user_kits_fit_settings_out_of_range_are_one_line(
    fresh_registry: None, answer: Any, words: str
) -> None:
    envkits.register_kit(Fitting(answer))
    with pytest.raises(PrimerError, match=words) as caught:
        discriminator_config("CartPole-v1")
    assert "\n" not in str(caught.value)


def test_a_kit_written_before_fit_settings_takes_the_default(fresh_registry: None) -> None:
    parts = {a: getattr(GenericKit, a) for a in reg._REQUIRED}
    old = type("Old", (), {**parts, "name": "old", "handles": lambda self, env_id: env_id == "CartPole-v1"})
    envkits.register_kit(old())
    assert discriminator_config("CartPole-v1", (0,)) == DiscriminatorConfig(ignore=(0,))
    envkits.register_kit(Fitting({"patience": 7}))
    assert discriminator_config("CartPole-v1").patience == 7


def test_suggestions_score_frames_with_the_kits_fit_where_it_gives_one() -> None:
    from core.feedback.suggest import QUICK, quick_fit

    assert quick_fit("LunarLander-v3") == QUICK
    grid = quick_fit("MiniGrid-DoorKey-8x8-v0")
    assert (grid.patience, grid.max_epochs) == (400, 4000) and grid.members == QUICK.members


def test_a_fit_without_normalizing_stores_the_identity_and_scores_as_it_was_fitted() -> None:
    import numpy as np

    from core.learn.discriminator import ensemble_probs, fit_discriminator

    rng = np.random.default_rng(0)
    x = rng.random((60, 6)).astype(np.float32) * 0.01
    y = (np.arange(60) % 2).astype(np.float32)
    x[:, 2] = y * 0.5  # the one component the goal is about
    cfg = DiscriminatorConfig(normalize=False, max_epochs=300, patience=300)
    members, metrics, _ = fit_discriminator(x, y, cfg)
    assert all(float(m.norm.std.min()) == 1.0 and float(m.norm.mean.abs().max()) == 0.0 for m in members)
    assert metrics["accuracy"] == 1.0
    assert (ensemble_probs(members, x).mean(axis=0) > 0.5).tolist() == (y > 0.5).tolist()
