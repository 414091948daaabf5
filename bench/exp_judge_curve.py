"""Landing against judged pairs: the land phase on case-study workspaces with 0-800 judged pairs
in all, chosen at random or by the reward ensemble's disagreement.

    python bench/exp_judge_curve.py --bases WS0,WS1,WS2 --out DIR [--budgets 0,50,100,200,400,800]
        [--queries random,disagreement]

WS-K is seed K's case study workspace after its demonstrations (K is taken from the position in
--bases). Each point runs `bench/exp_land.py` with the case study's land setting (BC start, starts
along the demonstrations, 5 rounds, best kept) and budget/4 pairs after each of the first 4
rounds; its result line is appended to DIR/curve.jsonl, and points already there are skipped, so
a stopped run resumes. At the end it prints the median and range over seeds of landing success on
100 unseen seeds for every (query, budget), and each budget's ratio to the 0-pair median.
"""

import argparse
import json
import subprocess
import sys
from pathlib import Path
from statistics import median

HERE = Path(__file__).resolve().parent


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--bases", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--budgets", default="0,50,100,200,400,800")
    ap.add_argument("--queries", default="random,disagreement")
    ap.add_argument("--demo-starts", type=float, default=0.5)
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    log = out / "curve.jsonl"
    done = (
        {(r["query"], r["budget"], r["seed"]) for r in map(json.loads, log.read_text().splitlines())}
        if log.exists()
        else set()
    )
    bases = args.bases.split(",")
    for query in args.queries.split(","):
        for budget in map(int, args.budgets.split(",")):
            for seed, base in enumerate(bases):
                if (query if budget else "random", budget, seed) in done or (
                    budget == 0 and query != "random"
                ):
                    continue
                cmd = [
                    sys.executable,
                    str(HERE / "exp_land.py"),
                    "--base",
                    base,
                    "--out",
                    str(out / f"{query}-{budget}-s{seed}"),
                ]
                cmd += [
                    "--bc-init",
                    "--demo-starts",
                    str(args.demo_starts),
                    "--seed",
                    str(seed),
                    "--query",
                    query,
                ]
                cmd += (
                    ["--judge-pairs", str(budget // 4)]
                    if budget
                    else ["--sources", "demo", "--judge-pairs", "0"]
                )
                lines = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout.splitlines()
                final = json.loads(lines[-1])
                row = {
                    "query": query,
                    "budget": budget,
                    "seed": seed,
                    "landing": final["success"]["rate"],
                    "kept_round": final["kept_round"],
                }
                with log.open("a") as f:
                    f.write(json.dumps(row) + "\n")
                print(json.dumps(row), flush=True)
    rows = [json.loads(x) for x in log.read_text().splitlines()]
    zero = [r["landing"] for r in rows if r["budget"] == 0]
    base = median(zero) if zero else None
    for query in args.queries.split(","):
        for budget in map(int, args.budgets.split(",")):
            pts = [
                r["landing"] for r in rows if r["budget"] == budget and (r["query"] == query or budget == 0)
            ]
            if pts:
                ratio = f"  ratio to 0 pairs {median(pts) / base:.2f}" if base else ""
                spread = f"[{min(pts):.2f}, {max(pts):.2f}]"
                print(
                    f"{query:>12} {budget:>4} pairs: median {median(pts):.2f} {spread}"
                    f" over {len(pts)} seeds{ratio}"
                )


if __name__ == "__main__":
    main()
