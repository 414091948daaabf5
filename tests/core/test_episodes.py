from pathlib import Path

import numpy as np
import pytest

from core.common.errors import PrimerError
from core.store.episode_import import import_episode
from core.store.episodes import (
    export_episode,
    list_episodes,
    load_rollout,
    record,
    rollout_arrays,
)
from core.store.workspace import Workspace, write_npz_atomic


def test_recorded_episodes_are_complete(ws: Workspace) -> None:
    infos = list_episodes(ws)
    assert [e.seed for e in infos] == list(range(100, 106))
    for e in infos:
        ro = load_rollout(ws, e.id)
        assert ro.observations.shape == (e.length + 1, 8)
        assert ro.actions.shape == (e.length,) and ro.actions.dtype == np.int64
        assert ro.rewards.sum() == pytest.approx(e.ret)
        assert e.terminated or e.truncated
        assert (e.source, e.policy) == ("record", "random")


def test_record_continues_seeds_and_is_deterministic(ws: Workspace, tmp_path: Path) -> None:
    more = record(ws, 2)
    assert [e.seed for e in more] == [106, 107]
    with Workspace.create(tmp_path / "other", ws.env_id) as other:
        again = record(other, 1, seed=106)
        a, b = load_rollout(ws, more[0].id), load_rollout(other, again[0].id)
        assert np.array_equal(a.actions, b.actions)
        assert np.array_equal(a.observations, b.observations)


def test_export_import_roundtrip(ws: Workspace, tmp_path: Path) -> None:
    out = tmp_path / "ep.npz"
    export_episode(ws, 2, out)
    with np.load(out, allow_pickle=False) as data:
        assert {"env_id", "seed", "actions", "observations", "rewards"} <= set(data.files)
        assert len(data["observations"]) == len(data["actions"]) + 1
    other = Workspace.create(tmp_path / "other", ws.env_id)
    try:
        info = import_episode(other, out)
        assert info.source == "import"
        assert np.array_equal(load_rollout(other, info.id).observations, load_rollout(ws, 2).observations)
        with pytest.raises(PrimerError, match=f"already stored as episode {info.id}; nothing was imported"):
            import_episode(other, out)
        assert len(list_episodes(other)) == 1
        assert sorted(p.name for p in (other.root / "episodes").iterdir()) == [
            Path(other.query("SELECT path FROM episodes")[0][0]).name
        ]
    finally:
        other.close()
    with pytest.raises(PrimerError, match="already stored as episode 2"):
        import_episode(ws, out)


def _tampered(ws: Workspace, tmp_path: Path, **changes: np.ndarray) -> Path:
    arrays = rollout_arrays(load_rollout(ws, 1))
    arrays.update(changes)
    for key in [k for k, v in changes.items() if v is None]:
        del arrays[key]
    path = tmp_path / "bad.npz"
    write_npz_atomic(path, arrays)
    return path


def test_import_rejects_bad_files_clearly(ws: Workspace, tmp_path: Path) -> None:
    ro = load_rollout(ws, 1)
    obs = ro.observations.copy()
    obs[5, 0] += 1e-3
    cases = {
        "does not match a replay": {"observations": obs},
        "observations for": {"observations": ro.observations[:-1]},
        "missing array 'seed'": {"seed": None},
        "but this workspace is for": {"env_id": np.asarray("CartPole-v1")},
        "rewards have shape": {"rewards": ro.rewards[:-1]},
        "does not have: 'labels'": {"labels": np.ones(3)},
    }
    before = len(list_episodes(ws))
    for message, change in cases.items():
        with pytest.raises(PrimerError, match=message):
            import_episode(ws, _tampered(ws, tmp_path, **change))  # type: ignore[arg-type]
    (tmp_path / "junk.npz").write_bytes(b"junk")
    with pytest.raises(PrimerError, match="cannot read"):
        import_episode(ws, tmp_path / "junk.npz")
    assert len(list_episodes(ws)) == before


def test_missing_episode_names_known_ids(ws: Workspace) -> None:
    with pytest.raises(PrimerError, match=r"no episode 99 .*ids 1\.\.6"):
        load_rollout(ws, 99)

    with ws.transaction() as db:
        db.execute("DELETE FROM episodes WHERE id IN (3, 4)")
    with pytest.raises(PrimerError, match="4 episodes, ids from 1 to 6 with some gone"):
        load_rollout(ws, 4)
