"""The label screen's probabilities out of the app's process: the same numbers as in it, a
damaged discriminator refused in one line, a dead worker said, not waited on."""

import os
import signal

import numpy as np
import pytest

from core.common.errors import PrimerError
from core.feedback.autolabel import label_auto
from core.feedback.prob_worker import Probabilities, ProbabilityWorker
from core.learn.discriminator import DiscriminatorConfig, train_discriminator
from core.store.episodes import load_rollout
from core.store.goals import latest_discriminator
from core.store.workspace import Workspace


@pytest.fixture
def trained(ws: Workspace) -> Workspace:
    label_auto(ws, "stable", "lunarlander:stable", 60, seed=0)
    train_discriminator(ws, "stable", DiscriminatorConfig(max_epochs=20, patience=5))
    return ws


def test_the_worker_gives_this_processs_numbers_and_refuses_a_damaged_one(trained: Workspace) -> None:
    latest = latest_discriminator(trained, "stable")
    assert latest is not None and latest_discriminator(trained, "off") is None
    _, version = latest
    ro = load_rollout(trained, 2)
    worker = ProbabilityWorker(trained.root)
    try:
        here = Probabilities(trained).probs("stable", version, ro.observations, ro.actions)
        there = worker.probs("stable", version, ro.observations, ro.actions)
        assert len(there) == len(ro.observations) and np.array_equal(there, here)
        with pytest.raises(PrimerError, match="version 99"):
            worker.probs("stable", 99, ro.observations, ro.actions)
        weights = next(trained.root.glob("models/discriminators/stable/*/*.safetensors"))
        weights.write_bytes(weights.read_bytes()[:-7] + b"damaged")
        # The worker keeps the model it loaded: a new worker reads the damaged file.
        fresh = ProbabilityWorker(trained.root)
        with pytest.raises(PrimerError, match="checksum"):
            fresh.probs("stable", version, ro.observations, ro.actions)
        fresh.close()
        os.kill(worker.proc.pid, signal.SIGKILL)
        with pytest.raises((EOFError, RuntimeError, OSError)):
            worker.probs("stable", version, ro.observations, ro.actions)
    finally:
        worker.close()
    assert not worker.proc.is_alive()


def test_a_worker_ends_when_its_app_does(trained: Workspace) -> None:
    worker = ProbabilityWorker(trained.root)
    worker.conn.close()  # as when the app's process ends, however it ends
    worker.proc.join(timeout=10)
    assert not worker.proc.is_alive()
