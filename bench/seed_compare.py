"""Seed a comparison's `primer` workspaces with case studies' goal primitives.

    python bench/seed_compare.py -w DIR --bases WS0,WS1,WS2 [--seeds 0,1,2]

Copies each case-study workspace WSk (made with `primer casestudy --seed k`) into
DIR/seed-k/primer as it stood before its demonstrations (`copy_with_primitives`), so a
following `primer compare lunarlander -w DIR --seeds k ...` resumes that seed's case study
from its demonstrations: what a comparison with fallible demonstrators and judges changes,
while the labels and primitives, which the demonstrator and judge do not touch, are the
same as the case study's. The primer row then counts only the time after the primitives.
"""

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench._workspace import copy_with_primitives


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("-w", "--workspace", required=True)
    p.add_argument("--bases", required=True)
    p.add_argument("--seeds", default="0,1,2")
    a = p.parse_args()
    bases, seeds = a.bases.split(","), [int(s) for s in a.seeds.split(",")]
    if len(bases) != len(seeds):
        raise SystemExit("one base workspace per seed")
    for base, seed in zip(bases, seeds, strict=True):
        out = Path(a.workspace) / f"seed-{seed}" / "primer"
        if out.exists():
            raise SystemExit(f"{out} exists; seed a fresh comparison folder")
        out.parent.mkdir(parents=True, exist_ok=True)
        copy_with_primitives(base, out).close()
        print(f"{out}: the primitives of {base}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
