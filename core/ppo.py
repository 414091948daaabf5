"""PPO settings and environments for training primitives.

Defaults are the rl-zoo LunarLander-v3 hyperparameters except `n_steps` (see
its note), on the CPU with one torch thread. Training envs run without a render mode and are seeded from a
range that recording and evaluation never use.
"""

from dataclasses import asdict, dataclass, fields
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import VecEnv

DEFAULT_CANDIDATES = 3
"""PPO seeds a goal primitive trains by default, keeping the best by its own discriminator: one
300k-step run is a coin toss (`stabilize` held 0.00, 0.41 and 0.93 with seeds 0-2 of the same
labels; `left` 0.68, 0.82, 0.24: docs/primitives.md), three cost three times the steps."""

TRAIN_SEED_BASE = 500_000
EVAL_SEED_BASE = 1_000_000


@dataclass(frozen=True)
class PPOConfig:
    """PPO hyperparameters of a primitive (saved beside the model)."""

    n_envs: int = 16
    """Parallel envs in the DummyVecEnv (stepped in one process)."""
    n_steps: int = 128
    """Steps per env per rollout. rl-zoo's 1024 suits its 1M-step budget; at the 300k steps
    a primitive gets, 128 gives 8x more policy updates and held `stable` on 0.73-0.77 of
    steps against 0.00 (docs/primitives.md)."""
    batch_size: int = 64
    """Minibatch size of each gradient step."""
    n_epochs: int = 4
    """Passes over each rollout."""
    gamma: float = 0.999
    """Discount factor."""
    gae_lambda: float = 0.98
    """GAE lambda."""
    ent_coef: float = 0.01
    """Entropy bonus."""
    learning_rate: float = 3e-4
    """Adam learning rate."""
    clip_range: float = 0.2
    """PPO clipping."""
    net_arch: tuple[int, ...] = (64, 64)
    """Hidden layers of the policy and value networks."""
    seed: int = 0
    """Seed of PPO and of the training envs (offset by TRAIN_SEED_BASE)."""
    episode_steps: int | None = None
    """Cut training episodes after this many steps (SB3 bootstraps the value at the cut, as at
    any time limit); None keeps the env's own limit. Evaluation always uses the env's limit."""
    checkpoint_every: int = 50_000
    """Env steps between checkpoints (a resumed job continues from the last one)."""
    reward: str = "prob"
    """"prob": reward = P(goal); "log_prob": reward = log(max(P(goal), prob_floor)), a cost
    that still ranks states the discriminator calls unlikely (and, with the support
    decay, grows with the distance from labelled states), instead of a flat zero."""
    prob_floor: float = 1e-4
    """Smallest probability the log reward sees (so one step costs at most ~9.2)."""
    absorbing: bool | None = None
    """Value a terminated episode as staying in its last state until the time limit
    (see `core.rewards`); False ends the reward with the episode. None decides by the
    goal: True for `obs+action` goals (a goal about what the agent does, like "engines
    off", must not pay for living longer: `drop` held 0.67 without, 1.00 with), False
    for `obs` goals (leaving the screen in a stable state must not be worth hovering
    forever: `stabilize` held 0.73 with, 0.77 without)."""

    def absorbing_for(self, features: str) -> bool:
        return features == "obs+action" if self.absorbing is None else self.absorbing

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, raw: dict[str, Any]) -> "PPOConfig":
        known = {f.name for f in fields(cls)}
        values: dict[str, Any] = {k: tuple(v) if k == "net_arch" else v for k, v in raw.items() if k in known}
        return cls(**values)


def make_vec_env(env_id: str, env_kwargs: dict[str, Any], cfg: PPOConfig) -> "VecEnv":
    # Imported here so the settings above load without torch (the CLI's help and listings use them).
    from gymnasium.wrappers import TimeLimit
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    from core.envs import make_env

    def one() -> "Monitor":
        env = make_env(env_id, env_kwargs)
        return Monitor(TimeLimit(env, cfg.episode_steps) if cfg.episode_steps else env)

    venv = DummyVecEnv([one for _ in range(cfg.n_envs)])
    venv.seed(TRAIN_SEED_BASE + 1000 * cfg.seed)
    return venv


def ppo_kwargs(cfg: PPOConfig) -> dict[str, Any]:
    return {
        "n_steps": cfg.n_steps,
        "batch_size": cfg.batch_size,
        "n_epochs": cfg.n_epochs,
        "gamma": cfg.gamma,
        "gae_lambda": cfg.gae_lambda,
        "ent_coef": cfg.ent_coef,
        "learning_rate": cfg.learning_rate,
        "clip_range": cfg.clip_range,
        "policy_kwargs": {"net_arch": list(cfg.net_arch)},
        "seed": cfg.seed,
        "device": "cpu",
        "verbose": 0,
    }
