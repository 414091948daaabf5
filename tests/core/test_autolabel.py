import numpy as np
import pytest

from core.common.errors import PrimerError
from core.feedback.autolabel import label_auto, label_suggested
from core.store.effort import KEYSTROKES, SECONDS, effort_summary, log_effort
from core.store.episodes import get_episode, load_rollout
from core.store.goals import get_goal, labelable_steps
from core.store.labels import list_labels, set_labels
from core.store.presets import load_preset
from core.store.workspace import Workspace


def test_labels_follow_the_predicate_balanced(ws: Workspace) -> None:
    counts = label_auto(ws, "stable", "lunarlander:stable", 60, seed=1)
    assert counts == {"positive": 30, "negative": 30, "total": 60, "new": 60}
    pred = load_preset("lunarlander:stable")
    for lab in list_labels(ws, "stable"):
        o = load_rollout(ws, lab.episode).observations[lab.step]
        assert bool(pred.holds(o)[0]) == lab.positive
        assert lab.source == "preset:lunarlander:stable"
    assert get_goal(ws, "stable").preset == "lunarlander:stable"


def test_unbalanced_frames_come_as_the_classes_are_found(ws: Workspace) -> None:
    """A uniform sample keeps each class's share of the frames (`stable` is rare in random
    episodes), where a balanced one makes it half."""
    pred = load_preset("lunarlander:stable")
    frames = np.concatenate(
        [load_rollout(ws, int(r[0])).observations for r in ws.query("SELECT id FROM episodes")]
    )
    share = float(pred.holds(frames).mean())
    assert share < 0.3  # the test needs a rare class
    counts = label_auto(ws, "stable", "lunarlander:stable", 200, seed=3, balanced=False)
    assert counts["total"] == 200 and counts["positive"] < 200 * (share + 0.1), (counts, share)
    for lab in list_labels(ws, "stable"):
        assert bool(pred.holds(load_rollout(ws, lab.episode).observations[lab.step])[0]) == lab.positive


def test_never_relabels_and_tops_up_the_rarer_class(ws: Workspace) -> None:
    set_labels(ws, "stable", 1, [0, 1, 2], True)
    label_auto(ws, "stable", "lunarlander:stable", 50)
    labs = list_labels(ws, "stable")
    assert len(labs) == 53
    assert [lab.source for lab in labs if lab.episode == 1 and lab.step < 3] == ["person"] * 3
    total_frames = int(ws.query("SELECT SUM(length + 1) FROM episodes")[0][0])
    counts = label_auto(ws, "stable", "lunarlander:stable", 10**6)
    assert counts["total"] == total_frames - 53
    with pytest.raises(PrimerError, match="no unlabelled frames"):
        label_auto(ws, "stable", "lunarlander:stable", 1)


def test_action_goals_need_action_features(ws: Workspace) -> None:
    with pytest.raises(PrimerError, match="--features obs\\+action"):
        label_auto(ws, "stable", "lunarlander:off", 10)
    label_auto(ws, "off", "lunarlander:off", 20)
    for lab in list_labels(ws, "off"):
        assert lab.positive == (int(load_rollout(ws, lab.episode).actions[lab.step]) == 0)


def test_effort_counts_people_not_presets(ws: Workspace) -> None:
    label_auto(ws, "stable", "lunarlander:stable", 10)
    set_labels(ws, "off", 2, [0, 1], False)
    log_effort(ws, SECONDS, 12.5, context="label")
    log_effort(ws, KEYSTROKES, 7, context="label")
    log_effort(ws, SECONDS, 0.0)
    s = effort_summary(ws)
    assert s["human_labels"] == 2
    assert s["labels"]["stable"] == {"preset:lunarlander:stable": 10}
    assert s["seconds"] == {"label": 12.5} and s["keystrokes"] == {"label": 7.0}
    assert np.isclose(sum(s["seconds"].values()), 12.5)


def test_asking_for_more_than_there_is_labels_everything_and_says_so(ws: Workspace) -> None:
    frames = len(labelable_steps(get_goal(ws, "stable"), get_episode(ws, 1).length))
    counts = label_suggested(
        ws, "stable", "lunarlander:stable", 10**9, episodes=[1], start=100, per_round=200
    )
    assert counts["total"] == frames and len(list_labels(ws, "stable")) == frames
