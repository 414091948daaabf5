"""What a goal's networks see: the observation, or the observation and the action.

One function builds features for labels, scoring and PPO rewards alike, so a
discriminator is always fed exactly what it was trained on.
"""

import numpy as np

from core.common.errors import PrimerError


def feature_dim(features: str, obs_dim: int, n_actions: int) -> int:
    return obs_dim + (n_actions if features == "obs+action" else 0)


def goal_features(features: str, obs: np.ndarray, actions: np.ndarray | None, n_actions: int) -> np.ndarray:
    """Rows of features: `obs`, with a one-hot (or raw Box) action appended for `obs+action`."""
    obs = np.asarray(obs, dtype=np.float32).reshape(len(obs), -1)
    if features == "obs":
        return obs
    if actions is None or len(actions) != len(obs):
        raise PrimerError("an obs+action goal needs one action per observation")
    acts = np.asarray(actions)
    if acts.ndim == 1 and acts.dtype.kind in "iu":
        onehot = np.zeros((len(acts), n_actions), dtype=np.float32)
        onehot[np.arange(len(acts)), acts] = 1.0
        return np.concatenate([obs, onehot], axis=1)
    return np.concatenate([obs, acts.reshape(len(acts), -1).astype(np.float32)], axis=1)
