from pathlib import Path

import pytest
from PIL import Image

from core.common.errors import PrimerError
from core.store.frames import FrameCache, FrameService, write_frame_png
from core.store.workspace import Workspace


def test_frames_are_cached_and_sized(ws: Workspace) -> None:
    svc = FrameService(ws)
    full = svc.frame(1, 10)
    assert full.size == (600, 400)
    small = svc.frame(1, 10, (120, 80))
    assert small.size == (120, 80)
    assert svc.cached(1, 10, (120, 80)) is small
    assert svc.prefetch(1, range(0, 20), (120, 80)) == 19
    assert svc.prefetch(1, range(0, 20), (120, 80)) == 0
    svc.close()


def test_out_of_range_step_is_a_clear_error(ws: Workspace) -> None:
    svc = FrameService(ws)
    with pytest.raises(PrimerError, match=r"steps 0\.\."):
        svc.frame(1, 10_000)
    svc.close()


def test_cache_is_bounded_in_bytes() -> None:
    cache = FrameCache(capacity_bytes=3 * 10 * 10 * 3)
    for i in range(10):
        cache.put((1, i, (10, 10)), Image.new("RGB", (10, 10)))
    assert cache.nbytes <= cache.capacity_bytes
    assert (1, 9, (10, 10)) in cache and (1, 0, (10, 10)) not in cache


def test_png_is_written(ws: Workspace, tmp_path: Path) -> None:
    out = write_frame_png(ws, 2, 5, tmp_path / "f.png", width=300)
    img = Image.open(out)
    assert img.format == "PNG" and img.size == (300, 200)


def test_lunar_thumbnails_zoom_in_on_the_lander(ws: Workspace) -> None:
    """A filmstrip thumbnail shows the part of the frame around the lander, not the whole sky."""
    import numpy as np

    from core.store.frames import THUMB_ZOOM, FrameService, fit

    lander = np.array([128, 102, 230])  # the lander body's colour in the env's renderer
    frames = FrameService(ws)
    try:
        for step in (0, 30):
            thumb = np.asarray(frames.frame(1, step, (120, 80)))
            whole = np.asarray(fit(frames.frame(1, step), (120, 80)))
            near = lambda a: int((np.abs(a.astype(int) - lander).sum(axis=2) < 60).sum())  # noqa: E731
            assert thumb.shape == whole.shape
            assert near(thumb) >= THUMB_ZOOM * near(whole) > 0, (step, near(thumb), near(whole))
    finally:
        frames.close()
