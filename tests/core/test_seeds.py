"""Every seed is drawn from its own range: data never follows stored evaluation episodes into the
evaluation seeds, an explicit seed outside the data range is refused, and nothing labels,
suggests or demonstrates on an evaluation episode."""

import pytest

from core.common.errors import PrimerError
from core.common.seeds import (
    DATA,
    EVAL_SEED_BASE,
    EVALUATION,
    FEEDBACK_SEED_BASE,
    JUDGE_SEED_BASE,
    OVERFLOW_SEED_BASE,
    VALIDATION_SEED_BASE,
    dagger_seed,
    feedback_seed,
    first_feedback_seed,
    judge_seed,
    training_seed,
)
from core.feedback.demonstration import DemoSession
from core.feedback.previews import parse_menu
from core.store.episodes import list_episodes, record, reserve_seeds
from core.store.goals import get_goal
from core.store.labels import set_labels, unlabelled_steps
from core.store.workspace import Workspace
from tests.core.hostile import Run


def test_stored_evaluation_episodes_are_never_followed(ws: Workspace, run_cli: Run) -> None:
    (played,) = record(ws, 1, seed=EVAL_SEED_BASE, source="eval")
    assert played.is_evaluation
    assert reserve_seeds(ws, 3) in DATA
    code, _, err = run_cli("record", "--episodes", "2")
    assert code == 0, err
    fresh = [e for e in list_episodes(ws) if not e.is_evaluation]
    assert all(e.seed in DATA for e in fresh)
    assert max(e.seed for e in fresh) < DATA.stop


@pytest.mark.parametrize("seed", [EVAL_SEED_BASE, VALIDATION_SEED_BASE + 3, DATA.stop, 4294967295])
def test_an_explicit_seed_outside_the_data_range_is_refused(run_cli: Run, seed: int) -> None:
    before = len(list_episodes_of(run_cli))
    code, _, err = run_cli("record", "--episodes", "1", "--seed", str(seed))
    assert code == 2 and "data seed" in err and "Traceback" not in err
    assert len(list_episodes_of(run_cli)) == before


def test_a_range_that_runs_past_the_data_seeds_is_refused(run_cli: Run) -> None:
    code, _, err = run_cli("record", "--episodes", "3", "--seed", str(DATA.stop - 2))
    assert code == 2 and "data seed" in err


def list_episodes_of(run_cli: Run) -> list[object]:
    import json

    code, out, _ = run_cli("episodes", "--json")
    assert code == 0
    return list(json.loads(out))


def test_nothing_labels_or_demonstrates_on_an_evaluation_episode(ws: Workspace) -> None:
    (played,) = record(ws, 1, seed=EVAL_SEED_BASE + 7, source="eval")
    with pytest.raises(PrimerError, match="evaluation episode"):
        set_labels(ws, "stable", played.id, [3], True)
    offered = {episode for episode, _, _ in unlabelled_steps(ws, get_goal(ws, "stable"))}
    assert played.id not in offered and offered
    menu = parse_menu(ws, "repeat:0,repeat:2")
    with pytest.raises(PrimerError, match="evaluation episode"):
        DemoSession(ws, menu, start=(played.id, 2))
    with pytest.raises(PrimerError, match="data seed"):
        DemoSession(ws, menu, seed=EVAL_SEED_BASE + 1)


def test_demonstrations_side_by_side_never_share_a_seed(ws: Workspace) -> None:
    """Each demonstration claims its seed when it starts, not when its episode is saved: two
    open at once (two apps, or two scripted runs) would otherwise demonstrate one start twice."""
    menu = parse_menu(ws, "repeat:0,repeat:2")
    first, second = DemoSession(ws, menu), DemoSession(ws, menu)
    try:
        assert first.seed != second.seed and first.seed in DATA and second.seed in DATA
        assert reserve_seeds(ws, 1) > max(first.seed, second.seed)
    finally:
        first.close()
        second.close()


def test_the_evaluation_view_records_on_evaluation_seeds_only(ws: Workspace) -> None:
    with pytest.raises(PrimerError, match="evaluation seeds"):
        record(ws, 1, seed=5, source="eval")
    with pytest.raises(PrimerError, match="data seed"):
        record(ws, 1, seed=EVAL_SEED_BASE)


def test_derived_streams_stay_in_their_ranges() -> None:
    # The figures' own seeds keep their old values ...
    assert training_seed(0) == 500_000 and training_seed(7) == 507_000
    assert feedback_seed(2, 3) == FEEDBACK_SEED_BASE + 3_200
    assert judge_seed(3, 8) == JUDGE_SEED_BASE + 24
    # ... and large PPO seeds, rounds or draws go far above every range, never into validation
    # or evaluation.
    for seed in (0, 99, 100, 249, 250, 10**6, 2**32 - 1):
        for s in (
            training_seed(seed),
            feedback_seed(seed, 40),
            first_feedback_seed(seed),
            dagger_seed(seed, 4),
        ):
            assert s < VALIDATION_SEED_BASE or s >= OVERFLOW_SEED_BASE
            assert s not in EVALUATION
    assert judge_seed(10**6, 8) >= OVERFLOW_SEED_BASE


def test_seeds_recorded_again_store_no_copy(ws: Workspace) -> None:
    """`record --seed S` over seeds that hold the same episodes already: none stored twice (an
    imported copy is refused the same way), the ids said."""
    first = record(ws, 2, seed=4000)
    already: list[int] = []
    again = record(ws, 3, seed=4000, already=already)
    assert already == [e.id for e in first] and [e.seed for e in again] == [4002]
