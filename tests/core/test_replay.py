import numpy as np

from core.store.episodes import list_episodes, load_rollout
from core.store.replay import ReplayEnv, first_mismatch, restore
from core.store.workspace import Workspace


def test_replay_is_bit_exact_for_every_step(ws: Workspace) -> None:
    for info in list_episodes(ws):
        ro = load_rollout(ws, info.id)
        assert first_mismatch(ws.env_id, ws.env_kwargs, ro) is None
        # Jumping straight to each step (back and forth) gives the stored observation.
        r = ReplayEnv(ws.env_id, ws.env_kwargs)
        for step in [ro.length, 0, ro.length // 2, 1, ro.length // 3]:
            assert np.array_equal(r.goto(info.id, ro.seed, ro.actions, step), ro.observations[step])
        r.close()


def test_render_mode_replay_has_the_same_physics(ws: Workspace) -> None:
    ro = load_rollout(ws, 1)
    r = ReplayEnv(ws.env_id, ws.env_kwargs, render=True)
    for step in range(ro.length + 1):
        assert np.array_equal(r.goto(1, ro.seed, ro.actions, step), ro.observations[step])
        r.frame()
    r.close()


def test_jumped_frame_equals_played_frame(ws: Workspace) -> None:
    ro = load_rollout(ws, 3)
    target = ro.length - 5
    played = ReplayEnv(ws.env_id, ws.env_kwargs, render=True)
    for step in range(target + 1):
        played.goto(3, ro.seed, ro.actions, step)
        frame = played.frame()
    jumped = ReplayEnv(ws.env_id, ws.env_kwargs, render=True)
    jumped.goto(3, ro.seed, ro.actions, target)
    assert np.array_equal(jumped.frame(), frame)


def test_restore_gives_a_live_env_in_that_state(ws: Workspace) -> None:
    ro = load_rollout(ws, 2)
    k = ro.length // 2
    env, obs = restore(ws.env_id, ws.env_kwargs, ro.seed, ro.actions[:k])
    assert np.array_equal(obs, ro.observations[k])
    nxt, *_ = env.step(int(ro.actions[k]))
    assert np.array_equal(nxt, ro.observations[k + 1])
    env.close()


def test_first_mismatch_finds_the_tampered_step(ws: Workspace) -> None:
    ro = load_rollout(ws, 1)
    obs = ro.observations.copy()
    obs[7, 3] = np.nextafter(obs[7, 3], np.float32(10))
    bad = type(ro)(ro.env_id, ro.seed, ro.actions, obs, ro.rewards, ro.terminated, ro.truncated)
    assert first_mismatch(ws.env_id, ws.env_kwargs, bad) == 7
