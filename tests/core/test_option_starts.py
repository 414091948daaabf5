"""A curriculum of goals: a goal primitive trained from where an earlier option ends at its goal."""

import dataclasses
import json
from collections.abc import Callable

import numpy as np
import pytest

from core.common.errors import PrimerError
from core.envs.env import make_env
from core.jobs import wait_job
from core.jobs.kinds.goal_primitive import submit_goal_primitive
from core.learn.goal_options import option_of
from core.learn.option_chain import chain_of
from core.learn.option_starts import option_end_starts
from core.learn.primitive_config import GoalConfig
from core.learn.primitives import get_primitive
from core.store.option_ends import GoalEnd
from core.store.replay import env_action
from core.store.workspace import Workspace
from tests.core.ppo_helpers import ppo_spec, start

Run = Callable[..., tuple[int, str, str]]
EASY = GoalEnd(0.5, 1, 100)  # a tiny policy on `stable` ends there within a few steps


def option(ws: Workspace, name: str = "first") -> None:
    """A tiny goal primitive `name` on `stable` that ends at its goal by `EASY`."""
    job = wait_job(ws, start(ws, dataclasses.replace(ppo_spec(ws, name, 512), ends=EASY)).id)
    assert job.state == "done", job.error


def test_the_starts_are_where_the_option_ended_at_its_goal_replayed_exactly(trained: Workspace) -> None:
    option(trained)
    starts = option_end_starts(trained, "first", 12, 500_500)
    assert 0 < len(starts) <= 12
    assert len({s.seed for s in starts}) == len(starts)  # one a run at most
    opt = option_of(trained, "first")
    assert opt is not None
    env = make_env(trained.env_id, trained.env_kwargs)
    for s in starts[:4]:  # replaying the prefix reaches a state where the goal holds
        obs, _ = env.reset(seed=s.seed)
        for a in s.actions:
            before = obs
            obs, _, term, trunc, _ = env.step(env_action(np.asarray(a)))
            assert not (term or trunc)
        assert opt.prob(before, s.actions[-1], obs) >= EASY.prob
    again = option_end_starts(trained, "first", 12, 500_500)  # the same seeds, the same starts
    assert [(s.seed, s.actions.tolist()) for s in again] == [(s.seed, s.actions.tolist()) for s in starts]


def test_a_primitive_trained_after_an_option_stores_it(trained: Workspace) -> None:
    option(trained)
    spec = dataclasses.replace(ppo_spec(trained, "second", 512), after="first", after_share=0.75)
    job = wait_job(trained, submit_goal_primitive(trained, spec).id)
    assert job.state == "done", job.error
    config = get_primitive(trained, "second").config
    assert isinstance(config, GoalConfig) and (config.after, config.after_share) == ("first", 0.75)
    plain = get_primitive(trained, "first").config
    assert isinstance(plain, GoalConfig) and (plain.after, plain.after_share) == (None, None)


def test_starting_after_a_primitive_that_cannot_end_there_is_refused(trained: Workspace) -> None:
    job = wait_job(trained, start(trained, ppo_spec(trained, "fixed", 256)).id)
    assert job.state == "done", job.error
    with pytest.raises(PrimerError, match="fixed number of steps"):
        submit_goal_primitive(trained, dataclasses.replace(ppo_spec(trained, "next", 256), after="fixed"))
    with pytest.raises(PrimerError, match="fixed number of steps"):
        option_end_starts(trained, "fixed", 4, 500_500)
    with pytest.raises(PrimerError, match="no primitive"):
        submit_goal_primitive(trained, dataclasses.replace(ppo_spec(trained, "next", 256), after="nope"))
    with pytest.raises(PrimerError, match="where it ends itself"):
        dataclasses.replace(ppo_spec(trained, "next", 256), after="next")
    with pytest.raises(PrimerError, match="after_share"):
        dataclasses.replace(ppo_spec(trained, "next", 256), after="fixed", after_share=1.5)


def test_an_option_that_never_ends_at_its_goal_gives_nowhere_to_start(trained: Workspace) -> None:
    never = GoalEnd(0.99, 100, 100)  # a tiny policy holds `stable` 100 steps at 0.99: never
    job = wait_job(
        trained, start(trained, dataclasses.replace(ppo_spec(trained, "never", 256), ends=never)).id
    )
    assert job.state == "done", job.error
    with pytest.raises(PrimerError, match="did not end at its goal in any of 3 runs"):
        option_end_starts(trained, "never", 3, 500_500)


def test_the_cli_trains_after_an_option_and_refuses_what_does_not_apply(
    trained: Workspace, run_cli: Run
) -> None:
    option(trained)
    tiny = ("--steps", "512", "--candidates", "1", "--n-envs", "2", "--n-steps", "256")
    code, out, err = run_cli(
        "train-primitive", "second", "--goal", "stable", *tiny, "--after", "first", "--wait", "--json"
    )
    assert code == 0, err
    assert json.loads(out)["config"]["after"] == "first"
    for flags, said in (
        (("--goal", "stable", "--after-share", "0.5"), "give --after"),
        (("--reward", "r", "--after", "first"), "only a goal's primitive"),
        (("--goal", "stable", "--over", "first", "--after", "first"), "only a goal's primitive"),
    ):
        code, _, err = run_cli("train-primitive", "third", *flags, "--steps", "512")
        assert code == 2 and said in err and "Traceback" not in err


def test_a_chain_runs_each_option_from_where_the_one_before_ended(trained: Workspace) -> None:
    from core.learn.option_chain import ChainPolicy, chain_of, chain_runs
    from core.store.episodes import list_episodes, record

    option(trained)
    spec = dataclasses.replace(ppo_spec(trained, "second", 512), after="first", ends=EASY)
    assert wait_job(trained, submit_goal_primitive(trained, spec).id).state == "done"
    assert chain_of(trained, "second") == ["first", "second"]
    starts = option_end_starts(trained, "second", 8, 500_500)  # first, then second, each to its goal
    alone = option_end_starts(trained, "first", 8, 500_500)
    by_seed = {s.seed: len(s.actions) for s in alone}
    assert starts and all(len(s.actions) > by_seed[s.seed] for s in starts)
    policy = ChainPolicy(chain_runs(trained, ["first", "second"]))
    (ep,) = record(trained, 1, seed=42, policy=policy)
    assert ep.policy == "first+second" == policy.name
    assert policy.stage == 1  # the first ended at its goal, the second ran to the episode's end
    assert [e.id for e in list_episodes(trained) if e.policy == "first+second"] == [ep.id]


def test_a_stored_after_is_checked_where_it_is_read(trained: Workspace, run_cli: Run) -> None:
    """A name no primitive could have, a chain that leads back to itself: said by the listing
    and by `primer doctor`, not only when a primitive is trained after it."""
    option(trained)
    spec = dataclasses.replace(ppo_spec(trained, "second", 256), after="first", ends=EASY)
    assert wait_job(trained, submit_goal_primitive(trained, spec).id).state == "done"
    with trained.transaction() as db:
        db.execute(
            "UPDATE primitives SET config = json_set(config, '$.after', 'second') WHERE name = 'first'"
        )
    code, out, _ = run_cli("doctor")
    assert code == 1 and "comes back to itself" in out, out
    with trained.transaction() as db:
        db.execute(
            "UPDATE primitives SET config = json_set(config, '$.after', ?) WHERE name = 'first'",
            ("../" + "x" * 9000,),
        )
    code, out, err = run_cli("primitives")
    assert code == 1 and [line.split()[0] for line in out.splitlines()[1:]] == ["second"]  # the rest listed
    assert "must start with a letter" in err and len(err) < 600  # the name cut short, not echoed whole


def test_a_share_of_none_and_a_chain_too_long_are_refused(
    trained: Workspace, monkeypatch: pytest.MonkeyPatch
) -> None:
    import core.jobs.kinds.goal_primitive as kind

    with pytest.raises(PrimerError, match="at 0 none would start there"):
        dataclasses.replace(ppo_spec(trained, "n", 256), after="first", after_share=0.0)
    option(trained)
    monkeypatch.setattr(kind, "MAX_CHAIN", 1)
    with pytest.raises(PrimerError, match="a curriculum holds at most 1"):
        submit_goal_primitive(trained, dataclasses.replace(ppo_spec(trained, "n", 256), after="first"))


def test_collecting_the_starts_stops_when_asked(trained: Workspace) -> None:
    option(trained)
    asked = iter([False, False, True])
    assert option_end_starts(trained, "first", 50, 500_500, stop=lambda: next(asked)) is None


def test_a_broken_stored_chain_names_the_primitive_and_field_it_came_from(demo_ws: Workspace) -> None:
    """The name of a missing or impossible link came from a row, not from the person: the
    refusal says whose `after` it is."""
    with demo_ws.transaction() as db:
        for name, after in (("p2", "nope"), ("p1", "../../etc"), ("p3", "p1")):
            db.execute(
                "UPDATE primitives SET config = json_set(config, '$.after', ?) WHERE name = ?", (after, name)
            )
    for name, said in (
        ("p2", "'p2' is stored as trained after 'nope', and no primitive 'nope'"),
        ("p1", "primitive 'p1': its config: after: primitive name '../../etc'"),
        ("p3", "'p3' is stored as trained after 'p1', and primitive 'p1': its config: after:"),
    ):
        with pytest.raises(PrimerError) as err:
            chain_of(demo_ws, name)
        assert str(err.value).startswith(said), err.value
