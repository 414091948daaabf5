"""Exact env state restore by replaying actions from the reset seed.

`copy.deepcopy` of a Box2D env returns a broken env, so an env state is
`(env_id, seed, action prefix)`: reset with the seed and step the actions.
Box2D is deterministic, so this is exact, and without a render mode it runs at
tens of thousands of steps per second.
"""

from typing import Any

import numpy as np

from core.envs.env import make_env
from core.store.episodes import Rollout, kit_changed


def age_decorations(env: Any) -> None:
    """Do the state-changing part of a render without drawing (the env kit knows what that
    is), so a replay that renders only its last step looks exactly like playback."""
    from core.envs.kits import kit_for

    spec = getattr(env, "spec", None)
    kit_for(spec.id if spec is not None else "").skip_render(env)


class ReplayEnv:
    """One env that can be put at any step of any episode of one env id.

    It remembers where it is, so moving forward by a few steps costs only those
    steps; moving back, or to another episode, resets and replays.
    """

    def __init__(self, env_id: str, env_kwargs: dict[str, Any], render: bool = False) -> None:
        self.env = make_env(env_id, env_kwargs, render=render)
        self.render = render
        self._key: object = None
        self._step = -1
        self.obs: np.ndarray | None = None
        self.steps_replayed = 0

    def goto(self, key: object, seed: int, actions: np.ndarray, step: int) -> np.ndarray:
        """Put the env at `step` (after `actions[:step]`) of the episode called `key`."""
        if not 0 <= step <= len(actions):
            raise IndexError(f"step {step} outside 0..{len(actions)}")
        if self._step < 0 or key != self._key or step < self._step:
            self.obs, _ = self.env.reset(seed=int(seed))
            self._key, self._step = key, 0
            self._rendered_at = -1
        while self._step < step:
            if self.render and self._rendered_at != self._step:
                age_decorations(self.env)
            self.obs, *_ = self.env.step(env_action(actions[self._step]))
            self._step += 1
            self.steps_replayed += 1
        assert self.obs is not None
        return self.obs

    def frame(self) -> np.ndarray:
        """The picture at the current step (needs `render=True`)."""
        # Rendering ages decorations, so a second render at one step would differ.
        if self._rendered_at != self._step or self._last_frame is None:
            self._last_frame = np.asarray(self.env.render())
            self._rendered_at = self._step
        return self._last_frame

    _rendered_at = -1
    _last_frame: np.ndarray | None = None

    def close(self) -> None:
        self.env.close()


def env_action(a: np.ndarray) -> Any:
    """A stored action as the env takes it: a plain int for discrete actions."""
    return int(a) if a.ndim == 0 and a.dtype.kind in "iu" else a


def restore(
    env_id: str, env_kwargs: dict[str, Any], seed: int, actions: np.ndarray
) -> tuple[Any, np.ndarray]:
    """A fresh env in the exact state after `actions` from `reset(seed)`."""
    r = ReplayEnv(env_id, env_kwargs)
    obs = r.goto(None, seed, actions, len(actions))
    return r.env, obs


def replay_rollout(env_id: str, env_kwargs: dict[str, Any], seed: int, actions: np.ndarray) -> Rollout:
    """The whole episode that `actions` make from `reset(seed)`: observations, rewards, end. One
    whose actions stop before the env ends it is `truncated`, as a step cap marks an episode (and
    as `replay_difference` expects it: stored unmarked, `primer doctor` would call it damaged)."""
    env = make_env(env_id, env_kwargs)
    try:
        obs, _ = env.reset(seed=int(seed))
        observations, rewards = [np.asarray(obs, dtype=np.float32)], []
        term = trunc = False
        for a in actions:
            obs, r, term, trunc, _ = env.step(env_action(a))
            observations.append(np.asarray(obs, dtype=np.float32))
            rewards.append(float(r))
    finally:
        env.close()
    return Rollout(
        env_id=env_id,
        seed=int(seed),
        actions=np.asarray(actions),
        observations=np.asarray(observations),
        rewards=np.asarray(rewards, dtype=np.float64),
        terminated=bool(term),
        truncated=bool(trunc) or not term,
    )


def first_mismatch(env_id: str, env_kwargs: dict[str, Any], ro: Rollout) -> int | None:
    """The first step whose replayed observation differs bit for bit, or None."""
    env = make_env(env_id, env_kwargs)
    try:
        obs, _ = env.reset(seed=int(ro.seed))
        if not np.array_equal(np.asarray(obs, dtype=np.float32), ro.observations[0]):
            return 0
        for t, a in enumerate(ro.actions):
            obs, *_ = env.step(env_action(a))
            if not np.array_equal(np.asarray(obs, dtype=np.float32), ro.observations[t + 1]):
                return t + 1
        return None
    finally:
        env.close()


def replay_difference(env_id: str, env_kwargs: dict[str, Any], ro: Rollout) -> str | None:
    """How `ro` differs from what its actions make from `reset(seed)`, or None if it is
    exactly that episode: every observation and reward bit for bit, no action after the env
    ended, and its end as the env gives it (`truncated` alone, or no end at all, if it stops
    before the env does: a step cap marks an episode so)."""
    env = make_env(env_id, env_kwargs)
    try:
        obs, _ = env.reset(seed=int(ro.seed))
        changed = kit_changed("it", ro.observations.shape[1:], env_id, np.asarray(obs).shape)
        if changed is not None:
            return str(changed)
        if not np.array_equal(np.asarray(obs, dtype=np.float32), ro.observations[0]):
            return "observation 0 (the start state) does not match a reset from its seed"
        term = trunc = False
        for t, a in enumerate(ro.actions):
            if term or trunc:
                left = len(ro.actions) - t
                return f"the env ended after step {t}, but {left} more action(s) follow"
            obs, r, term, trunc, _ = env.step(env_action(a))
            if not np.array_equal(np.asarray(obs, dtype=np.float32), ro.observations[t + 1]):
                return f"observation {t + 1} does not match a replay of the actions"
            if float(r) != float(ro.rewards[t]):
                return f"the reward at step {t} is {float(ro.rewards[t])!r}, a replay gives {float(r)!r}"
    finally:
        env.close()
    expected = (bool(term), bool(trunc)) if (term or trunc) else (False, True)
    # Stopped before the env ended it and marked neither: a demonstration left before its end was
    # stored so, and nothing in it is wrong (every step replays; it claims no end it lacks).
    stopped = not (term or trunc) and not (ro.terminated or ro.truncated)
    if (ro.terminated, ro.truncated) != expected and not stopped:
        if not (term or trunc):
            return (
                f"it is marked terminated={ro.terminated}, truncated={ro.truncated}, but the env has not"
                f" ended after its {len(ro.actions)} actions: an episode stopped before its end is"
                " marked truncated alone, or neither"
            )
        return (
            f"it is marked terminated={ro.terminated}, truncated={ro.truncated}; a replay gives "
            f"terminated={expected[0]}, truncated={expected[1]}"
        )
    return None
