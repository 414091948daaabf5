"""The README's commands with their defaults, as a newcomer runs them: what primitives they give.

    python bench/exp_plain_path.py -w DIR [--seed K] [--labels N] [--steps N] [--ppo F=V ...] [--out FILE]

On a fresh folder DIR, through the `primer` CLI only and with no flag the case study adds
(`--ppo` passes PPO settings of an attempt to every `train-primitive`): record 50 random
episodes; make the goals `stable` and `off` by name (a preset of the name gives their
settings), label each with `label-auto --count N` (its default: following the suggestions),
train their discriminators and primitives `stabilize` and `drop` (`train-primitive --steps
300000`, the default candidates); record 30 episodes of `stabilize`, make `left` and `right`
and label them on those episodes the same way, train them; then evaluate every primitive on 50
unseen seeds both ways (`primer eval`: hold rate over steps 50-200, with its most likely
actions and with `--stochastic` sampled ones), keep each job's candidate scores (the seeds it
trained and how its own discriminator scored each way), and run 8 scripted demonstrations with
the four (`primer demo --scripted lunarlander:land`). Writes the figures as JSON.
"""

import argparse
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
STEPS = 300_000


def primer(ws: Path, *args: str) -> Any:
    """Run one CLI command; its --json output, parsed (or None for commands that print text)."""
    cmd = [sys.executable, "-m", "core", *args, "-w", str(ws)]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(args)} failed ({done.returncode}): {done.stderr.strip()[-500:]}")
    print(f"$ primer {' '.join(args)}", file=sys.stderr, flush=True)
    return json.loads(done.stdout) if "--json" in args else done.stdout


def goal(
    ws: Path,
    name: str,
    labels: int,
    seed: int,
    episodes: str | None,
    preset: str | None = None,
    disc_flags: tuple[str, ...] = (),
) -> dict[str, Any]:
    made = primer(ws, "goal", "add", name, *(("--preset", preset) if preset else ()), "--json")
    extra = ["--episodes", episodes] if episodes else []
    counts = primer(ws, "label-auto", name, "--count", str(labels), "--seed", str(seed), *extra, "--json")
    disc = primer(ws, "train-discriminator", name, *disc_flags, "--json")
    return {"settings": made, "labels": counts, "accuracy": disc["metrics"]["accuracy"]}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("-w", "--workspace", required=True)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--labels", type=int, default=400, help="label-auto --count (the README's 400)")
    p.add_argument("--steps", type=int, default=STEPS, help="train-primitive --steps (the README's 300000)")
    p.add_argument(
        "--ppo", action="append", default=[], metavar="FIELD=VALUE", help="train-primitive --ppo (repeatable)"
    )
    p.add_argument("--out")
    a = p.parse_args()
    ws = Path(a.workspace)
    if ws.exists():
        raise SystemExit(f"{ws} exists; the plain path starts from a fresh folder")
    t0 = time.monotonic()
    out: dict[str, Any] = {"seed": a.seed, "labels_per_goal": a.labels, "steps": a.steps, "goals": {}}
    out["primitives"] = {}
    ppo = [arg for item in a.ppo for arg in ("--ppo", item)]
    out["ppo"] = a.ppo

    def train(prim: str, goal_name: str) -> None:
        steps = ("--steps", str(a.steps), "--seed", str(a.seed))
        primer(ws, "train-primitive", prim, "--goal", goal_name, *steps, *ppo, "--wait")

    primer(ws, "init", "--env", "LunarLander-v3")
    primer(ws, "record", "--episodes", "50", "--seed", str(a.seed))
    for name, prim in (("stable", "stabilize"), ("off", "drop")):
        out["goals"][name] = goal(ws, name, a.labels, a.seed + 1, None)
        train(prim, name)
    first = primer(ws, "record", "--episodes", "30", "--policy", "stabilize", "--json")
    span = f"{first[0]['id']}:{first[-1]['id']}"
    for name in ("left", "right"):
        out["goals"][name] = goal(ws, name, a.labels, a.seed + 1, span)
        train(name, name)
    for prim in ("stabilize", "left", "right", "drop"):
        out["primitives"][prim] = evaluated(ws, prim)
    out["demonstrations"] = demonstrated(ws, "stabilize,left,right,drop", a.seed)
    out["wall_seconds"] = round(time.monotonic() - t0)
    write_out(out, a.out)
    return 0


def evaluated(ws: Path, name: str) -> dict[str, Any]:
    """Primitive `name`'s hold rate on 50 unseen seeds both ways (`primer eval`), and the PPO
    seed and candidate scores its job kept."""
    report = primer(ws, "eval", name, "--episodes", "50", "--json")
    sampled = primer(ws, "eval", name, "--episodes", "50", "--stochastic", "--json")
    config = next(row for row in primer(ws, "primitives", "--json") if row["name"] == name)["config"]
    return {
        "hold_rate": report["hold_rate"]["mean"],
        "ci95": report["hold_rate"]["ci95"],
        "hold_rate_sampled": sampled["hold_rate"]["mean"],
        "ci95_sampled": sampled["hold_rate"]["ci95"],
        "kept_seed": config["ppo"]["seed"],
        "candidates": config.get("candidates"),
    }


def demonstrated(ws: Path, menu: str, seed: int) -> Any:
    """The 8 scripted demonstrations of a landing with the primitives of `menu`."""
    return primer(
        ws, "demo", "--scripted", "lunarlander:land", "--primitives", menu, "--episodes", "8",
        "--seed", str(seed), "--json",
    )  # fmt: skip


def copied(source: Path, ws: Path) -> None:
    """A copy of a finished workspace to work on, in a folder that must not exist yet."""
    if ws.exists():
        raise SystemExit(f"{ws} exists; the copy starts from a fresh folder")
    shutil.copytree(source, ws)


def write_out(out: dict[str, Any], path: str | None) -> None:
    """The figures as JSON, printed and, with a path, written there."""
    text = json.dumps(out, indent=2)
    if path:
        Path(path).write_text(text, encoding="utf-8")
    print(text)


if __name__ == "__main__":
    raise SystemExit(main())
