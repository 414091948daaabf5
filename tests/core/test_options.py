"""Goal primitives that end at their goal: the rule, where it is stored, and how eval reports it."""

import dataclasses
import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from core.common.errors import PrimerError
from core.jobs import wait_job
from core.learn.evaluation import EvalConfig, evaluate, latest_evaluation
from core.learn.options import EndWatch, GoalEnd, option_end
from core.learn.primitive_config import GoalConfig
from core.learn.primitives import get_primitive
from core.store.workspace import Workspace
from tests.core.ppo_helpers import ppo_spec, start

Run = Callable[..., tuple[int, str, str]]


@pytest.mark.parametrize(
    ("probs", "rule", "expected"),
    [
        ([0.95, 0.1, 0.95, 0.95, 0.95, 0.95], GoalEnd(0.9, 3, 10), (5, True)),  # the run after the dip
        ([0.95, 0.95], GoalEnd(0.9, 3, 10), (2, False)),  # the episode ended first
        ([0.1, 0.1, 0.95, 0.95, 0.95], GoalEnd(0.9, 3, 4), (4, False)),  # capped before it held
        ([0.2] * 50, GoalEnd(0.9, 1, 20), (20, False)),
        ([0.9, 0.89, 0.9], GoalEnd(0.9, 1, 20), (1, True)),  # at the threshold counts
        ([float("nan"), 0.99], GoalEnd(0.9, 1, 20), (2, True)),  # NaN never holds
        ([], GoalEnd(0.9, 1, 20), (0, False)),
    ],
)
def test_an_option_ends_at_the_first_run_of_held_steps(
    probs: list[float], rule: GoalEnd, expected: tuple[int, bool]
) -> None:
    assert option_end(rule, np.asarray(probs)) == expected
    watch = EndWatch(rule)  # one step at a time, as a running option is watched
    for p in probs:
        if watch.step(p):
            break
    assert (watch.steps, watch.at_goal) == expected


@pytest.mark.parametrize(
    ("kwargs", "said"),
    [
        ({"prob": 1.0}, "below 1"),
        ({"prob": 0.3}, "from 0.5"),
        ({"prob": float("nan")}, "probability"),
        ({"prob": True}, "probability"),
        ({"hold": 0}, "must hold to end"),
        ({"max_steps": 10**6}, "longest run"),
        ({"hold": 5, "max_steps": 4}, "cannot end at it"),
    ],
)
def test_a_rule_out_of_range_is_refused(kwargs: dict[str, object], said: str) -> None:
    with pytest.raises(PrimerError, match=said):
        GoalEnd(**kwargs)  # type: ignore[arg-type]


def test_a_stored_rule_is_checked_when_read() -> None:
    raw = {"prob": 0.9, "hold": 3, "max_steps": 200}
    assert GoalEnd.from_json(raw) == GoalEnd()
    with pytest.raises(PrimerError):
        GoalEnd.from_json(raw | {"hold": 10**9})
    with pytest.raises(PrimerError, match="unknown"):
        GoalEnd.from_json(raw | {"then": "x"})


def test_the_rule_is_stored_with_the_primitive_and_eval_reports_its_ends(trained: Workspace) -> None:
    rule = GoalEnd(0.6, 2, 120)
    spec = dataclasses.replace(ppo_spec(trained, "o", 1024), ends=rule)
    job = wait_job(trained, start(trained, spec).id)
    assert job.state == "done", job.error
    config = get_primitive(trained, "o").config
    assert isinstance(config, GoalConfig) and config.ends == rule
    report = evaluate(trained, "o", EvalConfig(episodes=6))
    ends = report.ends
    assert ends is not None and ends.rule == rule
    assert 0 <= ends.at_goal <= 1 and ends.ci95[0] <= ends.at_goal <= ends.ci95[1]
    if ends.at_goal > 0:
        assert rule.hold <= ends.steps <= rule.max_steps
        assert ends.preset_agrees is not None and 0 <= ends.preset_agrees <= 1
    else:
        assert np.isnan(ends.steps)
    # The report as stored and read back, and a primitive without the rule reports no ends.
    assert json.loads(json.dumps(report.to_json()))["ends"]["rule"] == rule.to_json()
    plain = wait_job(trained, start(trained, ppo_spec(trained, "f", 512)).id)
    assert plain.state == "done", plain.error
    assert evaluate(trained, "f", EvalConfig(episodes=2)).ends is None


def test_the_screens_show_the_most_likely_evaluation_after_a_sampled_one(trained: Workspace) -> None:
    job = wait_job(trained, start(trained, ppo_spec(trained, "p", 512)).id)
    assert job.state == "done", job.error
    likely = evaluate(trained, "p", EvalConfig(episodes=2))
    evaluate(trained, "p", EvalConfig(episodes=2, deterministic=False))  # `primer eval` stores it last
    assert latest_evaluation(trained, "p") == likely


def test_the_cli_sets_the_rule_and_refuses_its_flags_alone(
    trained: Workspace, run_cli: Run, tmp_path: Path
) -> None:
    tiny = ("--steps", "256", "--n-envs", "2", "--n-steps", "128", "--candidates", "1")
    for flags, said in (
        (("--end-max", "50"), "add --ends-at-goal"),
        (("--ends-at-goal", "--end-prob", "1.5"), "below 1"),
        (("--ends-at-goal", "--end-hold", "9", "--end-max", "5"), "cannot end"),
    ):
        code, _, err = run_cli("train-primitive", "e", "--goal", "stable", *tiny, *flags)
        assert code == 2 and said in err and "Traceback" not in err, (flags, err)
    code, _, err = run_cli("train-primitive", "e", "--reward", "r", "--steps", "256", "--ends-at-goal")
    assert code == 2 and "only a goal's primitive" in err
    ends = ("--ends-at-goal", "--end-prob", "0.7", "--end-max", "90")
    code, _, err = run_cli("train-primitive", "e", "--goal", "stable", *tiny, *ends, "--wait")
    assert code == 0, err
    config = get_primitive(trained, "e").config
    assert isinstance(config, GoalConfig) and config.ends == GoalEnd(0.7, 3, 90)
    code, out, err = run_cli("eval", "e", "--episodes", "3")
    assert code == 0 and "ended at goal" in out and "P ≥ 0.7 × 3" in out, err


def _option_primitive(ws: Workspace, name: str, rule: GoalEnd | None, seed: int) -> None:
    """An untrained (random-network) primitive of goal `stable`, with `rule` as its end."""
    from stable_baselines3 import PPO

    from core.envs.env import make_env
    from core.learn.ppo import PPOConfig
    from core.learn.primitives import register_primitive

    model = PPO("MlpPolicy", make_env(ws.env_id), seed=seed, device="cpu", n_steps=64, batch_size=64)
    made = GoalConfig(ppo=PPOConfig(seed=seed), steps=0, goal="stable", discriminator_version=1, ends=rule)
    register_primitive(ws, model, name, "goal", "stable", None, None, made, steps=0, seconds=0.0)


def test_previews_run_an_option_to_its_end_and_a_choice_appends_all_of_it(trained: Workspace) -> None:
    from core.feedback.demonstration import DemoSession, verify_demo
    from core.feedback.previews import parse_menu
    from core.learn.discriminator import load_discriminator

    _option_primitive(trained, "reach", GoalEnd(0.5, 2, 60), seed=1)
    _option_primitive(trained, "fixed", None, seed=2)
    _option_primitive(trained, "far", GoalEnd(0.99, 50, 70), seed=3)  # its cap, most likely
    disc = load_discriminator(trained, "stable", 1)
    session = DemoSession(trained, parse_menu(trained, "reach,fixed,far"), segment=12, seed=5)
    lengths = []
    try:
        for _ in range(3):
            if session.done:
                break
            reach, fixed, far = session.previews()
            assert fixed.at_goal is None and (len(fixed.actions) == 12 or fixed.ended)
            for seg, rule in ((reach, GoalEnd(0.5, 2, 60)), (far, GoalEnd(0.99, 50, 70))):
                assert seg.at_goal is not None and 1 <= len(seg.actions) <= rule.max_steps
                if not seg.ended:  # it stopped where the rule says, by the goal's discriminator
                    probs = disc.prob(seg.observations[1:])
                    assert option_end(rule, probs) == (len(seg.actions), seg.at_goal)
            lengths.append(len(session.choose(0).actions))
        session.stop()
    finally:
        session.close()
    assert session.step == sum(lengths)  # each choice appended the whole option
    assert verify_demo(trained, session.id) == []
