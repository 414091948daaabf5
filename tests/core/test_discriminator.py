import json
from dataclasses import replace

import numpy as np
import pytest

from core.common.errors import PrimerError
from core.feedback.autolabel import label_auto
from core.learn.discriminator import (
    DiscriminatorConfig,
    classification_metrics,
    list_discriminators,
    load_discriminator,
    score_episode,
    stratified_split,
    train_discriminator,
)
from core.learn.features import goal_features
from core.store.episodes import load_rollout
from core.store.labels import set_labels
from core.store.workspace import Workspace

FAST = DiscriminatorConfig(max_epochs=60, patience=15)


def test_features_one_hot_actions() -> None:
    obs = np.zeros((3, 2), np.float32)
    f = goal_features("obs+action", obs, np.array([0, 3, 1]), 4)
    assert f.shape == (3, 6) and f[1, 2 + 3] == 1 and f[1].sum() == 1
    assert goal_features("obs", obs, None, 4).shape == (3, 2)


def test_stratified_split_keeps_both_classes() -> None:
    y = np.array([1.0] * 10 + [0.0] * 30)
    rest, held = stratified_split(y, 0.2, np.random.default_rng(0))
    assert len(set(rest) & set(held)) == 0 and len(rest) + len(held) == 40
    assert y[held].sum() == 2 and (y[held] == 0).sum() == 6


def test_metrics() -> None:
    m = classification_metrics(np.array([0.9, 0.8, 0.2, 0.6]), np.array([1.0, 1.0, 0.0, 0.0]))
    assert m["accuracy"] == 0.75 and m["precision"] == pytest.approx(2 / 3) and m["recall"] == 1.0
    assert 0 <= m["brier"] <= 1 and 0 <= m["ece"] <= 1


def test_train_save_load_score(ws: Workspace) -> None:
    label_auto(ws, "stable", "lunarlander:stable", 200, seed=0)
    info = train_discriminator(ws, "stable", FAST)
    assert info.version == 1 and info.metrics["accuracy"] > 0.8
    assert {"accuracy", "precision", "recall", "brier", "ece"} <= set(info.metrics)
    files = {p.name for p in ws.path(info.path).iterdir()}
    assert {"model.safetensors", "spec.json", "config.json", "metrics.json"} <= files
    assert json.loads((ws.path(info.path) / "config.json").read_text())["members"] == 3
    again = train_discriminator(ws, "stable", FAST)
    assert again.version == 2 and [d.version for d in list_discriminators(ws)] == [1, 2]
    disc = load_discriminator(ws, "stable")
    ro = load_rollout(ws, 1)
    p = score_episode(ws, "stable", 1)
    assert p.shape == (ro.length + 1,) and np.all((p >= 0) & (p <= 1))
    assert np.allclose(disc.prob(ro.observations), p)


def test_action_goal_scores_actions(ws: Workspace) -> None:
    label_auto(ws, "off", "lunarlander:off", 120, seed=0)
    info = train_discriminator(ws, "off", FAST)
    assert info.metrics["accuracy"] >= 0.95
    ro = load_rollout(ws, 2)
    p = score_episode(ws, "off", 2)
    assert p.shape == (ro.length,)
    assert np.mean((p > 0.5) == (ro.actions == 0)) > 0.95


def test_too_few_or_one_class_is_a_clear_error(ws: Workspace) -> None:
    with pytest.raises(PrimerError, match="has 0 labels"):
        train_discriminator(ws, "stable", FAST)
    set_labels(ws, "stable", 1, list(range(20)), True)
    with pytest.raises(PrimerError, match="20 positive and 0 negative"):
        train_discriminator(ws, "stable", FAST)
    with pytest.raises(PrimerError, match="has no discriminator yet"):
        load_discriminator(ws, "stable")


def test_probability_decays_outside_the_labelled_range(ws: Workspace) -> None:
    label_auto(ws, "stable", "lunarlander:stable", 200, seed=0)
    train_discriminator(ws, "stable", FAST)
    disc = load_discriminator(ws, "stable")
    level = np.zeros((1, 8), np.float32)
    level[0, 1] = 1.0  # hovering level and still at mid height: labelled states look like this
    high = level.copy()
    high[0, 1] = 8.0  # far above anything recorded
    assert disc.support is not None
    assert disc.support.outside(disc.featurize(level))[0] == 0.0
    assert disc.support.outside(disc.featurize(high))[0] > 3
    assert disc.prob(high)[0] < 1e-6
    raw = ensemble_probs_for(disc, level)
    assert disc.prob(level)[0] == pytest.approx(raw)


def test_support_of_positives_is_the_range_of_the_frames_labelled_yes(ws: Workspace, run_cli: object) -> None:
    from core.learn.discriminator import labelled_dataset
    from core.store.goals import get_goal

    label_auto(ws, "stable", "lunarlander:stable", 200, seed=0)
    code, _out, err = run_cli("train-discriminator", "stable", "--support-of", "positives", "--json")  # type: ignore[operator]
    assert code == 0, err
    disc = load_discriminator(ws, "stable")
    x, y, _ = labelled_dataset(ws, get_goal(ws, "stable"))
    x = disc.featurize(x)  # labelled rows are observations here: the goal's features are obs
    assert disc.support is not None and 0 < y.sum() < len(y)
    assert np.allclose(disc.support.lo, x[y == 1].min(0)) and np.allclose(disc.support.hi, x[y == 1].max(0))
    everything = x.max(0) - x.min(0)
    assert (disc.support.hi - disc.support.lo <= everything + 1e-6).all()
    assert ((disc.support.hi - disc.support.lo) < everything - 1e-3).any()  # narrower somewhere
    assert json.loads(_out)["config"]["support_of"] == "positives"
    code, _, err = run_cli("train-discriminator", "stable", "--support-of", "negatives")  # type: ignore[operator]
    assert code == 2 and "labels" in err and "positives" in err
    code, out, err = run_cli("train-discriminator", "stable", "--support-margin", "0.25", "--json")  # type: ignore[operator]
    assert code == 0 and json.loads(out)["config"]["support_margin"] == 0.25, err
    for bad in ("-1", "11"):
        code, _, err = run_cli("train-discriminator", "stable", "--support-margin", bad)  # type: ignore[operator]
        assert code == 2 and "support_margin must be a number from 0 to 10" in err, err
    code, _, err = run_cli("train-discriminator", "stable", "--support-margin", "nan")  # type: ignore[operator]
    assert code == 2 and "invalid number value: 'nan'" in err, err
    with pytest.raises(PrimerError, match="support_of"):
        DiscriminatorConfig(max_epochs=5, support_of="all")


def ensemble_probs_for(disc: object, x: np.ndarray) -> float:
    from core.learn.discriminator import ensemble_probs

    return float(ensemble_probs(disc.members, x).mean())  # type: ignore[attr-defined]


def test_ignored_components_do_not_matter(ws: Workspace, run_cli: object) -> None:
    label_auto(ws, "stable", "lunarlander:stable", 150, seed=0)
    code, _out, err = run_cli("train-discriminator", "stable", "--ignore", "0", "--json")  # type: ignore[operator]
    assert code == 0, err
    disc = load_discriminator(ws, "stable")
    assert disc.ignore == (0,)
    obs = load_rollout(ws, 1).observations
    moved = obs.copy()
    moved[:, 0] += 0.7
    assert np.allclose(disc.prob(obs), disc.prob(moved))
    code, _, err = run_cli("train-discriminator", "stable", "--ignore", "9")  # type: ignore[operator]
    assert code == 2 and "0..7" in err


def test_a_discriminator_is_stale_once_its_goals_labels_change(ws: Workspace) -> None:
    from core.learn.discriminator import is_stale
    from core.store.labels import list_labels, set_labels

    label_auto(ws, "stable", "lunarlander:stable", 60, seed=0)
    info = train_discriminator(ws, "stable", FAST)
    assert not is_stale(ws, info)
    lab = list_labels(ws, "stable")[0]
    set_labels(ws, "stable", lab.episode, [lab.step], not lab.positive)  # counts change
    assert is_stale(ws, info)
    set_labels(ws, "stable", lab.episode, [lab.step], lab.positive)  # the counts are back
    assert is_stale(ws, info)  # but the label was written after the training
    assert not is_stale(ws, train_discriminator(ws, "stable", FAST))


def test_a_reward_temperature_pays_more_deep_inside_the_goal(ws: Workspace) -> None:
    label_auto(ws, "stable", "lunarlander:stable", 200, seed=0)
    train_discriminator(ws, "stable", FAST)
    disc = load_discriminator(ws, "stable")
    obs = np.concatenate([load_rollout(ws, e).observations for e in range(1, 7)])
    calibrated = disc.score(obs)
    assert np.allclose(calibrated, disc.prob(obs))
    disc.temperature = 4.0
    soft = disc.score(obs)
    # Pulled towards one half: less where the goal is sure, more where it is sure it is not
    # (inside the labelled range; outside it the support decay scales both alike).
    assert disc.support is not None
    inside = disc.support.keep(disc.featurize(obs)) == 1.0
    sure, unsure = inside & (calibrated > 0.9), inside & (calibrated < 0.1)
    assert sure.any() and unsure.any()
    assert np.all(soft[sure] < calibrated[sure]) and np.all(soft[unsure] > calibrated[unsure])
    assert np.allclose(disc.prob(obs), calibrated)  # prob stays calibrated


def test_a_fit_asked_to_stop_stops_and_a_cancelled_job_stores_nothing(trained: Workspace) -> None:
    """A fit of minutes (a large network) is cancelled within seconds, as a PPO run is: the
    runner ignored its cancel and SIGTERM until the whole fit ended."""
    import time

    from core.jobs import cancel_job, get_job, wait_job
    from core.jobs.kinds.discriminator import discriminator_spec, submit_discriminator
    from core.learn.discriminator import (
        DiscriminatorConfig,
        FitStopped,
        fit_discriminator,
        list_discriminators,
    )

    x = np.random.default_rng(0).random((40, 3)).astype(np.float32)
    y = (np.arange(40) % 2).astype(np.float32)
    asked = []
    with pytest.raises(FitStopped):
        fit_discriminator(x, y, DiscriminatorConfig(), stop=lambda: asked.append(1) or len(asked) > 2)
    before = len(list_discriminators(trained))
    spec = discriminator_spec(trained, "stable")
    big = replace(spec.discriminator, hidden=(2048, 2048), max_epochs=100_000, patience=100_000)
    job = submit_discriminator(trained, replace(spec, discriminator=big))
    deadline = time.monotonic() + 60
    while get_job(trained, job.id).state != "running" and time.monotonic() < deadline:
        time.sleep(0.2)
    time.sleep(2)  # into the fit
    cancel_job(trained, job.id)
    done = wait_job(trained, job.id)  # a fit that ignored it would run past the test's timeout
    assert done.state == "cancelled", (done.state, done.error)
    assert len(list_discriminators(trained)) == before
