"""The plain path's sideways half again, on a finished plain path's `stabilize` episodes.

    python bench/exp_sideways.py -w DIR --from PLAIN_DIR --seed K [--labels N] [--out FILE]

A change to the `left` and `right` goals alone (their presets' settings) leaves the first half
of `bench/exp_plain_path.py` as it was: `stable`, `off`, `stabilize`, `drop` and the 30 episodes
of `stabilize` that the sideways goals are labelled on. So on a copy DIR of the finished
workspace PLAIN_DIR (run with the same --seed), through the `primer` CLI only: make the goals
`sideleft` and `sideright` from the presets `lunarlander:left` and `lunarlander:right` (as the
plain path makes `left` and `right`, under new names since the old ones stay), label each on the
same episodes with the same `label-auto` seed and count, train their discriminators and
primitives as the plain path does, evaluate them on 50 unseen seeds both ways, and run the same
8 scripted demonstrations with `stabilize`, the two new primitives and `drop`. Writes the
figures as JSON in the plain path's shape (so its `stabilize` and `drop` rows are PLAIN_DIR's).
"""

import argparse
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.exp_plain_path import STEPS, copied, demonstrated, evaluated, goal, primer, write_out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("-w", "--workspace", required=True)
    p.add_argument("--from", dest="source", required=True, help="a finished exp_plain_path.py workspace")
    p.add_argument("--seed", type=int, required=True, help="the --seed the plain path ran with")
    p.add_argument("--labels", type=int, default=400)
    p.add_argument("--steps", type=int, default=STEPS)
    p.add_argument("--support-of", choices=("labels", "positives"), help="train-discriminator --support-of")
    p.add_argument("--support-margin", help="train-discriminator --support-margin")
    p.add_argument(
        "--ppo", action="append", default=[], metavar="FIELD=VALUE", help="train-primitive --ppo (repeatable)"
    )
    p.add_argument("--out")
    a = p.parse_args()
    ws, source = Path(a.workspace), Path(a.source)
    copied(source, ws)
    t0 = time.monotonic()
    stabilize = [e for e in primer(ws, "episodes", "--json") if e.get("policy") == "stabilize"]
    if len(stabilize) != 30:
        raise SystemExit(f"{source} has {len(stabilize)} episodes of stabilize, not the plain path's 30")
    span = f"{stabilize[0]['id']}:{stabilize[-1]['id']}"
    out: dict[str, Any] = {"seed": a.seed, "from": str(source), "goals": {}, "primitives": {}}
    out["support_of"] = a.support_of or "labels"
    out["support_margin"] = float(a.support_margin or 0)
    out["ppo"] = a.ppo
    names = {"left": "sideleft", "right": "sideright"}
    for side, name in names.items():
        disc: tuple[str, ...] = ("--support-of", a.support_of) if a.support_of else ()
        disc += ("--support-margin", a.support_margin) if a.support_margin else ()
        out["goals"][side] = goal(ws, name, a.labels, a.seed + 1, span, f"lunarlander:{side}", disc)
        steps = ("--steps", str(a.steps), "--seed", str(a.seed))
        ppo = [arg for item in a.ppo for arg in ("--ppo", item)]
        primer(ws, "train-primitive", name, "--goal", name, *steps, *ppo, "--wait")
    for side, name in (("stabilize", "stabilize"), *names.items(), ("drop", "drop")):
        out["primitives"][side] = evaluated(ws, name)
    out["demonstrations"] = demonstrated(ws, ",".join(("stabilize", *names.values(), "drop")), a.seed)
    out["wall_seconds"] = round(time.monotonic() - t0)
    write_out(out, a.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
