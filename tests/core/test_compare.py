"""`primer compare` on tiny budgets: every method writes its row, results and plots; a stopped
comparison resumes without redoing finished methods."""

import json
from dataclasses import replace
from pathlib import Path

import pytest

from core.common.errors import PrimerError
from core.study.compare.one_seed import run_order
from core.study.compare.run import run_compare
from core.study.compare.spec import METHOD_NAMES, SECONDS_EACH, CompareConfig, row_path
from tests.core.casestudy_helpers import TINY, FinishedStudy

CFG = CompareConfig(
    seeds=(0,), methods=METHOD_NAMES, casestudy=replace(TINY, judge_pairs=10), dagger_rounds=2, expert_depth=1
)


class Stop(Exception):
    pass


def test_every_method_writes_its_row_and_a_stopped_run_resumes(
    tmp_path: Path, finished_casestudy: FinishedStudy
) -> None:
    root = tmp_path / "cmp"
    # primer's case study on seed 0 with these settings, finished (its own tests run it).
    finished_casestudy.copy_to(root / "seed-0" / "primer")

    def stop_at_dagger(phase: str, done: int, total: int) -> None:
        if "dagger" in phase:
            raise Stop

    with pytest.raises(Stop):
        run_compare(root, CFG, stop_at_dagger)
    finished = {m: row_path(root, m, 0).stat().st_mtime_ns for m in ("primer", "drlhp", "drlhp-active")}
    assert not row_path(root, "dagger", 0).exists()
    out = run_compare(root, CFG, lambda *a: None)
    assert {m: row_path(root, m, 0).stat().st_mtime_ns for m in finished} == finished  # not redone
    rows = {r["method"]: r for r in out["rows"]}
    assert set(rows) == set(METHOD_NAMES)
    primer = rows["primer"]["feedback"]
    budget = primer["demonstration_comparisons"] + primer["judged_pairs"]
    assert rows["drlhp"]["feedback"]["judged_pairs"] == budget  # the same comparisons as primer
    assert rows["drlhp-active"]["feedback"]["judged_pairs"] == budget
    assert rows["dagger"]["feedback"]["expert_decisions"] == primer["demonstration_choices"]
    assert rows["dagger"]["feedback"]["labels"] == primer["labels"]  # its expert uses primer's primitives
    assert rows["dagger-4x"]["feedback"]["expert_decisions"] == 4 * primer["demonstration_choices"]
    # Matched by person-time: what primer's labels, choices and judged pairs took, at the measured rates.
    seconds = (
        primer["labels"] * SECONDS_EACH["labels"]
        + primer["demonstration_choices"] * SECONDS_EACH["demonstration_choices"]
        + primer["judged_pairs"] * SECONDS_EACH["judged_pairs"]
    )
    assert rows["drlhp-time"]["feedback"]["judged_pairs"] == int(seconds // SECONDS_EACH["judged_pairs"])
    rest = seconds - primer["labels"] * SECONDS_EACH["labels"]
    assert rows["dagger-time"]["feedback"]["expert_decisions"] == int(
        rest // SECONDS_EACH["expert_decisions"]
    )
    # PPO on the env's reward trains learners by primer's rule (another while none reaches
    # `enough` on validation), every learner's steps counted; tiny ones never get there.
    learners = len(rows["ppo-true"]["curve"]) // TINY.task_rounds
    assert rows["ppo-true"]["feedback"]["judged_pairs"] == 0 and learners == TINY.task_candidates
    assert rows["ppo-true"]["ppo_steps"] == learners * TINY.task_steps
    # Matched by PPO steps: one learner with every step primer spent, goal primitives' too.
    matched = rows["ppo-true-steps"]
    assert len(matched["curve"]) == TINY.task_rounds and matched["feedback"]["judged_pairs"] == 0
    assert matched["ppo_steps"] == rows["primer"]["ppo_steps"] > TINY.task_steps
    for r in rows.values():
        assert (
            0 <= r["success"] <= 1 and 0 <= r["success_sampled"] <= 1 and r["episodes"] == TINY.eval_episodes
        )
    curve = rows["primer"]["curve"]
    assert len(curve) % TINY.task_rounds == 0 and [x for x, _ in curve] == sorted(x for x, _ in curve)
    saved = json.loads((root / "results.json").read_text())
    assert set(saved["summary"]) == set(METHOD_NAMES)
    md = (root / "results.md").read_text()
    assert all(f"| {m} |" in md for m in METHOD_NAMES)
    per_method, every_run = md.split("## Every run")
    for part in (per_method, every_run):  # each table's rows, separator included, as wide as its header
        assert len({line.count("|") for line in part.splitlines() if line.startswith("|")}) == 1
    for png in ("success-vs-ppo-steps.png", "success-vs-feedback.png"):
        assert (root / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_baselines_that_match_primer_run_it_first_and_bad_settings_are_refused(tmp_path: Path) -> None:
    assert run_order(("ppo-true",)) == ["ppo-true"]
    assert run_order(("dagger", "ppo-true")) == ["primer", "dagger", "ppo-true"]
    with pytest.raises(PrimerError, match="methods are"):
        CompareConfig(methods=("primer", "nope"))
    with pytest.raises(PrimerError, match="seeds"):
        CompareConfig(seeds=(0, 0))
    root = tmp_path / "c"
    root.mkdir()
    (root / "config.json").write_text(json.dumps(replace(CFG, dagger_rounds=3).to_json()))
    with pytest.raises(PrimerError, match="other settings"):
        run_compare(root, CFG, lambda *a: None)


def test_the_cli_refuses_bad_input_with_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from core.cli import main

    assert main(["compare", "lunarlander", "-w", str(tmp_path / "x"), "--seeds", "a,b"]) == 2
    assert main(["compare", "lunarlander", "-w", str(tmp_path / "x"), "--methods", "primer,magic"]) == 2
    assert main(["compare", "lunarlander", "-w", str(tmp_path / "x"), "--set", "task_steps=-5"]) == 2
    assert main(["compare", "lunarlander", "-w", str(tmp_path / "x"), "--set", "mistake=0.1"]) == 2
    assert main(["casestudy", "lunarlander", "-w", str(tmp_path / "y"), "--set", "steps=5"]) == 2
    many = ",".join(map(str, range(101)))  # each seed is a whole study: a bound, not days of PPO
    assert main(["compare", "lunarlander", "-w", str(tmp_path / "x"), "--seeds", many]) == 2
    assert main(["compare", "lunarlander", "-w", str(tmp_path / "x"), "--seeds-at-once", "101"]) == 2
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 7 and all(line.startswith("primer: error:") for line in err), err
    assert "the number of seeds must be from 1 to 100" in err[5] and "seeds at once" in err[6]


def _rows(out: dict) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "wall_seconds"} for r in out["rows"]]


@pytest.mark.slow  # one of the longest end-to-end runs: `make test-slow` runs it
def test_seeds_side_by_side_give_the_rows_of_seeds_one_after_another(tmp_path: Path) -> None:
    cfg = replace(CFG, seeds=(0, 1), methods=("ppo-true",))
    seen: list[tuple[str, int, int]] = []
    apart = run_compare(tmp_path / "apart", cfg, lambda *a: seen.append(a), seeds_at_once=2)
    one_by_one = run_compare(tmp_path / "seq", cfg, lambda *a: None, seeds_at_once=1)
    assert _rows(apart) == _rows(one_by_one)
    assert [r["seed"] for r in apart["rows"]] == [0, 1]
    assert seen[0][0] == "2 seeds, 2 at once" and seen[-1][1] == seen[-1][2]  # its progress ends full
    assert [d for _, d, _ in seen] == sorted(d for _, d, _ in seen)
    assert (tmp_path / "apart/seed-1/seed.log").exists()


def test_a_failing_seed_names_itself_and_the_others_rows_are_kept(tmp_path: Path) -> None:
    # Which rows are kept, not what they hold: the least PPO and evaluation there can be.
    least = replace(TINY, task_steps=128, task_rounds=1, validation_episodes=1, eval_episodes=1)
    cfg = replace(CFG, seeds=(0, 1), methods=("ppo-true",), casestudy=least)
    root = tmp_path / "cmp"
    (root / "seed-1").mkdir(parents=True)
    (root / "seed-1" / "ppo-true").write_text("not a workspace")  # where seed 1's workspace goes
    with pytest.raises(PrimerError, match="seed 1: ") as err:
        run_compare(root, cfg, lambda *a: None, seeds_at_once=2)
    assert "seed 0" not in str(err.value) and "run the comparison again" in str(err.value)
    assert row_path(root, "ppo-true", 0).exists() and not row_path(root, "ppo-true", 1).exists()
    with pytest.raises(PrimerError, match="seeds at once must be from 1 to 100"):
        run_compare(root, cfg, lambda *a: None, seeds_at_once=0)


def test_every_method_has_its_runner_and_every_runner_its_method() -> None:
    from core.study.compare.methods import RUNNERS
    from core.study.compare.plots import COLOURS

    assert set(RUNNERS) == set(METHOD_NAMES) == set(COLOURS)
    assert len(set(COLOURS.values())) == len(COLOURS)  # told apart in every plot
