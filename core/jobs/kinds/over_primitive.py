"""The PPO job that trains a policy over primitives (kind "over").

Its actions are the primitives of a menu, each run to its end (`core.learn.options_env`), paid
the sum of its steps' reward under a goal's discriminator or a learned reward model. The menu's
models, their goals' discriminators and the reward are shipped with the unit of work as files,
so it runs the same on Ray as in its own process; the run is checkpointed, and a resumed job
trains only its remaining steps.
"""

import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

from core.common.errors import PrimerError
from core.common.seeds import training_seed
from core.envs.env import EnvRef
from core.jobs.kinds.training import train_ppo_counted
from core.jobs.queue import enqueue
from core.jobs.record import Job
from core.jobs.registry import check_free_name
from core.jobs.spec import JobKind, JobSpec
from core.jobs.work import Work, WorkContext, load_shipped, pack_dir
from core.learn.discriminator import (
    Discriminator,
    DiscriminatorInfo,
    get_discriminator_info,
    load_discriminator,
)
from core.learn.goal_options import Option, option_of
from core.learn.options_env import MenuRun, OptionsEnv
from core.learn.over_policy import OverPolicy, check_menu
from core.learn.policy_store import load_ppo
from core.learn.ppo import PPOConfig, PPORun
from core.learn.primitive_config import GoalConfig, OverConfig, without_none
from core.learn.primitives import PrimitivePolicy, get_primitive, register_primitive
from core.learn.reward_model import (
    RewardModelInfo,
    get_reward_model_info,
    load_reward_model,
    read_reward_model,
)
from core.store.demonstrations import MAX_MENU, SEGMENT_STEPS
from core.store.goals import get_goal
from core.store.option_ends import GoalEnd
from core.store.workspace import Workspace

if TYPE_CHECKING:
    from core.jobs.context import JobContext

OVER_PPO = PPOConfig(n_envs=4, n_steps=64, batch_size=64, gamma=0.99, gae_lambda=0.95, checkpoint_every=2048)
"""A decision is a whole run of tens to hundreds of env steps: rollouts of 256 decisions (about
the env steps of a goal primitive's), and a shorter horizon in decisions than in steps."""
REWARDS = ("goal", "reward")


@dataclass(frozen=True)
class OverPrimitiveSpec(JobSpec):
    """Train primitive `primitive`: PPO choosing among `menu`, paid by `reward` `reward_name`."""

    kind: ClassVar[str] = "over"
    primitive: str
    """The new primitive's name."""
    menu: tuple[str, ...]
    """The primitives its actions run, in the order of its actions."""
    reward: str
    """"goal": the goal `reward_name`'s discriminator pays; "reward": the reward model's."""
    reward_name: str
    """The goal or the reward model."""
    reward_version: int
    """Its version (the latest when the job was submitted)."""
    steps: int
    """PPO steps: decisions."""
    segment: int = 20
    """Steps a menu primitive that does not end at its goal runs for."""
    ppo: PPOConfig = field(default_factory=lambda: OVER_PPO)
    """PPO settings (decisions as steps)."""
    seconds_before: float = 0.0
    """Training time spent before this job's latest run (a resumed job's)."""
    cpus: int = 1

    def __post_init__(self) -> None:
        self.ppo.check_steps(self.steps, "decisions")
        SEGMENT_STEPS.check("the segment length", self.segment)
        if self.reward not in REWARDS:
            raise PrimerError(f"a policy over primitives is paid by a goal or a reward, not {self.reward!r}")
        if not 1 <= len(self.menu) <= MAX_MENU or len(set(self.menu)) != len(self.menu):
            raise PrimerError(f"a policy over primitives chooses among 1 to {MAX_MENU} different primitives")

    def total(self) -> int:
        return self.ppo.steps_run(self.steps)

    def checkpoints(self) -> dict[str, PPORun]:
        return {"checkpoint": PPORun(self.ppo, self.steps)}

    def check_inputs(self, ws: Workspace) -> None:
        """Every menu primitive is there, a policy over primitives among them below the top
        level (`core.learn.over_policy.MAX_LEVEL`), and the reward is there."""
        check_menu(ws, self.menu)
        for name in self.menu:  # an option's discriminator read back checked, as the job reads it
            option_of(ws, name)
        if self.reward == "goal":
            load_discriminator(ws, self.reward_name, self.reward_version)
        else:
            load_reward_model(ws, self.reward_name, self.reward_version)


DEFAULT_DECISIONS = 20_480
"""80 rollouts of 256 decisions: at 10-20 env steps a run, about the env steps of a goal
primitive's 300,000."""


def over_primitive_spec(
    ws: Workspace, name: str, menu: tuple[str, ...], reward: str, reward_name: str, steps: int
) -> OverPrimitiveSpec:
    """A policy over `menu` paid by goal or reward model `reward_name` at its latest version,
    every other field the spec's default; change fields by name, then `submit_over_primitive`."""
    if reward not in REWARDS:
        raise PrimerError(f"a policy over primitives is paid by a goal or a reward, not {reward!r}")
    version = (
        get_discriminator_info(ws, reward_name).version
        if reward == "goal"
        else get_reward_model_info(ws, reward_name).version
    )
    return OverPrimitiveSpec(
        primitive=name, menu=menu, reward=reward, reward_name=reward_name, reward_version=version, steps=steps
    )


def submit_over_primitive(ws: Workspace, spec: OverPrimitiveSpec) -> Job:
    """Queue the job after the checks its run would meet too late: the name is free, every menu
    primitive is there (a policy over primitives among them not too deep), and the reward is there."""
    check_free_name(ws, spec.primitive)
    spec.check_inputs(ws)
    return enqueue(ws, spec, spec.primitive)


def _reward_info(ws: Workspace, spec: OverPrimitiveSpec) -> DiscriminatorInfo | RewardModelInfo:
    if spec.reward == "goal":
        return get_discriminator_info(ws, spec.reward_name, spec.reward_version)
    return get_reward_model_info(ws, spec.reward_name, spec.reward_version)


@dataclass(frozen=True)
class Shipped:
    """A menu primitive as files: its model, and where it ends at its goal, its rule with its
    goal's discriminator; for a policy over primitives, its segment and its own menu."""

    name: str
    model: dict[str, bytes]
    end: dict[str, Any] | None = None
    disc: dict[str, bytes] | None = None
    disc_info: DiscriminatorInfo | None = None
    with_action: bool = False
    segment: int = 0
    menu: "tuple[Shipped, ...]" = ()


def ship(ws: Workspace, name: str) -> Shipped:
    """Menu item `name` as files (the menu's depth checked by `check_inputs` first)."""
    info = get_primitive(ws, name)
    model = pack_dir(ws.folder(info.path))
    config = info.config
    if isinstance(config, OverConfig):
        return Shipped(name, model, segment=config.segment, menu=tuple(ship(ws, n) for n in config.menu))
    if not isinstance(config, GoalConfig) or config.ends is None:
        return Shipped(name, model)
    disc = get_discriminator_info(ws, config.goal, config.discriminator_version)
    features = get_goal(ws, config.goal).features
    return Shipped(
        name, model, config.ends.to_json(), pack_dir(ws.folder(disc.path)), disc, features == "obs+action"
    )


def _runs(menu: "list[Shipped] | tuple[Shipped, ...]") -> list[MenuRun]:
    runs = []
    for item in menu:
        model = load_shipped(item.model, load_ppo)
        if item.menu:
            top = PrimitivePolicy(model, item.name)
            runs.append(MenuRun(item.name, OverPolicy(top, _runs(item.menu), item.segment, item.name)))
            continue
        option = None
        if item.end is not None and item.disc is not None and item.disc_info is not None:
            info = item.disc_info
            disc = load_shipped(item.disc, lambda folder, info=info: Discriminator(None, info, folder))  # type: ignore[misc]
            option = Option(GoalEnd.from_json(item.end), disc, item.with_action)
        runs.append(MenuRun(item.name, PrimitivePolicy(model, item.name), option))
    return runs


def over_unit(
    w: WorkContext,
    env: EnvRef,
    menu: list[Shipped],
    reward: tuple[str, Any, dict[str, bytes]],
    segment: int,
    cfg: PPOConfig,
    steps: int,
) -> dict[str, Any]:
    """The PPO run to `steps` decisions in `cfg.n_envs` envs of the menu's runs."""
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    kind, info, files = reward
    if kind == "goal":
        scorer: Any = load_shipped(files, lambda folder: Discriminator(None, info, folder))
    else:
        scorer = load_shipped(files, lambda folder: read_reward_model(folder, info))

    def one() -> Monitor:
        # Every env its own policies: each samples with its own generator, as one episode does.
        return Monitor(OptionsEnv(env.env_id, env.env_kwargs, _runs(menu), segment, scorer))

    venv = DummyVecEnv([one for _ in range(cfg.n_envs)])
    venv.seed(training_seed(cfg.seed))
    model, env_steps = train_ppo_counted(w, venv, cfg, steps)
    venv.close()
    return {"steps": int(model.num_timesteps), "env_steps": env_steps}


@dataclass(frozen=True)
class OverPrimitiveResult:
    primitive: str | None
    steps: int
    seconds: float | None = None
    env_steps: int | None = None

    def to_json(self) -> dict[str, Any]:
        return without_none(self)


def run(ctx: "JobContext", spec: OverPrimitiveSpec) -> OverPrimitiveResult:
    ws = ctx.ws
    check_menu(ws, spec.menu)  # the menu's rows as they are now: a stored menu may have changed
    info = _reward_info(ws, spec)
    menu = [ship(ws, n) for n in spec.menu]
    reward = (spec.reward, info, pack_dir(ws.folder(info.path)))
    env = EnvRef(ws.env_id, ws.env_kwargs)
    t0 = time.monotonic()
    work = Work(
        over_unit,
        (env, menu, reward, spec.segment, spec.ppo, spec.steps),
        "checkpoint",
        spec.ppo.steps_run(spec.steps),
        spec.cpus,
    )
    [out] = ctx.executor.run(ctx, [work])
    if ctx.cancel_requested:
        return OverPrimitiveResult(None, int(out["steps"]) if out else 0)
    seconds = time.monotonic() - t0 + spec.seconds_before
    config = OverConfig(
        ppo=spec.ppo,
        steps=spec.steps,
        menu=spec.menu,
        segment=spec.segment,
        reward=spec.reward,
        reward_name=spec.reward_name,
        reward_version=spec.reward_version,
        env_steps=int(out["env_steps"]),
    )
    model = load_ppo(ctx.dir / work.folder)
    ctx.check_owned()
    goal = spec.reward_name if spec.reward == "goal" else None
    prim = register_primitive(
        ws,
        model,
        name=spec.primitive,
        kind="over",
        goal=goal,
        disc_id=info.id if isinstance(info, DiscriminatorInfo) else None,
        job_id=ctx.job.id,
        config=config,
        steps=int(out["steps"]),
        seconds=seconds,
    )
    return OverPrimitiveResult(prim.name, prim.steps, round(seconds, 1), config.env_steps)


KIND = JobKind(OverPrimitiveSpec, run, OverPrimitiveResult, makes_primitive=True)
