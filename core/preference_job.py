"""The PPO job on a learned reward model, in rounds (Christiano et al. 2017; Ibarz et al. 2018).

Each round trains PPO for `steps / rounds` env steps on the current reward
model; then, if feedback is on, rolls out the learner, has the scripted judge
compare `judge_pairs` pairs of its segments (`core.feedback`), refits the
reward model on every enabled source, and swaps it into the running PPO. With
`bc_init` PPO starts from a policy cloned from the demonstrations. Each
round logs the reward model's held-out accuracy and the policy's success rate
on validation seeds; the round whose policy did best there is the one kept
(a person would keep the round that looked best). A resumed job continues
after its last finished round.
"""

import json
import time
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np
from stable_baselines3 import PPO

from core.demo_starts import demonstration_starts
from core.envs import validate_env
from core.errors import PrimerError
from core.evaluate import EvalConfig, run_episodes
from core.feedback import (
    FEEDBACK_SEED_BASE,
    QUERIES,
    RULE,
    by_disagreement,
    demonstrated_segments,
    judge,
    learner_segments,
    make_teacher,
    rule_pairs,
    store_judged,
    store_pairs,
    success_rate,
)
from core.jobs import Job, submit
from core.policy_store import load_ppo, save_policy
from core.ppo import PPOConfig, make_vec_env, ppo_kwargs
from core.primitive_job import PPOProgress
from core.primitives import PrimitivePolicy, check_new_primitive, register_primitive
from core.reward_model import RewardConfig, get_reward_model_info, load_reward_model, train_reward_model
from core.rewards import LearnedReward
from core.selection import VALIDATION_SEED_BASE
from core.workspace import Workspace

if TYPE_CHECKING:
    from core.jobrunner import JobContext


def task_ppo_config(env_id: str) -> PPOConfig:
    """PPO settings of a primitive trained on a learned reward: the env kit's (`EnvKit.task_ppo`).
    The generic ones are a whole task's: rl-zoo's 1,024-step rollouts, an absorbing end, and
    half the training episodes started along the demonstrations (with 200 judged pairs in all,
    LunarLander's `land` landed 100/100 with them and never left the hover without them:
    docs/land.md J0, J1)."""
    from core.envkits import kit_for

    return PPOConfig.from_json(PPOConfig().to_json() | kit_for(env_id).task_ppo())


def has_demonstrations(ws: Workspace) -> bool:
    """Whether a saved demonstration has steps of its own (to clone, or to start along)."""
    return bool(ws.query("SELECT 1 FROM demonstrations WHERE episode_id IS NOT NULL AND choices > 0 LIMIT 1"))


def submit_reward_primitive(
    ws: Workspace,
    name: str,
    reward: str,
    steps: int,
    rounds: int = 1,
    judge_pairs: int = 0,
    rule_pairs: int = 0,
    bc_init: bool = False,
    cfg: PPOConfig | None = None,
    **extra: Any,
) -> Job:
    """Start the job that trains primitive `name` on reward model `reward` (its latest version);
    `extra` goes into the job's config (feedback and validation episodes)."""
    if steps < 1 or rounds < 1 or judge_pairs < 0 or rule_pairs < 0:
        raise PrimerError("steps and rounds must be at least 1, judged and rule pairs at least 0")
    if extra.get("query", "random") not in QUERIES:
        raise PrimerError(f"the judge's pairs are chosen by {' or '.join(QUERIES)}, not {extra['query']!r}")
    info = get_reward_model_info(ws, reward)
    cfg = cfg or task_ppo_config(ws.env_id)
    if (bc_init or cfg.demo_starts) and not has_demonstrations(ws):
        raise PrimerError(
            "starting from cloning or along the demonstrations needs a demonstration: `primer demo`"
            " (or --demo-starts 0 without --bc)"
        )
    conf = {
        "primitive": name,
        "reward": reward,
        "reward_version": info.version,
        "steps": steps,
        "rounds": rounds,
        "judge_pairs": judge_pairs,
        "rule_pairs": rule_pairs,
        "bc_init": bc_init,
        "reward_config": info.config,
        "ppo": cfg.to_json(),
        **extra,
    }
    return submit(ws, "preference", name, conf, total=steps)


def submit_true_reward_primitive(
    ws: Workspace, name: str, steps: int, rounds: int = 1, cfg: PPOConfig | None = None, **extra: Any
) -> Job:
    """Start the job that trains primitive `name` on the env's own reward, in rounds judged and
    kept like a learned reward's: the reward-engineering anchor, with no feedback at all."""
    if steps < 1 or rounds < 1:
        raise PrimerError("steps and rounds must be at least 1")
    check_new_primitive(ws, name)
    conf = {
        "primitive": name,
        "true_reward": True,
        "steps": steps,
        "rounds": rounds,
        "ppo": (cfg or task_ppo_config(ws.env_id)).to_json(),
        **extra,
    }
    return submit(ws, "preference", name, conf, total=steps)


def run_preference_job(ctx: "JobContext") -> dict[str, Any]:
    conf = ctx.job.config
    cfg = PPOConfig.from_json(conf.get("ppo", {}))
    rcfg = RewardConfig.from_json(conf.get("reward_config", {}))
    total = int(conf["steps"])
    rounds = max(1, int(conf.get("rounds", 1)))
    pairs = int(conf.get("judge_pairs", 0))
    rules = int(conf.get("rule_pairs", 0))
    feedback_episodes = int(conf.get("feedback_episodes", 20))
    segment = int(conf.get("segment", 20))
    val_episodes = int(conf.get("validation_episodes", 20))
    query = str(conf.get("query", "random"))
    teacher = make_teacher(ctx.ws, conf.get("teacher", {}))
    stop_at = conf.get("stop_at")  # stop after a round whose validation success reaches it (None: never)
    true_reward = bool(conf.get("true_reward"))
    name = str(conf.get("reward", ""))
    info = None if true_reward else get_reward_model_info(ctx.ws, name, conf.get("reward_version"))
    horizon = validate_env(ctx.ws.env_id, ctx.ws.env_kwargs).max_episode_steps or 1000
    starts = demonstration_starts(ctx.ws) if cfg.demo_starts else None
    envs = make_vec_env(ctx.ws.env_id, ctx.ws.env_kwargs, cfg, starts)
    venv: Any = envs
    if info is not None:
        venv = LearnedReward(
            envs,
            load_reward_model(ctx.ws, name, info.version),
            absorbing=bool(cfg.absorbing if cfg.absorbing is not None else True),
            gamma=cfg.gamma,
            horizon=horizon,
        )
    state_path = ctx.dir / "rounds.json"
    state: dict[str, Any] = {"done": 0, "rounds": [], "reward_version": info.version if info else None}
    tb = str(ctx.dir / "tensorboard")
    if state_path.exists():
        state = json.loads(state_path.read_text())
        for old in state["rounds"]:  # rounds written before success had its own name
            old.setdefault("success", old.pop("landing", 0.0))
        if info is not None:
            info = get_reward_model_info(ctx.ws, name, state["reward_version"])
            venv.disc = load_reward_model(ctx.ws, name, info.version)
        model = load_ppo(ctx.dir / f"round-{state['done']}", env=venv, tensorboard_log=tb)
    else:
        model = PPO("MlpPolicy", venv, tensorboard_log=tb, **ppo_kwargs(cfg))
        if conf.get("bc_init"):
            from core.bc import bc_model, demo_dataset

            obs, actions, _ = demo_dataset(ctx.ws)
            model.policy.load_state_dict(bc_model(ctx.ws, obs, actions, cfg).policy.state_dict())
    per_round = total // rounds
    t0 = time.monotonic()
    rng = np.random.default_rng(cfg.seed + 17)
    for r in range(state["done"], rounds):
        goal = per_round * (r + 1) if r < rounds - 1 else total
        callback = PPOProgress(ctx, total, ctx.dir / "checkpoint", 10**12)
        if goal > model.num_timesteps:
            model.learn(
                total_timesteps=goal - model.num_timesteps,
                callback=callback,
                reset_num_timesteps=False,
                tb_log_name="preference",
            )
        if ctx.cancel_requested:
            break
        policy = PrimitivePolicy(model, conf["primitive"], deterministic=True)
        val = run_episodes(ctx.ws, policy, EvalConfig(episodes=val_episodes, seed=VALIDATION_SEED_BASE))
        row: dict[str, Any] = {
            "round": r + 1,
            "steps": int(model.num_timesteps),
            "reward_version": info.version if info else None,
            "reward_accuracy": info.metrics.get("accuracy") if info else None,
            "success": success_rate(val),
            "return": float(np.mean([e["return"] for e in val])),
            "episode_length": float(np.mean([len(e["actions"]) for e in val])),
        }
        save_policy(model, ctx.dir / f"round-{r + 1}", optimizer=True)
        # A person watching the rounds stops once the validation episodes succeed often enough.
        reached = stop_at is not None and row["success"] >= stop_at
        if info is not None and (pairs or rules) and r < rounds - 1 and not reached:
            sampled = PrimitivePolicy(model, conf["primitive"], deterministic=False)
            sampled.reset(cfg.seed * 1000 + r)
            segs, _ = learner_segments(
                ctx.ws, sampled, feedback_episodes, FEEDBACK_SEED_BASE + 1000 * r + 100 * cfg.seed, segment
            )
            if pairs:
                choose = by_disagreement(venv.disc, segs) if query == "disagreement" else None
                row["judged"] = store_judged(ctx.ws, judge(segs, pairs, rng, choose=choose, teacher=teacher))
            if rules:
                made = rule_pairs(demonstrated_segments(ctx.ws), segs, rules, rng)
                row["rule_comparisons"] = store_pairs(ctx.ws, made, "rule", RULE)
            info = train_reward_model(ctx.ws, name, replace(rcfg, seed=rcfg.seed + r + 1))
            venv.disc = load_reward_model(ctx.ws, name, info.version)
            row["next_reward_accuracy"] = info.metrics["accuracy"]
        state["rounds"].append(row)
        state["done"] = r + 1
        state["reward_version"] = info.version if info else None
        state_path.write_text(json.dumps(state, indent=2))
        ctx.progress(
            int(model.num_timesteps), total, force=True, **{k: v for k, v in row.items() if v is not None}
        )
        if reached:
            break
    if ctx.cancel_requested:
        return {"steps": int(model.num_timesteps), "rounds": state["rounds"]}
    best = max(state["rounds"], key=lambda x: (x["success"], x["return"]))
    kept = load_ppo(ctx.dir / f"round-{best['round']}", env=venv)
    seconds = time.monotonic() - t0 + float(conf.get("seconds_before", 0.0))
    prim = register_primitive(
        ctx.ws,
        kept,
        name=conf["primitive"],
        kind="true-reward" if true_reward else "reward",
        goal=None,
        disc_id=None,
        job_id=ctx.job.id,
        config={
            "ppo": cfg.to_json(),
            "steps": int(model.num_timesteps),
            "planned_steps": total,
            "reward": name if info else "env",
            "reward_version": best["reward_version"],
            "rounds": state["rounds"],
            "kept_round": best["round"],
        },
        steps=int(best["steps"]),
        seconds=seconds,
    )
    venv.close()
    return {
        "primitive": prim.name,
        "steps": prim.steps,
        "rounds": state["rounds"],
        "kept_round": best["round"],
    }
