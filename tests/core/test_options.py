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
from core.learn.primitive_config import GoalConfig
from core.learn.primitives import get_primitive
from core.store.comparisons import Segment
from core.store.option_ends import EndWatch, GoalEnd, option_end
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
    with pytest.raises(PrimerError, match="lacks hold, max_steps"):
        GoalEnd.from_json({"prob": 0.6})  # no default filled in unsaid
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


def _cloned_primitive(ws: Workspace, name: str) -> None:
    """An untrained primitive of no goal (as cloning the demonstrations makes)."""
    from stable_baselines3 import PPO

    from core.envs.env import make_env
    from core.learn.primitive_config import ClonedConfig, CloningRun
    from core.learn.primitives import register_primitive

    model = PPO("MlpPolicy", make_env(ws.env_id), seed=0, device="cpu", n_steps=64, batch_size=64)
    made = ClonedConfig(bc=CloningRun(epochs=1, seed=0, steps=0, demonstrations=0))
    register_primitive(ws, model, name, "bc", None, None, None, made, steps=0, seconds=0.0)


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


def _seg(n: int, at_goal: bool | None, terminated: bool = False, value: float = 1.0) -> Segment:
    obs = np.full((n + 1, 8), value, dtype=np.float32)
    obs[-1] = value + 1  # the state it got to
    return Segment(
        env_id="LunarLander-v3",
        seed=0,
        prefix=np.zeros(0, dtype=np.int64),
        actions=np.zeros(n, dtype=np.int64),
        observations=obs,
        rewards=np.zeros(n),
        terminated=terminated,
        truncated=False,
        label="x",
        at_goal=at_goal,
    )


def test_options_are_compared_by_where_they_got_over_their_pairs_horizon() -> None:
    from core.learn.reward_model import pack, pair_horizons

    # Fixed segments alone: every pair over the longest (a demonstration's N), as always.
    fixed_b, fixed_w = [_seg(20, None), _seg(7, None, terminated=True)], [_seg(20, None), _seg(20, None)]
    horizons = pair_horizons(fixed_b, fixed_w)
    assert horizons == [20, 20]
    x, w = pack(fixed_b, 20, True, horizons=horizons)
    xo, wo = pack(fixed_b, 20, True)
    assert np.array_equal(x, xo) and np.array_equal(w, wo)
    # Options that ran 5 and 12 steps: both over 12, the shorter one held at the state it reached.
    opt_b, opt_w = [_seg(5, True)], [_seg(12, False)]
    assert pair_horizons(opt_b, opt_w) == [12]
    xb, wb = pack(opt_b, 12, True, horizons=[12])
    assert wb.sum() == 12 and np.all(xb[0, 4:] == xb[0, 4])  # steps 5-12 are its last state
    # Beside fixed segments of N = 20, an option's pair is compared over 20 steps.
    assert pair_horizons([_seg(5, True), _seg(20, None)], [_seg(9, True), _seg(20, None)]) == [20, 20]
    # An option that ended its episode without termination (the time limit) is not held there.
    cut = _seg(5, False)
    cut.truncated = True
    assert pack([cut], 12, True, horizons=[12])[1].sum() == 5


def test_an_options_end_is_stored_exported_and_imported_with_its_segment(
    trained: Workspace, tmp_path: Path
) -> None:
    import shutil

    from core.feedback.demonstration import DemoSession
    from core.feedback.previews import parse_menu
    from core.learn.reward_model import RewardConfig, train_reward_model
    from core.store.comparisons import export_comparisons, import_comparisons, list_comparisons, load_segment

    _option_primitive(trained, "reach", GoalEnd(0.5, 2, 60), seed=1)
    _option_primitive(trained, "fixed", None, seed=2)
    copy = tmp_path / "copy"
    shutil.copytree(trained.root, copy)  # before any comparison: the import's target
    session = DemoSession(trained, parse_menu(trained, "reach,fixed"), segment=12, seed=5)
    shown = []
    try:
        for k in (0, 1, 0, 1, 0, 1, 0, 1, 0, 1, 0, 1):
            if session.done:
                break
            shown.append([seg.at_goal for seg in session.previews()])
            session.choose(k)
        session.stop()
    finally:
        session.close()
    comps = list_comparisons(trained)
    stored = {
        c.id: (load_segment(trained, c.better).at_goal, load_segment(trained, c.worse).at_goal) for c in comps
    }
    assert [sorted(map(str, pair)) for pair in stored.values()] == [
        sorted(map(str, s)) for s in shown[: len(comps)]
    ]
    out = tmp_path / "c.jsonl"
    assert export_comparisons(trained, out) == (len(comps), 0)
    with Workspace.open(copy) as other:
        assert import_comparisons(other, out) == len(comps)
        again = [
            (load_segment(other, c.better).at_goal, load_segment(other, c.worse).at_goal)
            for c in list_comparisons(other)
        ]
    assert again == list(stored.values())
    bad = tmp_path / "bad.jsonl"
    line = json.loads(out.read_text().splitlines()[0])
    line["better"]["at_goal"] = 1
    bad.write_text(json.dumps(line) + "\n")
    with Workspace.open(copy) as other, pytest.raises(PrimerError, match="'at_goal' must be true, false"):
        import_comparisons(other, bad)
    # The same pair saying otherwise of how a run ended: refused, not dropped as a copy.
    line = json.loads(out.read_text().splitlines()[0])
    option_side = "better" if "at_goal" in line["better"] else "worse"
    line[option_side]["at_goal"] = not line[option_side]["at_goal"]
    bad.write_text(json.dumps(line) + "\n")
    with Workspace.open(copy) as other, pytest.raises(PrimerError, match="another end of an option's run"):
        import_comparisons(other, bad)
    if len(comps) >= 10:  # a reward model fits on them, pairs of different lengths included
        info = train_reward_model(trained, "r", RewardConfig(epochs=2, members=2))
        assert info.metrics["n_train"] > 0


def test_a_menu_runs_every_goal_primitive_as_an_option_and_keeps_the_rule(
    trained: Workspace, run_cli: Run
) -> None:
    from core.feedback.demonstration import DemoSession, verify_demo
    from core.feedback.previews import parse_menu
    from core.store.demonstrations import MenuItem, get_demo

    _option_primitive(trained, "a", None, seed=1)
    _option_primitive(trained, "b", GoalEnd(0.6, 2, 30), seed=2)
    assert [m.ends for m in parse_menu(trained, "a,b,repeat:0")] == [None, GoalEnd(0.6, 2, 30), None]
    rule = GoalEnd(0.5, 1, 25)
    menu = parse_menu(trained, "a,b", rule)  # the menu's rule for both, b's own set aside
    assert [m.ends for m in menu] == [rule, rule]
    _cloned_primitive(trained, "c")
    with pytest.raises(PrimerError, match="'c' is not a goal's primitive"):
        parse_menu(trained, "a,c", rule)
    session = DemoSession(trained, menu, segment=10, seed=9)
    try:
        for _ in range(3):
            if session.done:
                break
            segs = session.previews()
            assert all(s.at_goal is not None and len(s.actions) <= 25 for s in segs)
            session.choose(0)
        session.stop()
    finally:
        session.close()
    assert [m.ends for m in get_demo(trained, session.id).menu] == [rule, rule]  # stored with it
    assert verify_demo(trained, session.id) == []
    with pytest.raises(PrimerError, match="end is malformed"):
        MenuItem.from_json({"kind": "primitive", "name": "a", "action": 0, "ends": {"prob": 2}})
    code, out, err = run_cli(
        "demo",
        "--scripted",
        "lunarlander:land",
        "--primitives",
        "a,b",
        "--episodes",
        "1",
        "--segment",
        "10",
        "--ends-at-goal",
        "--end-max",
        "25",
        "--json",
    )
    assert code == 0, err
    assert json.loads(out)["episodes"] == 1
    code, _, err = run_cli(
        "demo", "--scripted", "lunarlander:land", "--primitives", "a,repeat:0", "--end-max", "5"
    )
    assert code == 2 and "add --ends-at-goal" in err


def test_items_that_took_the_same_steps_make_no_comparison(trained: Workspace, tmp_path: Path) -> None:
    from core.feedback.demonstration import DemoSession
    from core.feedback.previews import parse_menu
    from core.store.comparisons import export_comparisons, list_comparisons

    session = DemoSession(trained, parse_menu(trained, "repeat:0,repeat:1,repeat:2"), segment=5, seed=3)
    try:
        previews = session.previews()
        previews[1] = previews[0]  # as two items that happened to take the very same steps
        session.current = previews
        session.choose(0)
        session.stop()
    finally:
        session.close()
    comps = list_comparisons(trained, demo_id=session.id)
    assert [c.worse_label for c in comps] == ["repeat:2"]  # the twin was not rejected
    assert export_comparisons(trained, tmp_path / "c.jsonl") == (1, 0)


def test_a_changed_end_of_a_stored_run_is_found(trained: Workspace, run_cli: Run) -> None:
    from core.feedback.demonstration import DemoSession, verify_demo
    from core.feedback.previews import parse_menu
    from core.store.workspace import read_npz, write_npz_atomic

    _option_primitive(trained, "reach", GoalEnd(0.5, 2, 60), seed=1)
    session = DemoSession(trained, parse_menu(trained, "reach,repeat:0"), segment=8, seed=5)
    try:
        session.previews()
        session.choose(1)
        session.stop()
    finally:
        session.close()
    path = trained.path(f"demos/{session.id}/0000.npz")
    arrays = dict(read_npz(path))
    flipped = arrays | {"o0_at_goal": np.asarray(1 - int(arrays["o0_at_goal"]), dtype=np.int8)}
    write_npz_atomic(path, flipped)  # its checksum made again: only a replay can tell
    assert any("stored as" in p for p in verify_demo(trained, session.id))
    write_npz_atomic(path, arrays | {"o1_at_goal": np.asarray(1, dtype=np.int8)})  # a fixed item's
    assert any("a fixed run" in p for p in verify_demo(trained, session.id))
    write_npz_atomic(path, arrays | {"o0_at_goal": np.asarray(2, dtype=np.int8)})
    code, out, _ = run_cli("doctor")
    assert code != 0 and "o0_at_goal" in out and "0 or 1" in out, out
