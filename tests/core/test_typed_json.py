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
