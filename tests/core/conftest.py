"""Fixtures of the core tests."""

import pytest

from core.feedback.autolabel import label_auto
from core.learn.discriminator import DiscriminatorConfig, train_discriminator
from core.store.workspace import Workspace
from tests.core.casestudy_helpers import finished_casestudy  # noqa: F401  (a shared fixture)


@pytest.fixture
def trained(ws: Workspace) -> Workspace:
    """The test workspace with 150 `stable` labels and a discriminator."""
    label_auto(ws, "stable", "lunarlander:stable", 150, seed=0)
    train_discriminator(ws, "stable", DiscriminatorConfig(max_epochs=50, patience=10))
    return ws
