import json
from collections.abc import Callable

import numpy as np
import pytest

from core.common.errors import PrimerError
from core.feedback import autolabel
from core.feedback.autolabel import label_auto, label_suggested
from core.feedback.suggest import QUICK, suggest, unlabelled_frames
from core.learn.discriminator import (
    ensemble_probs,
    fit_ensemble,
    labelled_dataset,
    mask_features,
)
from core.store.episodes import load_rollout
from core.store.goals import get_goal, goal_ignore, set_goal_settings
from core.store.labels import list_labels
from core.store.presets import load_preset
from core.store.workspace import Workspace

Run = Callable[..., tuple[int, str, str]]


def test_suggestions_ignore_what_the_goal_ignores(ws: Workspace) -> None:
    label_auto(ws, "stable", "lunarlander:stable", 60, seed=0)
    assert goal_ignore(ws, "stable") == ()
    with pytest.raises(PrimerError, match="nope"):
        goal_ignore(ws, "nope")
    set_goal_settings(ws, "stable", ignore=(1, 0))
    assert goal_ignore(ws, "stable") == (0, 1)
    x, y, _ = labelled_dataset(ws, get_goal(ws, "stable"))
    members, _ = fit_ensemble(mask_features(x, (0, 1)), y, QUICK)
    picks = suggest(ws, "stable", 10, members=members, explore=0.0)
    refs, feats = unlabelled_frames(ws, "stable")
    where = {(int(e), int(s)): i for i, (e, s) in enumerate(refs)}
    p = ensemble_probs(members, mask_features(feats, (0, 1))).mean(axis=0)
    assert np.allclose(
        [s.probability for s in picks], [p[where[(s.episode, s.step)]] for s in picks], atol=1e-6
    )


def test_label_suggested_starts_random_then_follows_suggestions(
    ws: Workspace, monkeypatch: pytest.MonkeyPatch
) -> None:
    counts = label_suggested(ws, "stable", "lunarlander:stable", 50, seed=0, start=20, per_round=15)
    assert counts["total"] == 50 and counts["positive"] + counts["negative"] == 50
    assert counts["rounds"] >= 2  # 20 random, then rounds of up to 15 suggested (spread over episodes)
    pred = load_preset("lunarlander:stable")
    labs = list_labels(ws, "stable")
    assert len(labs) == 50
    for lab in labs:
        assert bool(pred.holds(load_rollout(ws, lab.episode).observations[lab.step])[0]) == lab.positive
        assert lab.source == "preset:lunarlander:stable"
    # Resumed past its random start, it goes straight to suggestions.
    monkeypatch.setattr(autolabel, "label_auto", None)
    more = label_suggested(ws, "stable", "lunarlander:stable", 10, seed=0, start=20, per_round=10)
    assert more["rounds"] >= 1 and len(list_labels(ws, "stable")) == 60


def test_label_auto_suggested_via_cli(run_cli: Run) -> None:
    code, out, err = run_cli(
        "label-auto", "stable", "--preset", "lunarlander:stable", "--count", "30",
        "--suggested", "--start", "20", "--per-round", "10", "--json",
    )  # fmt: skip
    assert code == 0, err
    assert json.loads(out)["total"] == 30 and json.loads(out)["rounds"] == 1
    code, out, err = run_cli(
        "label-auto", "off", "--preset", "lunarlander:off", "--count", "30",
        "--suggested", "--episodes", "2:3", "--json",
    )  # fmt: skip
    assert code == 0, err
    assert json.loads(out)["total"] == 30


def test_suggestions_stay_in_the_episodes_asked_for(ws: Workspace) -> None:
    label_suggested(ws, "stable", "lunarlander:stable", 40, seed=0, start=20, per_round=10, episodes=[2, 3])
    labs = list_labels(ws, "stable")
    assert len(labs) == 40 and {lab.episode for lab in labs} <= {2, 3}


def test_label_auto_ignore_is_for_suggested_frames(run_cli: Run) -> None:
    code, _, err = run_cli(
        "label-auto", "stable", "--preset", "lunarlander:stable", "--count", "4", "--ignore", "0", "--random"
    )
    assert code == 2 and "random frames do not depend on a model" in err
    code, _, err = run_cli(
        "label-auto",
        "stable",
        "--preset",
        "lunarlander:stable",
        "--count",
        "4",
        "--suggested",
        "--ignore",
        "x",
    )
    assert code == 2 and "indices" in err
