"""A person's judged pairs: cut from a primitive's own episodes, pictured by exact replay,
stored as `judge` comparisons with their seconds, and undone without leftovers."""

from pathlib import Path

import numpy as np
import pytest

from core.common.errors import PrimerError
from core.feedback.judging import judging_pairs, next_draw, segment_frames, store_judgement, undo_judgement
from core.store.comparisons import list_comparisons, load_segment
from core.store.workspace import Workspace


def test_pairs_are_cut_from_the_primitives_episodes(demo_ws_path: Path) -> None:
    with Workspace.open(demo_ws_path) as ws:
        pairs = judging_pairs(ws, "p1", pairs=6, draw=0, length=20)
        assert len(pairs) == 6
        for a, b in pairs:
            assert a.seed != b.seed and 1 <= len(a.actions) <= 20 and a.label == "learner"
        assert [(a.seed, len(a.prefix)) for a, _ in pairs] == [
            (a.seed, len(a.prefix)) for a, _ in judging_pairs(ws, "p1", pairs=6, draw=0)
        ]  # the same draw gives the same pairs
        again = judging_pairs(ws, "p1", pairs=6, draw=1)
        assert {a.seed for a, _ in again}.isdisjoint({a.seed for a, _ in pairs})  # new episodes
        with pytest.raises(PrimerError, match="no primitive"):
            judging_pairs(ws, "nope")


def test_frames_replay_the_segment_exactly(demo_ws_path: Path) -> None:
    with Workspace.open(demo_ws_path) as ws:
        seg = judging_pairs(ws, "p1", pairs=1, draw=0)[0][0]
        frames = segment_frames(ws, seg, 120)
        assert len(frames) == len(seg.actions) + 1 and frames[0].shape == (80, 120, 3)
        assert not np.array_equal(frames[0], frames[-1])


def test_a_judgement_is_stored_with_its_seconds_and_undone(demo_ws_path: Path) -> None:
    with Workspace.open(demo_ws_path) as ws:
        a, b = judging_pairs(ws, "p1", pairs=1, draw=0)[0]
        j = store_judgement(ws, b, a, 3.25)
        [c] = list_comparisons(ws, ("judge",))
        assert (c.id, c.who, c.seconds) == (j.comparison, "person", 3.25)
        assert np.array_equal(load_segment(ws, c.better).actions, b.actions)
        path = ws.query("SELECT path FROM segments WHERE id = ?", (c.better,))[0]["path"]
        undo_judgement(ws, j)
        assert list_comparisons(ws, ("judge",)) == [] and not ws.path(path).exists()
        assert ws.query("SELECT COUNT(*) AS n FROM segments")[0]["n"] == 0
        with pytest.raises(PrimerError, match="is gone"):
            undo_judgement(ws, j)


def test_answered_draws_are_not_offered_again(demo_ws_path: Path) -> None:
    with Workspace.open(demo_ws_path) as ws:
        assert next_draw(ws) == 0
        first = judging_pairs(ws, "p1", pairs=2, draw=0)
        store_judgement(ws, *first[0], seconds=1.0)
        assert next_draw(ws) == 1
        again = judging_pairs(ws, "p1", pairs=2, draw=next_draw(ws))
        seen = {s.seed for pair in first for s in pair}
        assert not seen & {s.seed for pair in again for s in pair}


def test_a_lander_above_the_sky_is_out_of_view() -> None:
    from core.envs.kits import kit_for

    kit = kit_for("LunarLander-v3")
    level = np.zeros(8, dtype=np.float32)
    assert kit.in_view(level)
    high = level.copy()
    high[1] = 2.5  # above the top of the frame
    assert not kit.in_view(high)
    assert kit_for("CartPole-v1").in_view(level[:4])
