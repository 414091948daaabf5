import numpy as np
import pytest

from core.common.errors import PrimerError
from core.store.presets import available_presets, load_preset


def obs(**kw: float) -> np.ndarray:
    o = np.zeros(8, dtype=np.float32)
    names = ["x", "y", "vx", "vy", "angle", "w", "left_leg", "right_leg"]
    for k, v in kw.items():
        o[names.index(k)] = v
    return o


def test_lunarlander_presets_match_their_definitions() -> None:
    stable, left, right, off = (load_preset(f"lunarlander:{g}") for g in ("stable", "left", "right", "off"))
    rows = np.stack(
        [
            obs(),  # level, still: stable only
            obs(vx=-0.3),  # flying left
            obs(vx=0.3, vy=0.25),  # flying right, a bit fast vertically
            obs(angle=0.3),  # tilted: nothing
            obs(left_leg=1),  # touching down: nothing
            obs(vx=-0.7),  # too fast left
        ]
    )
    assert stable.holds(rows).tolist() == [True, False, False, False, False, False]
    assert left.holds(rows).tolist() == [False, True, False, False, False, False]
    assert right.holds(rows).tolist() == [False, False, True, False, False, False]
    assert off.features == "obs+action"
    assert off.holds(rows[:4], np.array([0, 1, 2, 0])).tolist() == [True, False, False, True]


def test_bad_preset_names() -> None:
    assert "lunarlander:stable" in available_presets()
    with pytest.raises(PrimerError, match="FILE:GOAL"):
        load_preset("stable")
    with pytest.raises(PrimerError, match="no preset 'lunarlander:hover'"):
        load_preset("lunarlander:hover")
    with pytest.raises(PrimerError, match="no preset file"):
        load_preset("mars:stable")
