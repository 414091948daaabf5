from pathlib import Path

import pytest
from PIL import Image

from core.errors import PrimerError
from core.frames import FrameCache, FrameService, write_frame_png
from core.workspace import Workspace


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
