"""A comparison's rows as results.json and results.md: every method and seed, and per method the
median and range over seeds."""

import json
from dataclasses import asdict
from pathlib import Path
from statistics import median
from typing import Any

from core.common.fileio import write_bytes_atomic

from .plots import plot_all
from .spec import METHOD_NAMES, SECONDS_EACH, CompareConfig, Row, feedback_items

FEEDBACK_KINDS = (
    ("labels", "labels"),
    ("demonstration_choices", "choices"),
    ("judged_pairs", "judged"),
    ("expert_decisions", "expert"),
    ("validation_episodes", "watched"),
)


def summary(rows: list[Row]) -> dict[str, dict[str, Any]]:
    """Per method: median, min and max over seeds of success (both ways), return and feedback."""
    out: dict[str, dict[str, Any]] = {}
    for method in METHOD_NAMES:
        mine = [r for r in rows if r.method == method]
        if not mine:
            continue

        def spread(values: list[float]) -> dict[str, float]:
            return {"median": float(median(values)), "min": float(min(values)), "max": float(max(values))}

        out[method] = {
            "seeds": [r.seed for r in mine],
            "success": spread([r.success for r in mine]),
            "success_sampled": spread([r.success_sampled for r in mine]),
            "mean_return": spread([r.mean_return for r in mine]),
            "feedback_items": spread([float(feedback_items(r)) for r in mine]),
            "person_seconds": spread([r.feedback.person_seconds() for r in mine]),
            "ppo_steps": spread([float(r.ppo_steps) for r in mine]),
            "wall_seconds": spread([r.wall_seconds for r in mine]),
        }
    return out


def results(cfg: CompareConfig, rows: list[Row]) -> dict[str, Any]:
    return {"config": cfg.to_json(), "rows": [r.to_json() for r in rows], "summary": summary(rows)}


def _pct(x: float) -> str:
    return f"{100 * x:.0f}%"


def _hours(seconds: float) -> str:
    return f"{seconds / 3600:.2f} h"


def _with_ci(rate: float, ci: tuple[float, float]) -> str:
    return f"{_pct(rate)} [{_pct(ci[0])}, {_pct(ci[1])}]"


def success_name(cfg: CompareConfig) -> str:
    """What the study's env kit calls a success ("landing": at rest between the flags)."""
    from core.envs.kits import kit_for
    from core.study.casestudy import find_study

    return kit_for(find_study(cfg.study).env_id).success_name


def markdown(cfg: CompareConfig, rows: list[Row]) -> str:
    n = rows[0].episodes if rows else cfg.casestudy.eval_episodes
    lines = [
        f"# Comparison on {cfg.study}",
        "",
        f"Seeds {', '.join(map(str, cfg.seeds))}. Success ({success_name(cfg)}) on {n} unseen "
        "evaluation seeds, as the env's kit judges it, with the policy's most likely actions and, "
        "beside it, sampled ones; 95% Wilson intervals. Feedback is what a person gave: labels, "
        "demonstration choices, judged pairs, expert decisions, and validation episodes watched to "
        "keep the best round. Person-time prices them at "
        + ", ".join(f"{v} s per {k.replace('_', ' ').rstrip('s')}" for k, v in SECONDS_EACH.items())
        + " (measured in the app; the episodes watched are left out, every method watches as many). "
        "PPO steps include every primitive a method was built from.",
        "",
        "## Per method (median [min, max] over seeds)",
        "",
        "| method | success | sampled | return | feedback items | person-time | PPO steps |",
        "|---|---|---|---|---|---|---|",
    ]
    for method, s in summary(rows).items():
        land, samp, ret = s["success"], s["success_sampled"], s["mean_return"]
        fb, steps = s["feedback_items"], s["ppo_steps"]
        lines.append(
            f"| {method} | {_pct(land['median'])} [{_pct(land['min'])}, {_pct(land['max'])}] "
            f"| {_pct(samp['median'])} [{_pct(samp['min'])}, {_pct(samp['max'])}] "
            f"| {ret['median']:.0f} [{ret['min']:.0f}, {ret['max']:.0f}] "
            f"| {fb['median']:,.0f} | {_hours(s['person_seconds']['median'])} | {steps['median']:,.0f} |"
        )
    lines += [
        "",
        "## Every run",
        "",
        "| method | seed | success [95%] | sampled [95%] | return | "
        + " | ".join(h for _, h in FEEDBACK_KINDS)
        + " | person-time | PPO steps | wall s |",
        "|---|---" + "|---" * (3 + len(FEEDBACK_KINDS) + 3) + "|",
    ]
    for r in rows:
        fb = asdict(r.feedback)
        lines.append(
            f"| {r.method} | {r.seed} | {_with_ci(r.success, r.success_ci95)} "
            f"| {_with_ci(r.success_sampled, r.success_sampled_ci95)} | {r.mean_return:.0f} | "
            + " | ".join(f"{fb[k]:,}" for k, _ in FEEDBACK_KINDS)
            + f" | {_hours(r.feedback.person_seconds())} | {r.ppo_steps:,} | {r.wall_seconds:,.0f} |"
        )
    lines += ["", "Plots: success-vs-ppo-steps.png, success-vs-feedback.png.", ""]
    return "\n".join(lines)


def write(root: Path, cfg: CompareConfig, rows: list[Row]) -> dict[str, Any]:
    """results.json, results.md and the plots in `root`; the results."""
    out = results(cfg, rows)
    for name, text in (("results.json", json.dumps(out, indent=2)), ("results.md", markdown(cfg, rows))):
        write_bytes_atomic(root / name, text.encode())  # never through a planted link
    plot_all(root, rows)
    return out
