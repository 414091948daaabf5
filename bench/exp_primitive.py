"""One primitive-training experiment: a discriminator and PPO variant on a copy of a workspace.

    python bench/exp_primitive.py --base WS --goal stable --name stabilize --out DIR
        [--decay 10] [--reward prob|log_prob] [--absorbing 0|1] [--n-steps 1024] [--steps 300000]

Prints the hold rate (deterministic and sampled) on 50 unseen seeds. Every
attempt and its figure is recorded in docs/primitives.md.
"""

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench._workspace import copy_without_training
from core.jobs import enqueue, wait_job
from core.jobs.kinds.goal_primitive import GoalPrimitiveSpec
from core.learn.discriminator import DiscriminatorConfig, load_discriminator, train_discriminator
from core.learn.evaluation import EvalConfig, evaluate
from core.learn.ppo import PPOConfig


def main() -> None:
    import torch

    torch.set_num_threads(1)
    ap = argparse.ArgumentParser()
    ap.add_argument("--base", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--goal", default="stable")
    ap.add_argument("--name", default="exp")
    ap.add_argument("--decay", type=float, default=10.0)
    ap.add_argument("--margin", type=float, default=0.0)
    ap.add_argument("--ignore", default="", help="observation components the discriminator ignores, e.g. 0")
    ap.add_argument(
        "--relabel-all",
        action="store_true",
        help="replace the goal's labels by 400 scripted labels from every episode",
    )
    ap.add_argument("--reward", default="prob")  # or log_prob
    ap.add_argument("--absorbing", type=int, default=-1, help="1 on, 0 off, -1 by the goal's features")
    ap.add_argument("--n-steps", type=int, default=128)
    ap.add_argument("--n-epochs", type=int, default=4)
    ap.add_argument("--steps", type=int, default=300_000)
    ap.add_argument("--gamma", type=float, default=0.999)
    ap.add_argument("--ent-coef", type=float, default=0.01)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--episode-steps", type=int, default=0, help="cut training episodes (0: env's limit)")
    ap.add_argument("--ppo", action="append", default=[], metavar="FIELD=VALUE", help="a PPO setting")
    ap.add_argument("--keep-disc", action="store_true", help="use the goal's current discriminator as it is")
    args = ap.parse_args()
    ws = copy_without_training(args.base, args.out)
    if args.relabel_all:
        from core.feedback.autolabel import label_auto
        from core.store.goals import get_goal

        with ws.transaction() as db:
            db.execute("DELETE FROM labels WHERE goal_id = ?", (get_goal(ws, args.goal).id,))
        label_auto(ws, args.goal, f"lunarlander:{args.goal}", 400, seed=1)
    info = (
        load_discriminator(ws, args.goal).info
        if args.keep_disc
        else train_discriminator(
            ws,
            args.goal,
            DiscriminatorConfig(
                support_decay=args.decay,
                support_margin=args.margin,
                ignore=tuple(int(i) for i in args.ignore.split(",") if i),
            ),
        )
    )
    cfg = replace(
        PPOConfig(),
        reward=args.reward,
        absorbing=None if args.absorbing < 0 else bool(args.absorbing),
        n_steps=args.n_steps,
        n_epochs=args.n_epochs,
        gamma=args.gamma,
        ent_coef=args.ent_coef,
        seed=args.seed,
        episode_steps=args.episode_steps or None,
    )
    for item in args.ppo:
        key, _, value = item.partition("=")
        if key not in cfg.to_json():
            ap.error(f"--ppo takes one of {', '.join(sorted(cfg.to_json()))}, not {key!r}")
        cfg = PPOConfig.from_json(cfg.to_json() | {key: json.loads(value)})
    spec = GoalPrimitiveSpec(
        primitive=args.name,
        goal=args.goal,
        disc_version=info.version,
        steps=args.steps,
        candidates=1,
        ppo=cfg,
    )
    job = wait_job(ws, enqueue(ws, spec, args.name).id)
    assert job.state == "done", job.error
    res = {"args": vars(args), "accuracy": info.metrics["accuracy"], "seconds": job.seconds}
    for det in (True, False):
        r = evaluate(ws, args.name, EvalConfig(episodes=50, deterministic=det))
        res["deterministic" if det else "sampled"] = {
            "hold": r.hold.mean,
            "ci95": list(r.hold.ci95),
            "return": r.ret.mean,
            "length": r.episode_length,
        }
    print(json.dumps(res))


if __name__ == "__main__":
    main()
