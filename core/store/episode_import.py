"""Importing an exported episode: every array checked, then replayed exactly, then stored.

A file is trusted for nothing: its shapes and action values must be the env's, and
its observations, rewards and end flags must be exactly what a replay of its actions
from its reset seed gives (`replay_difference`). Its one free-text field, the
policy's name, is one printable line of bounded length, since it is shown in tables.
"""

from pathlib import Path

import numpy as np
from gymnasium import spaces

from core.common.errors import PrimerError
from core.common.jsonl import input_file
from core.common.seeds import check_data_seeds
from core.envs.env import as_float32, make_env
from core.store.episodes import AlreadyStored, EpisodeInfo, Rollout, store_episode
from core.store.goals import check_text
from core.store.replay import replay_difference
from core.store.workspace import Workspace, read_npz

POLICY_CHARS = 200
REQUIRED = ("env_id", "seed", "actions", "observations", "rewards", "terminated", "truncated")
OPTIONAL = ("source", "policy")
"""What `primer export-episode` adds: where the episode came from, which policy acted."""
MAX_MEMBERS = 32
"""Arrays an exported episode may hold (it has about ten): a file of 100,000 took minutes."""


def import_episode(ws: Workspace, path: Path) -> EpisodeInfo:
    """Read an exported episode, check it is complete and replays exactly, store it (unless the
    workspace holds it already)."""
    arrays = read_npz(
        input_file(Path(path)), advice="give a file `primer export-episode` wrote", max_members=MAX_MEMBERS
    )
    ro = _validated_rollout(ws, arrays, path)
    policy = _policy(arrays, path)
    check_data_seeds(ro.seed)
    difference = replay_difference(ws.env_id, ws.env_kwargs, ro)
    if difference is not None:
        raise PrimerError(
            f"{path}: {difference} (seed {ro.seed}); the file is not an episode of {ws.env_id} "
            "with these settings"
        )
    try:
        return store_episode(ws, ro, source="import", policy=policy, policy_seed=None, unique=True)
    except AlreadyStored as exc:
        raise PrimerError(f"{path}: {exc}; nothing was imported") from None


def _policy(arrays: dict[str, np.ndarray], path: Path) -> str:
    if "policy" not in arrays:
        return "imported"
    a = arrays["policy"]
    if a.shape != () or a.dtype.kind != "U":
        raise PrimerError(f"{path}: 'policy' must be one string")
    try:
        return check_text(str(a), "'policy'", POLICY_CHARS)
    except PrimerError as exc:
        raise PrimerError(f"{path}: {exc}") from None


def _check_spaces(ws: Workspace, actions: np.ndarray, obs: np.ndarray, path: Path) -> None:
    """Shapes and action values must be the env's before anything is replayed."""
    env = make_env(ws.env_id, ws.env_kwargs)
    try:
        obs_space, act_space = env.observation_space, env.action_space
    finally:
        env.close()
    if obs.shape[1:] != obs_space.shape:
        raise PrimerError(
            f"{path}: observations have shape {obs.shape[1:]} per step, the env's {obs_space.shape}"
        )
    if isinstance(act_space, spaces.Discrete):
        if actions.ndim != 1 or actions.dtype.kind not in "iu":
            raise PrimerError(f"{path}: actions must be one integer per step")
        lo, hi = int(act_space.start), int(act_space.start + act_space.n)
        bad = np.flatnonzero((actions < lo) | (actions >= hi))
        if len(bad):
            raise PrimerError(
                f"{path}: action {int(actions[bad[0]])} at step {int(bad[0])} is not in {act_space}"
            )
    elif actions.shape[1:] != act_space.shape or not np.isfinite(actions).all():
        raise PrimerError(f"{path}: actions must be finite rows of shape {act_space.shape}")


def _validated_rollout(ws: Workspace, a: dict[str, np.ndarray], path: Path) -> Rollout:
    for key in REQUIRED:
        if key not in a:
            raise PrimerError(f"{path}: missing array {key!r} (has {', '.join(sorted(a)) or 'none'})")
    # An array the format has no place for would be dropped unseen: the file is something else.
    extra = sorted(set(a) - set(REQUIRED) - set(OPTIONAL))
    if extra:
        named = ", ".join(repr(k[:40]) for k in extra[:5]) + (
            f" and {len(extra) - 5} more" if len(extra) > 5 else ""
        )
        raise PrimerError(f"{path}: arrays an exported episode does not have: {named}")
    if a["env_id"].shape != () or a["env_id"].dtype.kind != "U":
        raise PrimerError(f"{path}: 'env_id' must be one string")
    env_id = str(a["env_id"])
    if env_id != ws.env_id:
        raise PrimerError(f"{path}: episode of {env_id[:100]!r}, but this workspace is for {ws.env_id!r}")
    if a["seed"].shape != () or a["seed"].dtype.kind not in "iu":
        raise PrimerError(f"{path}: 'seed' must be one integer")
    if not 0 <= int(a["seed"]) < 2**32:
        raise PrimerError(f"{path}: 'seed' must be from 0 to 2**32-1")
    actions, obs, rewards = a["actions"], a["observations"], a["rewards"]
    for key in ("actions", "observations", "rewards"):
        if a[key].dtype.kind not in "iuf":
            raise PrimerError(f"{path}: {key!r} must be numeric, not {a[key].dtype}")
    if actions.ndim == 0 or obs.ndim == 0:
        raise PrimerError(f"{path}: actions and observations must be arrays, one row per step")
    n = len(actions)
    if n < 1:
        raise PrimerError(f"{path}: the episode has no actions")
    if len(obs) != n + 1:
        raise PrimerError(f"{path}: {len(obs)} observations for {n} actions (need {n + 1})")
    if rewards.shape != (n,):
        raise PrimerError(f"{path}: rewards have shape {rewards.shape}, expected ({n},)")
    try:
        observations = as_float32(obs, "observations")
        if actions.dtype.kind == "f":  # a Box env's (a Discrete env refuses them below)
            actions = as_float32(actions, "actions")
    except PrimerError as exc:
        raise PrimerError(f"{path}: {exc}") from None
    _check_spaces(ws, actions, observations, path)
    for key in ("terminated", "truncated"):
        if a[key].shape != () or a[key].dtype.kind not in "biu" or int(a[key]) not in (0, 1):
            raise PrimerError(f"{path}: {key!r} must be one true/false value")
    return Rollout(
        env_id=env_id,
        seed=int(a["seed"]),
        actions=actions,
        observations=observations,
        rewards=rewards.astype(np.float64),
        terminated=bool(a["terminated"]),
        truncated=bool(a["truncated"]),
    )
