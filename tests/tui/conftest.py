import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from textual.pilot import Pilot
from textual.worker import WorkerState

from tui.app import PrimerApp
from tui.images import image_class


@pytest.fixture(scope="session")
def halfcell() -> type[Any]:
    return image_class("halfcell")


@pytest.fixture
def make_app(ws_path: Path, halfcell: type[Any]) -> Callable[..., PrimerApp]:
    def make(**kwargs: Any) -> PrimerApp:
        return PrimerApp(ws_path, halfcell, **kwargs)

    return make


async def settle(pilot: Pilot[Any]) -> None:
    """Wait until frame workers are done and their results are on screen."""
    for _ in range(500):
        await pilot.pause(0.01)
        if not any(w.state in (WorkerState.PENDING, WorkerState.RUNNING) for w in pilot.app.workers):
            break
    await pilot.pause()


async def until(pilot: Pilot[Any], check: Callable[[], bool], timeout: float = 30.0) -> bool:
    """Wait until `check()` holds (a poll, a timer or a worker updated the screen), at most
    `timeout` seconds: on a busy machine a fixed pause is too short."""
    deadline = time.monotonic() + timeout
    while not check() and time.monotonic() < deadline:
        await pilot.pause(0.05)
    return check()
