"""PPO settings and environments for training primitives.

Defaults are the rl-zoo LunarLander-v3 hyperparameters except `n_steps` (see
its note), on the CPU with one torch thread. Training envs run without a render mode and are seeded from a
range that recording and evaluation never use.
"""

import itertools
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

from core.common.errors import Bound, PrimerError
from core.common.numbers import check_setting
from core.common.seeds import training_seed
from core.common.typed_json import load

if TYPE_CHECKING:
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import VecEnv

    from core.learn.start_states import StartState

PPO_STEPS = Bound(1, 10**9, "a billion env steps is over a week of PPO on one core here")
"""PPO env steps a job may train (each candidate's or learner's)."""
CANDIDATES = Bound(1, 32, "each is a whole PPO run")
"""Candidates of a goal primitive, learners of a task primitive."""

ROLLOUT_STEPS = 2**20
"""Env steps of one PPO rollout (n_steps * n_envs) at most: the rollout buffer holds them all."""
NET_WEIGHTS = 16_000_000
"""Weights between the hidden layers of a policy at most (64x64 has 4,096)."""

DEFAULT_CANDIDATES = 3
"""PPO seeds a goal primitive trains by default, keeping the best by its own discriminator: one
300k-step run is a coin toss (`stabilize` held 0.00, 0.41 and 0.93 with seeds 0-2 of the same
labels; `left` 0.68, 0.82, 0.24: docs/primitives.md), three cost three times the steps."""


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
    ent_coef_final: float | None = None
    """The entropy bonus falls linearly from `ent_coef` to this over the run's steps (None: it
    stays); below 0 it ends as a penalty, which makes the policy commit to its actions. A policy
    that explores to the end is still random where it is used: it can reach a goal by mixing
    two actions (a slow descent from firing the main engine half the time), which its most
    likely action alone does not."""
    learning_rate: float = 3e-4
    """Adam learning rate."""
    clip_range: float = 0.2
    """PPO clipping."""
    net_arch: tuple[int, ...] = (64, 64)
    """Hidden layers of the policy and value networks."""
    seed: int = 0
    """Seed of PPO and of the training envs (`core.common.seeds.training_seed`)."""
    episode_steps: int | None = None
    """Cut training episodes after this many steps (SB3 bootstraps the value at the cut, as at
    any time limit); None keeps the env's own limit. Evaluation always uses the env's limit."""
    demo_starts: float = 0.0
    """Fraction of training episodes that start from a random state along the demonstrations
    (`core.learn.start_states`); the rest start as the env does. Evaluation always starts as the env
    does."""
    checkpoint_every: int = 50_000
    """Env steps between checkpoints (a resumed job continues from the last one)."""
    reward: str = "prob"
    """"prob": reward = P(goal); "log_prob": reward = log(max(P(goal), prob_floor)), a cost
    that still ranks states the discriminator calls unlikely (and, with the support
    decay, grows with the distance from labelled states), instead of a flat zero."""
    prob_floor: float = 1e-4
    """Smallest probability the log reward sees (so one step costs at most ~9.2)."""
    reward_temperature: float = 1.0
    """A goal's reward is P(goal) with each discriminator member's logit divided by this first
    (`Discriminator.score`): 1 pays the calibrated probability, flat near 1 from just inside the
    goal's edge; above 1 the reward keeps rising towards the goal's middle."""
    absorbing: bool | None = None
    """Value a terminated episode as staying in its last state until the time limit
    (see `core.learn.reward_wrapper`); False ends the reward with the episode. None decides by the
    goal: True for `obs+action` goals (a goal about what the agent does, like "engines
    off", must not pay for living longer: `drop` held 0.67 without, 1.00 with), False
    for `obs` goals (leaving the screen in a stable state must not be worth hovering
    forever: `stabilize` held 0.73 with, 0.77 without)."""

    def __post_init__(self) -> None:
        """Settings PPO would fail on deep inside a job are refused when they are made."""

        def number(name: str, lo: float, hi: float, integer: bool = False) -> None:
            check_setting("PPO", name, getattr(self, name), lo, hi, integer)

        number("n_envs", 1, 1024, integer=True)
        number("n_steps", 1, 2**20, integer=True)
        number("batch_size", 2, 2**24, integer=True)
        number("n_epochs", 1, 1000, integer=True)
        number("gamma", 1e-6, 1.0)
        number("gae_lambda", 0.0, 1.0)
        number("ent_coef", 0.0, 10.0)
        if self.ent_coef_final is not None:
            number("ent_coef_final", -1.0, 10.0)
        number("learning_rate", 1e-12, 10.0)
        number("clip_range", 1e-6, 10.0)
        number("seed", 0, 2**32 - 1, integer=True)
        number("checkpoint_every", 1, 2**62, integer=True)
        number("prob_floor", 1e-300, 0.5)
        number("reward_temperature", 0.01, 100.0)
        number("demo_starts", 0.0, 1.0)
        if self.n_steps * self.n_envs < 2:
            raise PrimerError("PPO needs n_steps * n_envs of at least 2 (one rollout of two steps)")
        if self.n_steps * self.n_envs > ROLLOUT_STEPS:
            raise PrimerError(
                f"PPO's rollout, n_steps * n_envs, must be at most {ROLLOUT_STEPS:,} steps (it is held"
                f" in memory at once), not {self.n_steps * self.n_envs:,}"
            )
        arch = self.net_arch
        if (
            not isinstance(arch, tuple)
            or not 1 <= len(arch) <= 16
            or not all(isinstance(w, int) and not isinstance(w, bool) and 1 <= w <= 4096 for w in arch)
        ):
            raise PrimerError(f"PPO net_arch must be 1 to 16 layer widths from 1 to 4096, not {arch!r}")
        weights = sum(a * b for a, b in itertools.pairwise(arch))
        if weights > NET_WEIGHTS:
            raise PrimerError(
                f"PPO net_arch {list(arch)} has {weights:,} weights between its layers; at most"
                f" {NET_WEIGHTS:,} (a network that size trains for days on a CPU)"
            )
        if self.episode_steps is not None:
            number("episode_steps", 1, 2**31, integer=True)
        if self.reward not in ("prob", "log_prob"):
            raise PrimerError(f"PPO reward must be prob or log_prob, not {self.reward!r}")
        if self.absorbing is not None and not isinstance(self.absorbing, bool):
            raise PrimerError(f"PPO absorbing must be true, false or null, not {self.absorbing!r}")

    def steps_run(self, steps: int) -> int:
        """The PPO steps a run to `steps` takes: PPO stops only after a whole rollout (n_envs x
        n_steps), so a job's progress is counted against this, never overshooting it."""
        rollout = self.n_envs * self.n_steps
        return -(-steps // rollout) * rollout

    def check_steps(self, steps: int, what: str = "PPO steps") -> None:
        """`steps` in `PPO_STEPS`, and so is the run they make in whole rollouts."""
        PPO_STEPS.check(what, steps)
        run = self.steps_run(steps)
        if run > PPO_STEPS.hi:
            raise PrimerError(
                f"{what} {steps:,} make a run of {run:,} in whole rollouts of {self.n_envs * self.n_steps:,},"
                f" past the {PPO_STEPS.hi:,} a run may take ({PPO_STEPS.why})"
            )

    def absorbing_for(self, features: str) -> bool:
        from core.store.goals import default_absorbing

        return default_absorbing(features) if self.absorbing is None else self.absorbing

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, raw: dict[str, Any]) -> "PPOConfig":
        return load(cls, raw, "PPO settings")


@dataclass(frozen=True)
class PPORun:
    """One PPO run of a job: its settings (its own seed) and the steps it is asked for."""

    cfg: PPOConfig
    steps: int

    @property
    def most(self) -> int:
        """The PPO steps the run can end at: PPO learns in whole rollouts, so a run of 2,000
        steps ends at 2,048, and so does its last checkpoint, which a resume then takes as
        finished (a rollout more for a checkpoint written part way through one)."""
        return self.steps + self.cfg.n_steps * self.cfg.n_envs


def make_vec_env(
    env_id: str,
    env_kwargs: dict[str, Any],
    cfg: PPOConfig,
    starts: "list[StartState] | None" = None,
    fraction: float | None = None,
) -> "VecEnv":
    """`cfg.n_envs` training envs; `fraction` of their episodes (None: `cfg.demo_starts`) start
    from `starts` (states along the demonstrations, or where an earlier option ended)."""
    # Imported here so the settings above load without torch (the CLI's help and listings use them).
    import gymnasium as gym
    from gymnasium.wrappers import TimeLimit
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    from core.envs.env import make_env
    from core.learn.start_states import DemoStarts

    share = cfg.demo_starts if fraction is None else fraction
    if share and not starts:
        raise PrimerError("demonstration starts need demonstrations: `primer demo`")

    def one() -> "Monitor":
        env: gym.Env[Any, Any] = make_env(env_id, env_kwargs)
        if share and starts:
            env = DemoStarts(env, starts, share)
        return Monitor(TimeLimit(env, cfg.episode_steps) if cfg.episode_steps else env)

    venv = DummyVecEnv([one for _ in range(cfg.n_envs)])
    venv.seed(training_seed(cfg.seed))
    return venv


def ent_coef_at(cfg: PPOConfig, steps: int, total: int) -> float:
    """The entropy bonus after `steps` of a run of `total` (`PPOConfig.ent_coef_final`)."""
    if cfg.ent_coef_final is None or total <= 0:
        return cfg.ent_coef
    done = min(1.0, max(0.0, steps / total))
    return cfg.ent_coef + (cfg.ent_coef_final - cfg.ent_coef) * done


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


def task_ppo_config(env_id: str) -> PPOConfig:
    """PPO settings of a primitive trained on a learned reward: the env kit's (`EnvKit.task_ppo`).
    The generic ones are a whole task's: rl-zoo's 1,024-step rollouts, an absorbing end, and
    half the training episodes started along the demonstrations (with 200 judged pairs in all,
    LunarLander's `land` landed 100/100 with them and never left the hover without them:
    docs/land.md J0, J1)."""
    from core.envs.kits import kit_for

    return PPOConfig.from_json(PPOConfig().to_json() | kit_for(env_id).task_ppo())
