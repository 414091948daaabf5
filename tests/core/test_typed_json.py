"""Every stored spec and config is read by one strict reader: unknown names refused, types
checked, old names mapped."""

import json
from typing import Any

import pytest

from core.common.errors import PrimerError
from core.learn.ppo import PPOConfig
from core.learn.reward_model import RewardConfig
from core.study.casestudy import CaseStudyConfig
from core.study.compare.spec import CompareConfig

CONFIGS: list[Any] = [PPOConfig(), RewardConfig(), CaseStudyConfig(), CompareConfig()]


@pytest.mark.parametrize("config", CONFIGS, ids=lambda c: type(c).__name__)
def test_each_config_reads_back_what_it_wrote_and_refuses_a_name_it_does_not_know(config: Any) -> None:
    stored = json.loads(json.dumps(config.to_json()))
    assert type(config).from_json(stored) == config
    with pytest.raises(PrimerError, match="unknown setting typo"):
        type(config).from_json({**stored, "typo": 1})
    with pytest.raises(PrimerError, match=r"must be an object|not a JSON object"):
        type(config).from_json([1])


def test_a_comparison_stored_with_the_old_names_reads_under_the_new_ones() -> None:
    stored = json.loads(json.dumps(CompareConfig().to_json()))
    cs = stored["casestudy"]
    cs["land_steps"], cs["land_rounds"] = cs.pop("task_steps"), 2
    del cs["task_rounds"]
    cs["sideways_candidates"] = 3  # folded into `candidates` long ago: dropped
    del stored["study"]  # stored before there were several case studies: the default one
    cfg = CompareConfig.from_json(stored)
    assert (cfg.casestudy.task_steps, cfg.casestudy.task_rounds) == (1_000_000, 2)
    assert cfg.study == CompareConfig().study
    with pytest.raises(PrimerError, match="under two names"):
        CompareConfig.from_json({"casestudy": {"land_steps": 1, "task_steps": 2}})


def test_values_of_the_wrong_type_are_named() -> None:
    with pytest.raises(PrimerError, match="PPO settings net_arch must be a whole number, not 'x'"):
        PPOConfig.from_json({"net_arch": [64, "x"]})
    with pytest.raises(PrimerError, match="seeds must be a list"):
        CompareConfig.from_json({"seeds": 3})
    with pytest.raises(PrimerError, match="case study settings labels must be a whole number"):
        CompareConfig.from_json({"casestudy": {"labels": "many"}})


def test_an_evaluation_report_reads_back_as_written_and_pairs_have_two_numbers() -> None:
    from core.learn.evaluation import EvalReport, Mean, Success

    one = EvalReport(
        "p", 10, (1, 10), Mean(1.0, (0.5, 1.5)), 200.0, success=Success(0.5, 5, (0.2, 0.8), "landing")
    )
    both = EvalReport(**{**one.__dict__, "sampled": one})
    for report in (one, both):
        stored = json.loads(json.dumps(report.to_json()))
        assert "return" in stored and "ret" not in stored and "goal" not in stored
        assert EvalReport.from_json(stored) == report
    with pytest.raises(PrimerError, match="seeds must be a list of 2, not 3"):
        EvalReport.from_json({**one.to_json(), "seeds": [1, 2, 3]})


def test_the_defaults_the_cli_states_are_the_specs() -> None:
    """`primer train-primitive --help` names each flag's default; each is the field's default
    in the spec (or the settings) the flag sets, so the two cannot drift apart."""
    import argparse
    import dataclasses
    import re

    from core.cli import build_parser
    from core.jobs.kinds.goal_primitive import GoalPrimitiveSpec
    from core.jobs.kinds.reward_primitive import RewardPrimitiveSpec
    from core.learn.ppo import task_ppo_config

    def default(cls: type, name: str) -> object:
        return next(f.default for f in dataclasses.fields(cls) if f.name == name)

    fields_of = {
        "rounds": [default(RewardPrimitiveSpec, "rounds")],
        "judge_pairs": [default(RewardPrimitiveSpec, "judge_pairs")],
        "rule_pairs": [default(RewardPrimitiveSpec, "rule_pairs")],
        "enough": [default(RewardPrimitiveSpec, "enough")],
        "candidates": [default(GoalPrimitiveSpec, "candidates"), default(RewardPrimitiveSpec, "candidates")],
        "n_envs": [default(PPOConfig, "n_envs")],
        "n_steps": [default(PPOConfig, "n_steps")],
        "demo_starts": [task_ppo_config("LunarLander-v3").demo_starts],  # the kit's, for a task
    }
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    train = sub.choices["train-primitive"]
    stated = {
        a.dest: [float(x) for x in re.findall(r"default ([\d.]+)", " ".join((a.help or "").split()))]
        for a in train._actions
        if a.dest in fields_of
    }
    assert set(stated) == set(fields_of)
    for dest, values in fields_of.items():
        assert stated[dest] == [float(str(v)) for v in values], dest


def test_a_stored_comparison_with_a_setting_it_does_not_know_names_the_file(tmp_path: Any) -> None:
    from core.study.compare.run import check_config

    cfg = CompareConfig(seeds=(0,), methods=("ppo-true",))
    stored = json.loads(json.dumps(cfg.to_json()))
    stored["casestudy"]["labelz"] = 3
    (tmp_path / "config.json").write_text(json.dumps(stored))
    with pytest.raises(
        PrimerError, match=r"config.json is not a comparison's settings .*unknown setting labelz"
    ):
        check_config(tmp_path, cfg)
    assert json.loads((tmp_path / "config.json").read_text()) == stored  # left as it was


def test_every_number_flag_reads_numbers_as_typed(run_cli: Any) -> None:
    """No flag takes Python's own `float` or `int`, which read "0_5" as 5, "١" as 1 and
    "1e-400" as 0: each takes `integer` or `decimal`, refused in one line (exit 2)."""
    import argparse

    from core.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    loose = [
        f"{name} {a.option_strings[0]}"
        for name, p in sub.choices.items()
        for a in p._actions
        if a.type in (float, int)
    ]
    assert loose == []
    for text in ("0_5", "1e-400", "٠.٥"):
        code, _, err = run_cli("train-discriminator", "stable", "--support-margin", text)
        assert code == 2 and "invalid number value" in err and "Traceback" not in err, err
