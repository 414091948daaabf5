"""`primer compare NAME`: a case study beside its baselines on the same feedback, over seeds."""

import argparse
import sys
from pathlib import Path

from core.cli.casestudy_cmd import PhaseProgress, add_set_option, jobs_run_on
from core.cli.config_cmd import add_job_options
from core.cli.output import decimal, emit_json, integer
from core.common.errors import PrimerError
from core.common.lists import comma_list
from core.common.numbers import whole_number
from core.common.text import path_text


def _seeds(text: str) -> tuple[int, ...]:
    try:
        return tuple(whole_number(s) for s in comma_list(text, "--seeds"))
    except ValueError:
        raise PrimerError(f"--seeds takes numbers separated by commas, e.g. 0,1,2, not {text!r}") from None


def cmd_compare(args: argparse.Namespace) -> int:
    from core.study.casestudy import find_study, parse_settings, study_config
    from core.study.compare.run import run_compare
    from core.study.compare.spec import DEFAULT_METHODS, CompareConfig

    methods = comma_list(args.methods, "--methods") if args.methods else DEFAULT_METHODS
    if not 0.0 <= args.mistake <= 1.0:
        raise PrimerError(f"--mistake is a probability in [0, 1], not {args.mistake}")
    overrides = parse_settings(args.set)
    if "mistake" in overrides:
        raise PrimerError("the judge's mistake rate is --mistake P, not --set mistake=P")
    overrides["mistake"] = args.mistake
    settings = study_config(find_study(args.study), **overrides)  # a clear error before anything is made
    cfg = CompareConfig(seeds=_seeds(args.seeds), methods=methods, casestudy=settings, study=args.study)
    bar = PhaseProgress(False if args.json else None)
    root = Path(args.workspace or "data/compare")
    try:
        out = run_compare(root, cfg, bar, slots=args.slots or 2, seeds_at_once=args.seeds_at_once)
    except KeyboardInterrupt:
        # Each seed's methods keep a workspace of their own under the comparison's folder.
        seeds = sorted(p.parent for p in root.glob("seed-*/*/primer.sqlite") if not p.parent.is_symlink())
        raise jobs_run_on(seeds, f"primer compare {args.study} -w {path_text(root)}") from None
    finally:
        bar.close()
    if args.json:
        emit_json(out)
        return 0
    for method, s in out["summary"].items():
        land, samp = s["success"], s["success_sampled"]
        spread = f"[{100 * land['min']:.0f}, {100 * land['max']:.0f}]"
        print(
            f"{method:>13}: success {100 * land['median']:.0f}% {spread}"
            f"  sampled {100 * samp['median']:.0f}%  feedback {s['feedback_items']['median']:.0f}"
            f"  PPO steps {s['ppo_steps']['median']:,.0f}  seeds {s['seeds']}"
        )
    print(f"results: {args.workspace or 'data/compare'}/results.md and its plots", file=sys.stderr)
    return 0


def register(sub: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "compare",
        parents=[common],
        help="the case study beside DRLHP, DAgger, BC and PPO on the true reward, over seeds (resumes)",
        description="Run every method on every seed, one workspace each under -w DIR (default "
        "data/compare), and write DIR/results.json, DIR/results.md and the plots. A stopped run "
        "resumes without redoing finished methods. Methods that match primer's feedback run primer "
        "on that seed first.",
    )
    p.add_argument(
        "study", metavar="NAME", help="the case study (its env kit's name; a wrong one lists them)"
    )
    p.add_argument("--seeds", default="0,1,2", help="pipeline seeds (default 0,1,2)")
    p.add_argument(
        "--methods",
        default=None,
        help="comma-separated methods: primer, drlhp, drlhp-active, dagger, dagger-4x, bc, ppo-true "
        "(the default: budgets matched by counts), drlhp-time, dagger-time (matched by person-time), "
        "ppo-true-steps (PPO on the env's reward with all of primer's PPO steps)",
    )
    p.add_argument(
        "--mistake",
        type=decimal,
        default=0.0,
        metavar="P",
        help="chance that the scripted demonstrator, judge and DAgger's expert answer wrongly (default 0)",
    )
    add_set_option(p)
    p.add_argument(
        "--seeds-at-once",
        type=integer,
        default=None,
        metavar="N",
        help="seeds run side by side, each in a process of its own (default: every seed on the Ray "
        "backend, where Ray shares the cores out; one locally)",
    )
    add_job_options(p, default_slots=2)
    p.set_defaults(func=cmd_compare)
