"""The whole case study at settings other than the adopted ones, for one seed.

    python bench/exp_casestudy.py -w DIR --seed K [--study NAME] [--labels N]
        [--suggested all|stable,...] [--mistake P] [--label-noise P] [--set FIELD=VALUE ...]
        [--ppo FIELD=VALUE ...]
        [--out FILE]

Runs `primer casestudy NAME` (default lunarlander) on a fresh folder DIR with
`CaseStudyConfig` fields overridden (`--set primitive_steps=100000`, any integer or number
field), and writes its report (the same JSON as `primer casestudy --json`) to FILE or stdout.
A setting is adopted only after it holds on the whole case study on three seeds; every attempt
is recorded in docs/primitives.md, docs/land.md or docs/doorkey.md.
"""

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from core.common.errors import PrimerError
from core.learn.ppo import PPOConfig
from core.store.workspace import Workspace
from core.study.casestudy import find_study, parse_settings, run_casestudy, study_config


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("-w", "--workspace", required=True)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--labels", type=int, default=None, help="scripted labels per goal")
    p.add_argument("--suggested", default=None, help="'all' or goals labelled by suggestion")
    p.add_argument("--mistake", type=float, default=None)
    p.add_argument("--label-noise", type=float, default=None)
    p.add_argument("--out", default=None)
    p.add_argument("--study", default="lunarlander")
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE")
    p.add_argument(
        "--ppo",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="a PPO setting of every primitive, goal and task (CaseStudyConfig.ppo), e.g. n_epochs=10",
    )
    a = p.parse_args()
    study = find_study(a.study)
    try:
        cfg = study_config(study, **parse_settings(a.set), seed=a.seed)
    except PrimerError as exc:
        p.error(str(exc))
    ppo_fields = set(PPOConfig().to_json())
    for item in a.ppo:
        key, _, value = item.partition("=")
        if key not in ppo_fields:
            p.error(f"--ppo takes one of {', '.join(sorted(ppo_fields))}, not {key!r}")
        cfg = replace(cfg, ppo={**cfg.ppo, key: json.loads(value)})
    if a.labels is not None:
        cfg = replace(cfg, labels=a.labels)
    if a.suggested is not None:
        goals = study.goals if a.suggested == "all" else tuple(a.suggested.split(","))
        cfg = replace(cfg, suggested=goals)
    if a.mistake is not None:
        cfg = replace(cfg, mistake=a.mistake)
    if a.label_noise is not None:
        cfg = replace(cfg, label_noise=a.label_noise)
    root = Path(a.workspace)
    ws = Workspace.open(root) if Workspace.exists(root) else Workspace.create(root, study.env_id)

    last: dict[str, int] = {}

    def progress(phase: str, done: int, total: int) -> None:
        tenth = 10 * done // max(total, 1)
        if last.get(phase) != tenth:  # a line per tenth of each phase, for a log file
            last[phase] = tenth
            print(f"{phase} {done}/{total}", file=sys.stderr, flush=True)

    with ws:
        report = run_casestudy(ws, cfg, progress, study)
    text = json.dumps(report.to_json(), indent=2)
    if a.out:
        Path(a.out).write_text(text, encoding="utf-8")
    else:
        print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
