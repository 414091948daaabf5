"""A second labelling round on a goal primitive's own episodes, then the primitive trained again.

    python bench/exp_relabel.py -w DIR --from WS --seed K --goals sideleft,sideright
        [--episodes 10] [--labels 100] [--steps N] [--out FILE]

Hypothesis: a sideways goal labelled on episodes of `stabilize` has almost no frames of what
PPO then does wrong (flying sideways faster than the goal's bound, climbing), so its
discriminator pays for them and PPO learns them. A person watching the primitive would label a
few of its own frames; so, on a copy DIR of the workspace WS and through the `primer` CLI only:
for each goal G (its primitive of the same name): record `--episodes` episodes of G, label
`--labels` more frames of them as the suggestions pick (`label-auto --episodes`, the goal's
preset), train G's discriminator again on all its labels, train a primitive G + "two" on it
with the plain path's settings (`--seed K`), and evaluate it on 50 unseen seeds both ways.
Writes the figures as JSON.
"""

import argparse
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.exp_plain_path import STEPS, copied, evaluated, primer, write_out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("-w", "--workspace", required=True)
    p.add_argument("--from", dest="source", required=True, help="a workspace with the goals' primitives")
    p.add_argument("--seed", type=int, required=True, help="the seed its plain path ran with")
    p.add_argument("--goals", required=True, help="comma-separated goals, each with a primitive of its name")
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--labels", type=int, default=100)
    p.add_argument("--steps", type=int, default=STEPS)
    p.add_argument("--out")
    a = p.parse_args()
    ws = Path(a.workspace)
    copied(Path(a.source), ws)
    t0 = time.monotonic()
    out: dict[str, Any] = {"seed": a.seed, "from": a.source, "episodes": a.episodes, "labels": a.labels}
    for g in a.goals.split(","):
        made = primer(ws, "record", "--episodes", str(a.episodes), "--policy", g, "--json")
        span = f"{made[0]['id']}:{made[-1]['id']}"
        counts = primer(
            ws,
            "label-auto",
            g,
            "--count",
            str(a.labels),
            "--seed",
            str(a.seed + 1),
            "--episodes",
            span,
            "--json",
        )
        disc = primer(ws, "train-discriminator", g, "--json")
        again = g + "two"
        primer(
            ws,
            "train-primitive",
            again,
            "--goal",
            g,
            "--steps",
            str(a.steps),
            "--seed",
            str(a.seed),
            "--wait",
        )
        out[g] = {"labels": counts, "accuracy": disc["metrics"]["accuracy"], "primitive": again}
        out[g] |= evaluated(ws, again)
    out["wall_seconds"] = round(time.monotonic() - t0)
    write_out(out, a.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
