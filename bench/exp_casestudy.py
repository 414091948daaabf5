"""The whole case study at settings other than the adopted ones, for one seed.

    python bench/exp_casestudy.py -w DIR --seed K [--labels N] [--suggested all|stable,...]
        [--mistake P] [--label-noise P] [--out FILE]

Runs `primer casestudy lunarlander` on a fresh folder DIR with `CaseStudyConfig` fields
overridden, and writes its report (the same JSON as `primer casestudy --json`) to FILE or
stdout. A setting is adopted only after it holds on the whole case study on three seeds;
every attempt is recorded in docs/primitives.md or docs/land.md.
"""

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from core.casestudy import CaseStudyConfig, find_study, run_casestudy
from core.workspace import Workspace


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("-w", "--workspace", required=True)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--labels", type=int, default=None, help="scripted labels per goal")
    p.add_argument("--suggested", default=None, help="'all' or goals labelled by suggestion")
    p.add_argument("--mistake", type=float, default=None)
    p.add_argument("--label-noise", type=float, default=None)
    p.add_argument("--out", default=None)
    a = p.parse_args()
    cfg = CaseStudyConfig(seed=a.seed)
    if a.labels is not None:
        cfg = replace(cfg, labels=a.labels)
    if a.suggested is not None:
        goals = find_study("lunarlander").goals if a.suggested == "all" else tuple(a.suggested.split(","))
        cfg = replace(cfg, suggested=goals)
    if a.mistake is not None:
        cfg = replace(cfg, mistake=a.mistake)
    if a.label_noise is not None:
        cfg = replace(cfg, label_noise=a.label_noise)
    root = Path(a.workspace)
    ws = Workspace.open(root) if Workspace.exists(root) else Workspace.create(root, "LunarLander-v3")

    last: dict[str, int] = {}

    def progress(phase: str, done: int, total: int) -> None:
        tenth = 10 * done // max(total, 1)
        if last.get(phase) != tenth:  # a line per tenth of each phase, for a log file
            last[phase] = tenth
            print(f"{phase} {done}/{total}", file=sys.stderr, flush=True)

    with ws:
        report = run_casestudy(ws, cfg, progress, find_study("lunarlander"))
    text = json.dumps(report, indent=2)
    if a.out:
        Path(a.out).write_text(text, encoding="utf-8")
    else:
        print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
