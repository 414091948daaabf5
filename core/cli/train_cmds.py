"""CLI commands for discriminators, jobs and primitives."""

import argparse
import json
import math
import re
import sys
from collections.abc import Callable
from dataclasses import replace
from typing import TYPE_CHECKING

from core.cli.config_cmd import add_job_options
from core.cli.episodes_cmds import open_ws
from core.cli.option_flags import add_end_flags, given_end_flags, goal_end
from core.cli.output import bounded, decimal, emit_json, integer, said_damaged, table
from core.common.errors import Bound, PrimerError
from core.common.jsonl import loads
from core.common.lists import comma_list
from core.common.numbers import is_number
from core.common.progress import Progress
from core.common.seeds import EVAL_EPISODES
from core.common.text import path_text, shown
from core.common.typed_json import dump, load
from core.jobs import Job, cancel_job, get_job, list_jobs, pump, read_event_log, wait_job
from core.jobs.registry import resume_checked
from core.learn.limits import PAIRS, ROUNDS
from core.learn.ppo import DEFAULT_CANDIDATES, PPO_STEPS, PPOConfig
from core.learn.primitive_config import ClonedConfig
from core.learn.temperature import GOAL_TEMPERATURE, temperature_typed
from core.store.demonstrations import SEGMENT_STEPS
from core.store.goal_settings import SUPPORT_OF
from core.store.labels import label_counts, left_out_labels
from core.store.workspace import Workspace

if TYPE_CHECKING:
    from core.jobs.settings import JobSettings
    from core.learn.discriminator import DiscriminatorConfig
    from core.learn.evaluation import EvalReport

# Modules that load torch or stable-baselines3 are imported inside the commands that use
# them, so `--help` and the listings answer without paying seconds for them.

SUGGESTIONS = Bound(1, 10_000, "each is scored by the ensemble, and a person labels them one by one")


def wait_with_progress(ws: Workspace, job: Job, quiet: bool) -> Job:
    with Progress(
        max(job.total, 1), f"job {job.id} {job.kind} {job.name}", enabled=False if quiet else None
    ) as bar:

        def update(j: Job) -> None:
            bar.total = max(j.total, 1)
            bar.done = j.step
            note = j.state
            env_return, per_step = (j.metrics.get(k) for k in ("env_return", "learned_reward_per_step"))
            if is_number(env_return):
                note += f"  env return {env_return:.1f}"
            if is_number(per_step):
                note += f"  reward/step {per_step:.3f}"
            bar.advance(0, note=note)

        return waited(ws, job, update)


def waited(ws: Workspace, job: Job, update: Callable[[Job], None] | None = None) -> Job:
    """The job once it ends; a Ctrl-C stops the waiting, not the job, and says so."""
    try:
        return relay_set_aside(wait_job(ws, job.id, update))
    except KeyboardInterrupt:
        raise KeyboardInterrupt(
            f"job {job.id} runs on: `primer job show {job.id} --wait` follows it again,"
            f" `primer job cancel {job.id}` stops it"
        ) from None


def relay_set_aside(job: Job) -> Job:
    """Say on stderr what the job moved under orphans/ (a folder in its model's way)."""
    moved = job.result.get("set_aside")
    for line in moved if isinstance(moved, list) else []:
        print(f"primer: job {job.id} moved files no row refers to: {shown(str(line), 300)}", file=sys.stderr)
    return job


def finish(job: Job, args: argparse.Namespace) -> int:
    if args.json:
        emit_json(job.to_json())
    elif job.state == "done":
        print(f"job {job.id} done in {job.seconds:.1f}s: {json.dumps(job.result)[:300]}")
    else:
        first = job.error.splitlines()[0] if job.error else ""  # it may quote a file's text
        print(f"job {job.id} {job.state}: {shown(first, 400)}", file=sys.stderr)
    return 0 if job.state == "done" else 1


def parse_ignore(ws: Workspace, text: str | None) -> tuple[int, ...] | None:
    """`--ignore I,J` (or `none`): observation indices, checked against the workspace's env;
    None when the option was not given (the goal's own setting applies)."""
    from core.store.goals import obs_width
    from core.store.goals import parse_ignore as parse

    if text is not None and not text.strip():  # an unset shell variable, not a choice
        raise PrimerError("--ignore takes observation indices like 0,1, or none for none")
    return None if text is None else parse(text, obs_width(ws))


def cmd_train_discriminator(args: argparse.Namespace) -> int:
    from core.jobs.kinds.discriminator import discriminator_spec, submit_discriminator
    from core.learn.discriminator import get_discriminator_info

    with open_ws(args) as ws:
        spec = discriminator_spec(ws, args.goal)
        if (ignore := parse_ignore(ws, args.ignore)) is not None:  # an explicit choice wins
            spec = replace(spec, discriminator=replace(spec.discriminator, ignore=tuple(ignore)))
        if args.support_of is not None:
            spec = replace(spec, discriminator=replace(spec.discriminator, support_of=args.support_of))
        if args.support_margin is not None:
            spec = replace(
                spec, discriminator=replace(spec.discriminator, support_margin=args.support_margin)
            )
        spec = replace(spec, discriminator=fit_settings(spec.discriminator, args.fit or []))
        if damaged := label_counts(ws, args.goal)["damaged"]:
            said_damaged([left_out_labels(args.goal, damaged)])
        job = submit_discriminator(ws, spec)
        job = waited(ws, job)
        if job.state != "done":
            error = job.error.splitlines()[0] if job.error else job.state
            raise PrimerError(f"training the discriminator of {args.goal!r} failed: {error}")
        info = get_discriminator_info(ws, args.goal)
    if args.json:
        emit_json({**info.to_json(), "job": job.id})
    else:
        m = info.metrics
        print(
            f"{args.goal} v{info.version}: held-out accuracy {m['accuracy']:.3f},"
            f" precision {m['precision']:.3f},"
            f" recall {m['recall']:.3f}, Brier {m['brier']:.3f}, ECE {m['ece']:.3f}"
            f" ({int(m['n_train'])} train / {int(m['n_holdout'])} held out)"
        )
    return 0


def cmd_discriminators(args: argparse.Namespace) -> int:
    from core.learn.discriminator import list_discriminators

    damaged: list[str] = []  # a damaged row hides no other: the rest are listed, it is said
    with open_ws(args) as ws:
        infos = list_discriminators(ws, damaged)
    said_damaged(damaged)
    if args.json:
        emit_json([d.to_json() for d in infos])
    elif not infos:
        print(
            "no other discriminators"
            if damaged
            else "no discriminators yet: `primer train-discriminator GOAL`"
        )
    else:
        print(
            table(
                [
                    (
                        d.goal,
                        d.version,
                        d.metrics["accuracy"],
                        d.metrics["brier"],
                        int(d.metrics["n_train"]),
                        int(d.metrics["n_holdout"]),
                    )
                    for d in infos
                ],
                ["goal", "version", "accuracy", "brier", "train", "held out"],
            )
        )
    return 1 if damaged else 0


def cmd_score(args: argparse.Namespace) -> int:
    from core.learn.discriminator import score_episode

    with open_ws(args) as ws:
        probs = score_episode(ws, args.goal, args.episode)
    if args.json:
        emit_json(
            {"goal": args.goal, "episode": args.episode, "probability": [round(float(p), 5) for p in probs]}
        )
    else:
        for step, p in enumerate(probs):
            print(f"{step:5d}  {p:.3f}  {'█' * round(p * 40) if math.isfinite(p) else '?'}")
    return 0


def cmd_suggest(args: argparse.Namespace) -> int:
    from core.feedback.suggest import spread_at_random, suggest

    with open_ws(args) as ws:
        picks = suggest(ws, args.goal, args.count, seed=args.seed)
    if note := spread_at_random(args.goal, picks):  # said: not what the table implies
        print(f"primer: {note}", file=sys.stderr)
    if args.json:
        emit_json([s.to_json() for s in picks])
    else:
        print(
            table(
                [(s.episode, s.step, s.probability, s.disagreement, s.score) for s in picks],
                ["episode", "step", "p(goal)", "disagreement", "score"],
            )
        )
    return 0


def cmd_train_primitive(args: argparse.Namespace) -> int:
    if args.steps is None and not (args.bc and args.reward is None):
        raise PrimerError(f"--steps N is required (PPO env steps, {PPO_STEPS.lo:,} to {PPO_STEPS.hi:,})")
    if args.segment is not None and args.over is None:
        raise PrimerError("--segment is for a policy over primitives (--over)")
    if args.after_share is not None and args.after is None:
        raise PrimerError(
            "--after-share is the share of episodes that start --after a primitive: give --after"
        )
    if args.after is not None and (args.goal is None or args.over is not None or args.bc):
        raise PrimerError(
            "--after: only a goal's primitive (--goal, without --over or --bc) starts where another ends"
        )
    if args.bc and args.reward is None:
        return clone_demonstrations(args)
    if (args.goal is None) == (args.reward is None):
        raise PrimerError(
            "give --goal GOAL (a discriminator reward) or --reward NAME (a learned reward model)"
        )
    if args.over is not None:
        return train_over(args)
    given = [f"--{k.replace('_', '-')}" for k in REWARD_ONLY if getattr(args, k) is not None]
    if args.goal is not None and given:
        verb = "applies" if len(given) == 1 else "apply"
        raise PrimerError(f"{', '.join(given)} {verb} only with --reward, not with --goal")
    ending = given_end_flags(args) + (["--whole-episodes"] if args.whole_episodes else [])
    if args.reward is not None and args.temperature is not None:
        raise PrimerError("--temperature: only a goal's primitive is sharpened after training (--goal)")
    if args.reward is not None and ending:
        raise PrimerError(f"{', '.join(ending)}: only a goal's primitive ends at its goal (--goal)")
    goal_end(args)  # its settings without --ends-at-goal are said before anything is read
    if args.whole_episodes and not args.ends_at_goal:
        raise PrimerError("--whole-episodes is how an option trains: add --ends-at-goal")
    with open_ws(args) as ws:
        job = submit_reward_job(ws, args) if args.reward else submit_goal_job(ws, args)
        return followed(ws, job, args)


def followed(ws: Workspace, job: Job, args: argparse.Namespace) -> int:
    """A job just started: said, or with --wait followed to its end with a progress bar."""
    said_rounding(job, args.steps)
    if not args.wait:
        if args.json:
            emit_json(job.to_json())
        else:
            print(f"started job {job.id} ({job.state}): `primer job show {job.id}`, or watch it in the TUI")
        return 0
    return finish(wait_with_progress(ws, job, args.json), args)


def train_over(args: argparse.Namespace) -> int:
    """A policy over the primitives of --over, paid by --goal's discriminator or --reward's model."""
    from core.jobs.kinds.over_primitive import OVER_PPO, over_primitive_spec, submit_over_primitive

    other = [f"--{k.replace('_', '-')}" for k in REWARD_ONLY if getattr(args, k) is not None]
    other += given_end_flags(args) + (["--bc"] if args.bc else [])
    other += ["--whole-episodes"] if args.whole_episodes else []
    other += ["--candidates"] if args.candidates else []
    other += ["--temperature"] if args.temperature is not None else []
    if other:
        raise PrimerError(f"{', '.join(other)}: not for a policy over primitives (--over)")
    menu = comma_list(args.over, "--over")
    ppo = _ppo_config(args, OVER_PPO)
    reward, reward_name = ("goal", args.goal) if args.goal is not None else ("reward", args.reward)
    with open_ws(args) as ws:
        spec = replace(
            over_primitive_spec(ws, args.name, menu, reward, reward_name, args.steps),
            segment=args.segment if args.segment is not None else 20,
            ppo=ppo,
        )
        return followed(ws, submit_over_primitive(ws, spec), args)


def said_rounding(job: Job, steps: int) -> None:
    """A line on stderr when PPO's whole rollouts make each run longer than `--steps` asked."""
    try:
        ppo = PPOConfig.from_json(job.config["ppo"])
    except (KeyError, TypeError, PrimerError):
        return
    run = ppo.steps_run(steps)
    if run != steps:
        print(
            f"primer: PPO learns in whole rollouts ({ppo.n_envs} envs x {ppo.n_steps:,} steps): each"
            f" run trains {run:,} steps, not {steps:,}",
            file=sys.stderr,
        )


def clone_demonstrations(args: argparse.Namespace) -> int:
    if args.goal is not None:
        raise PrimerError("--bc clones the demonstrations; it takes no --goal")
    from core.learn.cloning import train_bc

    with open_ws(args) as ws:
        prim = train_bc(ws, args.name, seed=args.seed or 0)
    if args.json:
        emit_json(prim.to_json())
    else:
        bc = prim.config_as(ClonedConfig).bc
        fit = (
            f"accuracy {bc.train_accuracy:.3f}"
            if bc.train_accuracy is not None
            else f"mse {bc.train_mse:.3g}"
        )
        print(
            f"primitive {prim.name}: cloned {bc.steps} steps of {bc.demonstrations} demonstrations"
            f" (training {fit}); `primer eval {prim.name}` measures it"
        )
    return 0


def _ppo_config(args: argparse.Namespace, base: PPOConfig, seed: int | None = None) -> PPOConfig:
    """The flags' PPO settings over `base`; the seed is `--seed`, else `seed`, else 0."""
    cfg = base
    if args.n_envs is not None:
        cfg = replace(cfg, n_envs=args.n_envs)
    if args.n_steps is not None:
        cfg = replace(cfg, n_steps=args.n_steps)
    cfg = replace(cfg, seed=args.seed if args.seed is not None else seed or 0)
    cfg = replace(cfg, absorbing=args.absorbing) if args.absorbing is not None else cfg
    cfg = ppo_settings(cfg, args.ppo or [])
    rollout = cfg.n_steps * cfg.n_envs
    if cfg.batch_size > rollout:  # SB3 would take the whole rollout as one batch, unsaid
        raise PrimerError(
            f"PPO's batch_size ({cfg.batch_size:,}) is more than one rollout holds (n_steps x n_envs ="
            f" {rollout:,}): give a smaller --ppo batch_size or a longer rollout"
        )
    return cfg


OWN_FLAGS = {
    "seed": "--seed",
    "n_envs": "--n-envs",
    "n_steps": "--n-steps",
    "absorbing": "--absorbing",
    "demo_starts": "--demo-starts (with --reward)",
}
"""PPO settings with a flag of their own: `--ppo` does not set them a second way."""
_WORD = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def setting_changes(
    flag: str, fields: dict[str, object], own: dict[str, str], items: list[str]
) -> dict[str, object]:
    """Each `FIELD=VALUE` of a repeatable settings flag (VALUE in JSON, or a bare word for
    text), by field; a field given twice, one the settings lack, or one with a flag of its own
    (`own`) is refused rather than one of them silently winning."""
    changes: dict[str, object] = {}
    settable = sorted(set(fields) - set(own))
    for item in items:
        key, eq, text = item.partition("=")
        if key in own:
            raise PrimerError(f"{flag} {key}=...: set it with {own[key]}")
        if not eq or key not in fields:
            raise PrimerError(
                f"{flag} takes FIELD=VALUE, FIELD one of {', '.join(settable)}; not {shown(item, 80)}"
            )
        if key in changes:
            raise PrimerError(f"{flag} {key} is given twice; give it once")
        word = _WORD.fullmatch(text) and text not in ("true", "false", "null")
        changes[key] = (
            text
            if word
            else loads(text, f"{flag} {key}", "not a JSON value (a number, true, null, [64, 64])")
        )
    return changes


def ppo_settings(cfg: PPOConfig, items: list[str]) -> PPOConfig:
    """`cfg` with each `--ppo FIELD=VALUE` set, checked as stored settings are."""
    fields = cfg.to_json()
    changes = setting_changes("--ppo", fields, OWN_FLAGS, items)
    return PPOConfig.from_json({**fields, **changes}) if changes else cfg


FIT_OWN_FLAGS = {
    "ignore": "--ignore",
    "support_of": "--support-of",
    "support_margin": "--support-margin",
}
"""Discriminator settings with a flag of their own: `--fit` does not set them a second way."""


def fit_settings(cfg: "DiscriminatorConfig", items: list[str]) -> "DiscriminatorConfig":
    """`cfg` with each `--fit FIELD=VALUE` set, checked as a stored discriminator's are."""
    from core.learn.discriminator import DiscriminatorConfig

    fields = dump(cfg)
    changes = setting_changes("--fit", fields, FIT_OWN_FLAGS, items)
    return load(DiscriminatorConfig, {**fields, **changes}, "--fit") if changes else cfg


def submit_goal_job(ws: Workspace, args: argparse.Namespace) -> Job:
    from core.jobs.kinds.goal_primitive import goal_primitive_spec, submit_goal_primitive
    from core.learn.primitives import next_ppo_seed

    _ppo_config(args, PPOConfig())  # the flags are checked before the goal is read: said first
    ends = goal_end(args)
    spec = goal_primitive_spec(ws, args.name, args.goal, args.steps)
    # The flags over the goal's own settings (its absorbing end and discount, as the spec states
    # them); without --seed a new seed: the same command again draws a new run, not a copy.
    cfg = _ppo_config(args, spec.ppo, next_ppo_seed(ws, args.goal))
    spec = replace(
        spec,
        ppo=cfg,
        candidates=args.candidates or spec.candidates,
        ends=ends,
        as_option=not args.whole_episodes,
        after=args.after,
    )
    if args.after_share is not None:
        spec = replace(spec, after_share=args.after_share)
    if args.temperature is not None:
        spec = replace(spec, temperature=temperature_typed("--temperature", args.temperature))
    return submit_goal_primitive(ws, spec)


REWARD_ONLY = ("rounds", "judge_pairs", "rule_pairs", "enough", "demo_starts")
"""Flags of primitives on a learned reward (a goal's primitive takes none); each left out takes
the spec's default (`RewardPrimitiveSpec`), and `demo_starts` the PPO settings'."""


def submit_reward_job(ws: Workspace, args: argparse.Namespace) -> Job:
    from core.jobs.kinds.reward_primitive import reward_primitive_spec, submit_reward_primitive

    spec = reward_primitive_spec(ws, args.name, args.reward, args.steps)
    if args.enough is not None and not 0.0 <= args.enough <= 1.0:
        raise PrimerError(f"--enough is a validation success rate in [0, 1], not {args.enough}")
    cfg = _ppo_config(args, spec.ppo)  # the kit's PPO settings for a task, as the spec has them
    if args.demo_starts is not None:
        if not 0.0 <= args.demo_starts <= 1.0:
            raise PrimerError(f"--demo-starts is a fraction in [0, 1], not {args.demo_starts}")
        cfg = replace(cfg, demo_starts=args.demo_starts)
    given = {k: getattr(args, k) for k in REWARD_ONLY if k != "demo_starts" and getattr(args, k) is not None}
    changes = {
        **given,
        "bc_init": bool(args.bc),
        "ppo": cfg,
        "candidates": args.candidates or spec.candidates,
    }
    spec = replace(spec, **changes)
    asked = [f"--{k.replace('_', '-')}" for k in ("judge_pairs", "rule_pairs") if given.get(k)]
    if asked and spec.rounds < 2:  # they are made between rounds: with one, never
        raise PrimerError(f"{', '.join(asked)}: pairs are made between rounds; give --rounds 2 or more")
    return submit_reward_primitive(ws, spec)


def cmd_jobs(args: argparse.Namespace) -> int:
    from core.jobs.settings import job_settings

    damaged: list[str] = []  # a damaged row hides no other: the rest are listed, it is said
    with open_ws(args) as ws:
        pump(ws)
        jobs = list_jobs(ws, damaged)
        settings = job_settings(ws)
    said_damaged(damaged)
    if args.json:
        emit_json([j.to_json() for j in jobs])
        return 1 if damaged else 0
    print(f"jobs run {settings_line(settings)} (`primer config` changes it)")
    if not jobs:
        print("no other jobs" if damaged else "no jobs yet")
    else:
        print(
            table(
                [
                    (j.id, j.kind, j.name, j.state, f"{j.step}/{j.total}", f"{j.seconds:.0f}s", j.where)
                    for j in jobs
                ],
                ["id", "kind", "name", "state", "progress", "time", "where"],
            )
        )
    return 1 if damaged else 0


def settings_line(s: "JobSettings") -> str:
    from core.jobs.settings import describe

    return describe(s)


def cmd_job(args: argparse.Namespace) -> int:
    if args.wait and args.action not in ("show", "resume"):
        raise PrimerError(f"--wait follows a job with `job show` or `job resume`, not `job {args.action}`")
    with open_ws(args) as ws:
        if args.action == "show":
            pump(ws)
            job = get_job(ws, args.id)
            if args.wait:  # a job's follower that was interrupted follows it again
                return finish(wait_with_progress(ws, job, args.json), args)
        elif args.action == "cancel":
            job = cancel_job(ws, args.id)
            if not args.json and job.state == "running":  # it ends at its next check, in seconds
                print(f"job {job.id}: cancel asked; it stops at its next check (`primer job show {job.id}`)")
        elif args.action == "resume":
            job = resume_checked(ws, args.id)
            if args.wait:
                job = wait_with_progress(ws, job, args.json)
                return finish(job, args)
        else:
            events, left_out = read_event_log(ws, args.id)
            if left_out:
                print(f"job {args.id}: {left_out}", file=sys.stderr)
            if args.json:
                emit_json(events)
            else:
                for e in events:
                    print(json.dumps(e))
            return 0
    if args.json:
        emit_json(job.to_json())
    else:
        for k, v in job.to_json().items():
            if k == "error" and v:  # a traceback's lines, each indented: no row can forge a field
                lines = str(v).splitlines()
                print(f"{k:>11}: {shown(lines[0])}")
                for line in lines[1:]:
                    print(f"{'':>11}  {shown(line)}")
            elif k != "error":
                print(f"{k:>11}: {shown(str(v))}")
    return 0


def cmd_primitives(args: argparse.Namespace) -> int:
    from core.learn.primitives import list_primitives

    damaged: list[str] = []
    with open_ws(args) as ws:
        prims = list_primitives(ws, damaged)
    said_damaged(damaged)
    if args.json:
        emit_json([p.to_json() for p in prims])
    elif not prims:
        print(
            "no other primitives"
            if damaged
            else "no primitives yet: `primer train-primitive NAME --goal GOAL --steps 300000 --wait`"
        )
    else:
        print(
            table(
                [(p.name, p.kind, p.goal or "", p.steps, f"{p.seconds:.0f}s") for p in prims],
                ["name", "kind", "goal", "PPO steps", "train time"],
            )
        )
    return 1 if damaged else 0


def cmd_eval(args: argparse.Namespace) -> int:
    from core.learn.evaluation import EvalConfig, evaluate, evaluate_both

    cfg = EvalConfig(episodes=args.episodes, deterministic=not args.stochastic)
    if args.seed is not None:
        cfg = replace(cfg, seed=args.seed)
    unkept: list[str] = []
    with open_ws(args) as ws:
        if args.stochastic:
            report = evaluate(ws, args.name, cfg, unkept=unkept)
        else:
            report = evaluate_both(ws, args.name, cfg, unkept=unkept)
    said_damaged(unkept)  # the figures hold; only the stored copy is missing
    if args.json:
        emit_json(report.to_json())
        return 0
    print_eval(args.name, report, "most likely actions" if not args.stochastic else "sampled actions")
    if report.sampled is not None:
        print_eval(args.name, report.sampled, "sampled actions")
    return 0


def print_eval(name: str, report: "EvalReport", how: str) -> None:
    r = report.ret
    episodes = f"{report.episodes} episode{'s' if report.episodes != 1 else ''}"
    print(f"{name}: {episodes}, seeds {report.seeds[0]}..{report.seeds[1]}, {how}")
    print(f"  return           {r.mean:8.1f}  [{r.ci95[0]:.1f}, {r.ci95[1]:.1f}]")
    if (d := report.discriminator_score) is not None:
        print(f"  {report.goal} score       {d.mean:8.3f}  [{d.ci95[0]:.3f}, {d.ci95[1]:.3f}]")
    if (h := report.hold_rate) is not None and not h.steps_counted:
        print(f"  hold rate        none: every episode ended before step {h.window[0]} ({h.preset})")
    elif h is not None:
        print(
            f"  hold rate        {h.mean:8.3f}  [{h.ci95[0]:.3f}, {h.ci95[1]:.3f}]  "
            f"({h.preset}, steps {h.window[0]}-{h.window[1]})"
        )
    if (won := report.success) is not None:
        print(f"  {won.title:<16} {won.rate:8.3f}  [{won.ci95[0]:.3f}, {won.ci95[1]:.3f}]")
    if (e := report.ends) is not None:
        steps = f"after {e.steps:.1f} steps on average" if math.isfinite(e.steps) else "never"
        agrees = ""
        if e.preset_agrees is not None and math.isfinite(e.preset_agrees):
            agrees = f"; the preset agrees at {e.preset_agrees:.0%} of those ends"
        print(
            f"  ended at goal    {e.at_goal:8.3f}  [{e.ci95[0]:.3f}, {e.ci95[1]:.3f}]  "
            f"({e.rule.text()}: {steps}{agrees})"
        )


def cmd_export(args: argparse.Namespace) -> int:
    from core.learn.over_export import export_any_primitive

    with open_ws(args) as ws:
        info = export_any_primitive(ws, args.name, args.out, force=args.force)
    if args.json:
        emit_json({"primitive": info.name, "out": args.out})
    elif info.kind == "over":
        print(
            f"wrote {path_text(args.out)}: a policy over primitives' bundle; with numpy and SB3 alone,"
            f" run_over.load({shown(repr(args.out))}) acts in the env (its run_over.py; docs/method.md)"
        )
    else:
        print(
            f"wrote {path_text(args.out)}: stable_baselines3.PPO.load({shown(repr(args.out))})"
            " acts in the env's own action space"
        )
    return 0


def register(sub: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "train-discriminator", parents=[common], help="train a goal's discriminator (as a job)"
    )
    p.add_argument("goal", metavar="GOAL")
    p.add_argument(
        "--ignore",
        metavar="I,J|none",
        help="observation components to leave out (default: the goal's own, `primer goals` shows them)",
    )
    p.add_argument(
        "--support-of",
        choices=SUPPORT_OF,
        help="its probability decays outside the range of every labelled frame (labels) or of the"
        " frames labelled yes (positives: a state past every example is not paid); default: the"
        " goal's (`primer goals` shows it, `primer goal set --support-of` sets it)",
    )
    p.add_argument(
        "--support-margin",
        type=decimal,
        metavar="F",
        help="the decay starts this fraction of each component's range beyond it (default 0, up to 10)",
    )
    p.add_argument(
        "--fit",
        action="append",
        metavar="FIELD=VALUE",
        help="any other setting of the fit, VALUE in JSON (repeatable), e.g. --fit patience=400"
        " --fit max_epochs=4000 or --fit hidden=[128,128]; a name it does not know lists them all",
    )
    add_job_options(p)
    p.set_defaults(func=cmd_train_discriminator)

    p = sub.add_parser("discriminators", parents=[common], help="list discriminator versions")
    p.set_defaults(func=cmd_discriminators)

    p = sub.add_parser("score", parents=[common], help="the discriminator's probability at every step")
    p.add_argument("goal", metavar="GOAL")
    p.add_argument("episode", type=integer, metavar="EPISODE")
    p.set_defaults(func=cmd_score)

    p = sub.add_parser(
        "suggest", parents=[common], help="frames whose labels would teach the discriminator most"
    )
    p.add_argument("goal", metavar="GOAL")
    bounded(p.add_argument("--count", type=integer, default=10, metavar="K"), SUGGESTIONS)
    p.add_argument("--seed", type=integer, default=0)
    p.set_defaults(func=cmd_suggest)

    p = sub.add_parser("train-primitive", parents=[common], help="train a PPO primitive (as a job)")
    p.add_argument("name", metavar="NAME")
    p.add_argument("--goal", metavar="GOAL", help="reward = this goal's discriminator probability")
    p.add_argument("--reward", metavar="NAME", help="reward = this learned reward model (train-reward)")
    bounded(
        p.add_argument(
            "--rounds",
            type=integer,
            metavar="R",
            help="with --reward: rounds of PPO; between rounds the scripted judge compares the learner's"
            " segments and the reward model is refitted (default 1: no refits)",
        ),
        ROUNDS,
    )
    bounded(
        p.add_argument(
            "--judge-pairs",
            type=integer,
            metavar="P",
            help="with --reward: judged pairs per round (default 0)",
        ),
        PAIRS,
    )
    p.add_argument(
        "--demo-starts",
        type=decimal,
        default=None,
        metavar="F",
        help="with --reward: fraction of training episodes that start at a random state along the"
        " demonstrations (default 0.5)",
    )
    bounded(
        p.add_argument(
            "--rule-pairs",
            type=integer,
            metavar="P",
            help="with --reward: 'a demonstrated segment beats the learner's' comparisons per round (no"
            " person; default 0)",
        ),
        PAIRS,
    )
    p.add_argument(
        "--bc",
        action="store_true",
        help="behavioural cloning of the demonstrations' actions; with --reward, start PPO from it",
    )
    p.add_argument(
        "--over",
        metavar="A,B,C",
        help="a policy over these primitives: each of its actions runs one to its end (an option at"
        " its goal, another for --segment steps), paid by --goal or --reward; --steps counts decisions",
    )
    bounded(
        p.add_argument(
            "--segment",
            type=integer,
            metavar="N",
            help="with --over: steps a fixed primitive runs (default 20)",
        ),
        SEGMENT_STEPS,
    )
    p.add_argument("--steps", type=integer, metavar="N", help="PPO env steps")
    p.add_argument(
        "--wait", action="store_true", help="block with a progress bar; exit with the job's status"
    )
    p.add_argument(
        "--seed",
        type=integer,
        help="PPO seed (candidates use seed, seed+1, ...; default: with --goal the first seed no "
        "primitive of the goal used, else 0)",
    )
    p.add_argument(
        "--candidates",
        type=integer,
        metavar="K",
        help="train K seeds of --steps each and keep the one its own discriminator scores best "
        f"on validation seeds (default {DEFAULT_CANDIDATES}: one run can be a coin toss; 1 is quickest);"
        " with --reward: up to K learners one after another, a next one only while none has a round"
        " that succeeds on --enough of the validation episodes (default 1)",
    )
    p.add_argument(
        "--enough",
        type=decimal,
        metavar="F",
        help="with --reward and --candidates: validation success after which no further learner is"
        " trained (default 0.9)",
    )
    p.add_argument(
        "--temperature",
        metavar="T",
        help="with --goal: sharpen each candidate's action distribution by T after training, so"
        f" sampled actions come closer to the most likely (default {GOAL_TEMPERATURE:g}; 1 keeps it"
        " as PPO left it)",
    )
    add_end_flags(p, "with --goal: run as an option, the primitive")
    p.add_argument(
        "--whole-episodes",
        action="store_true",
        help="with --ends-at-goal: train on the env's whole episodes, as a primitive of fixed"
        " length trains, not on episodes that end where the option ends (at its goal or --end-max)",
    )
    p.add_argument(
        "--after",
        metavar="PRIMITIVE",
        help="with --goal: train from the states where PRIMITIVE, run as its option, ends at its"
        " goal (a curriculum: the door opened where the key is held), not from the env's start",
    )
    p.add_argument(
        "--after-share",
        type=decimal,
        metavar="F",
        help="with --after: the share of training episodes that start there, from 0.01 to 1"
        " (default 1; the rest start as the env does)",
    )
    p.add_argument("--n-envs", type=integer, metavar="K", help="parallel envs (default 16)")
    p.add_argument("--n-steps", type=integer, metavar="T", help="steps per env per rollout (default 128)")
    p.add_argument(
        "--ppo",
        action="append",
        metavar="FIELD=VALUE",
        help="any other PPO setting, VALUE in JSON or a bare word (repeatable), e.g. --ppo"
        " ent_coef_final=0 or --ppo net_arch=[128,128], over the goal's own (its gamma, if set);"
        " a name it does not know lists them all",
    )
    p.add_argument(
        "--absorbing",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="value an episode's end as staying in its last state (default: the goal's setting, "
        "which presets give goals that end episodes, like flying off the side)",
    )
    add_job_options(p)
    p.set_defaults(func=cmd_train_primitive)

    p = sub.add_parser("jobs", parents=[common], help="list jobs")
    p.set_defaults(func=cmd_jobs)

    p = sub.add_parser("job", parents=[common], help="show, follow, cancel or resume a job")
    p.add_argument("action", choices=("show", "logs", "cancel", "resume"))
    p.add_argument("id", type=integer, metavar="ID")
    p.add_argument(
        "--wait", action="store_true", help="with show or resume: follow it with a progress bar until it ends"
    )
    add_job_options(p)
    p.set_defaults(func=cmd_job)

    p = sub.add_parser("primitives", parents=[common], help="list primitives")
    p.set_defaults(func=cmd_primitives)

    p = sub.add_parser("eval", parents=[common], help="evaluate a primitive on unseen seeds")
    p.add_argument("name", metavar="NAME")
    bounded(p.add_argument("--episodes", type=integer, default=50, metavar="N"), EVAL_EPISODES)
    p.add_argument(
        "--seed", type=integer, metavar="S", help="first seed (default: the unseen evaluation range)"
    )
    p.add_argument(
        "--stochastic",
        action="store_true",
        help="only sampled actions (without it: most likely actions, then sampled ones; --json has"
        " the sampled report under 'sampled')",
    )
    p.set_defaults(func=cmd_eval)

    p = sub.add_parser(
        "export",
        parents=[common],
        help="write a primitive as an SB3 zip (a policy over primitives: a bundle that runs without Primer)",
    )
    p.add_argument("name", metavar="NAME")
    p.add_argument("--out", required=True, metavar="FILE.zip")
    p.add_argument("--force", action="store_true", help="overwrite FILE if it exists")
    p.set_defaults(func=cmd_export)
