"""Goal discriminators: from labelled frames, the probability that a state is the goal.

A discriminator is a small ensemble of MLPs (input normalisation, class-weighted
loss, early stopping on a validation split) whose members see bootstrap samples,
so their disagreement can tell active labelling where to ask next. Reported
metrics come from a stratified held-out split it never trained on. Each
training run is saved as a new version of the goal's discriminator.
"""

import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import torch

from core.common.errors import PrimerError
from core.common.fileio import write_bytes_atomic
from core.common.numbers import check_setting
from core.common.typed_json import dump, load
from core.envs.env import validate_env
from core.envs.kits.registry import discriminator_fit_of
from core.learn.features import goal_features
from core.learn.nets import MLP, EnsembleSpec, build, load_ensemble, save_ensemble
from core.learn.support import Support
from core.store.episodes import kit_changed, load_rollout
from core.store.goal_settings import SUPPORT_OF
from core.store.goals import FEATURES, Goal, get_goal
from core.store.labels import list_labels
from core.store.workspace import Workspace, checked_rows, stored_folder, stored_json, stored_metrics


@dataclass(frozen=True)
class DiscriminatorConfig:
    """How a goal discriminator is trained (saved beside the weights)."""

    hidden: tuple[int, ...] = (64, 64)
    """Hidden layer widths of each member."""
    members: int = 3
    """Ensemble members, each fitted on a bootstrap sample of the training split."""
    lr: float = 3e-3
    """Adam learning rate."""
    weight_decay: float = 1e-4
    """L2 penalty (Adam weight decay)."""
    max_epochs: int = 400
    """Upper bound on passes over the training data."""
    patience: int = 40
    """Epochs without a better validation loss before a member stops."""
    holdout: float = 0.2
    """Stratified fraction of labels held out for the reported metrics."""
    val: float = 0.15
    """Fraction of the training split used for early stopping."""
    min_labels: int = 10
    """Fewer labels than this is an error: there is nothing to learn from."""
    seed: int = 0
    """Seed of the split, the bootstrap and the initial weights."""
    ignore: tuple[int, ...] = ()
    """Observation components the discriminator never sees (set to 0), for goals that do
    not depend on them: "fly left" is the same anywhere, so (0,) drops the x position."""
    support_margin: float = 0.0
    """The networks are trusted this far (a fraction of each feature's labelled range)
    beyond the labelled states before the support decay starts. 0.25 helped `left`
    (0.31 -> 0.47) but is not yet measured on the others (docs/primitives.md)."""
    support_decay: float = 10.0
    """Outside the labelled data's range a network's output is a guess; the probability is
    multiplied by exp(-support_decay * distance outside, in units of each feature's range),
    so PPO cannot farm states nobody labelled. 0 turns this off."""
    support_of: str = "labels"
    """Whose range the support is: "labels", every labelled frame; "positives", the frames
    labelled yes, so a state past every example of the goal is not paid either."""
    normalize: bool = True
    """Each component scaled by its labelled mean and spread. Off for observations already in
    [0, 1] with rare cells, as a grid's: a cell that is set in one frame of a hundred is
    scaled tenfold, and the network fits those instead of the component the goal is about
    (DoorKey's `key`, one component: held-out accuracy 0.87 scaled, 1.000 not; docs/doorkey.md)."""

    def __post_init__(self) -> None:
        """Settings the fit would fail on, or spend its whole run before failing on, are refused
        when they are made: a stored job's too, as a resume reads it back."""

        def number(name: str, lo: float, hi: float, integer: bool = False) -> None:
            check_setting("discriminator", name, getattr(self, name), lo, hi, integer)

        widths = self.hidden
        if not 1 <= len(widths) <= 8 or any(
            isinstance(w, bool) or not isinstance(w, int) or not 1 <= w <= 4096 for w in widths
        ):
            raise PrimerError(
                f"discriminator setting hidden must be 1 to 8 widths from 1 to 4,096, not {widths!r}"
            )
        number("members", 1, 32, integer=True)
        number("lr", 1e-9, 1.0)
        number("weight_decay", 0.0, 1.0)
        number("max_epochs", 1, 100_000, integer=True)
        number("patience", 1, 100_000, integer=True)
        number("holdout", 0.01, 0.5)
        number("val", 0.01, 0.5)
        number("min_labels", 2, 10**6, integer=True)
        number("seed", 0, 2**32 - 1, integer=True)
        number("support_margin", 0.0, 10.0)
        number("support_decay", 0.0, 1e6)
        if any(isinstance(i, bool) or not isinstance(i, int) or not 0 <= i < 2**16 for i in self.ignore):
            raise PrimerError(
                f"discriminator setting ignore must hold observation indices, not {self.ignore!r}"
            )
        if not isinstance(self.normalize, bool):
            said = repr(self.normalize)
            raise PrimerError(f"discriminator setting normalize must be true or false, not {said}")
        if self.support_of not in SUPPORT_OF:
            raise PrimerError(
                f"discriminator setting support_of must be one of {', '.join(SUPPORT_OF)},"
                f" not {self.support_of!r}"
            )


def discriminator_config(
    env_id: str, ignore: tuple[int, ...] = (), base: DiscriminatorConfig | None = None
) -> DiscriminatorConfig:
    """`base` (the default settings) with `env_id`'s kit's changes (`EnvKit.discriminator_fit`),
    checked as stored settings are, and ignoring `ignore`."""
    base = base or DiscriminatorConfig()
    changes = discriminator_fit_of(env_id)
    if not changes:
        return replace(base, ignore=ignore)
    where = f"the env kit's discriminator_fit() for {env_id}"
    if "ignore" in changes:  # what a goal is about is the goal's to say, not the env's
        raise PrimerError(f"{where}: ignore is each goal's own setting (`primer goal set GOAL --ignore`)")
    cfg = load(DiscriminatorConfig, dump(base) | changes, where)
    return replace(cfg, ignore=ignore)


@dataclass(frozen=True)
class DiscriminatorInfo:
    id: int
    goal: str
    version: int
    path: str
    config: dict[str, Any]
    metrics: dict[str, float]
    created_at: float

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


def labelled_dataset(ws: Workspace, goal: Goal) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Features, labels (0/1) and (episode, step) of every labelled frame of `goal`. A label
    row Primer could not have written (`label_counts`' `damaged`, named by every listing of
    labels) counts nowhere, here neither."""
    info = validate_env(ws.env_id, ws.env_kwargs)
    by_episode: dict[int, list[tuple[int, bool]]] = {}
    for lab in list_labels(ws, goal.name, problems=[]):
        by_episode.setdefault(lab.episode, []).append((lab.step, lab.positive))
    xs, ys, refs = [], [], []
    for episode, items in by_episode.items():
        ro = load_rollout(ws, episode)
        if changed := kit_changed(f"episode {episode}", ro.observations.shape[1:], ws.env_id, info.obs_shape):
            raise changed
        steps = np.array([s for s, _ in items])
        acts = ro.actions[steps] if goal.features == "obs+action" else None
        xs.append(goal_features(goal.features, ro.observations[steps], acts, info.n_actions))
        ys.append(np.array([p for _, p in items], dtype=np.float32))
        refs.append(np.stack([np.full(len(steps), episode), steps], axis=1))
    if not xs:  # no labels yet: no rows, of the width labelled rows would have
        width = int(np.prod(info.obs_shape)) + (info.n_actions if goal.features == "obs+action" else 0)
        return np.zeros((0, width), np.float32), np.zeros(0, np.float32), np.zeros((0, 2), np.int64)
    return np.concatenate(xs), np.concatenate(ys), np.concatenate(refs)


def stratified_split(y: np.ndarray, frac: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Indices (rest, held) with `frac` of each class held out (at least one of each)."""
    held = []
    for cls in (0.0, 1.0):
        idx = rng.permutation(np.flatnonzero(y == cls))
        held.append(idx[: max(1, round(frac * len(idx)))])
    held_idx = np.concatenate(held)
    rest = np.setdiff1d(np.arange(len(y)), held_idx)
    return rng.permutation(rest), held_idx


class FitStopped(PrimerError):
    """A fit stopped part way by its caller's `stop` (a job cancelled): nothing was fitted."""


def _fit_member(
    model: MLP,
    x: np.ndarray,
    y: np.ndarray,
    cfg: DiscriminatorConfig,
    rng: np.random.Generator,
    stop: Callable[[], bool] | None = None,
) -> int:
    train, val = stratified_split(y, cfg.val, rng)
    if cfg.normalize:  # else the identity (mean 0, spread 1), stored as such
        model.norm.fit(x[train])
    xt, yt = torch.as_tensor(x[train]), torch.as_tensor(y[train])
    xv, yv = torch.as_tensor(x[val]), torch.as_tensor(y[val])
    n_pos = float(yt.sum())
    pos_weight = torch.tensor((len(yt) - n_pos) / max(n_pos, 1.0))
    loss_fn = torch.nn.BCEWithLogitsLoss(pos_weight=pos_weight)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    best, best_state, since, epoch = float("inf"), None, 0, 0
    batch = 512
    for epoch in range(cfg.max_epochs):
        if stop is not None and epoch % 10 == 0 and stop():  # a large fit runs for minutes
            raise FitStopped("the discriminator's fit was stopped")
        model.train()
        order = torch.as_tensor(rng.permutation(len(xt)))
        for i in range(0, len(xt), batch):
            idx = order[i : i + batch]
            opt.zero_grad()
            loss_fn(model(xt[idx]), yt[idx]).backward()
            opt.step()
        model.eval()
        with torch.no_grad():
            v = float(loss_fn(model(xv), yv))
        if v < best - 1e-5:
            best, since = v, 0
            best_state = {k: t.clone() for k, t in model.state_dict().items()}
        else:
            since += 1
            if since >= cfg.patience:
                break
    if best_state is not None:
        model.load_state_dict(best_state)
    model.eval()
    return epoch + 1


def fit_ensemble(
    x: np.ndarray, y: np.ndarray, cfg: DiscriminatorConfig, stop: Callable[[], bool] | None = None
) -> tuple[list[MLP], int]:
    """Members fitted on bootstrap samples; returns them and the mean epochs used (`stop`, asked
    every few epochs, ends the fit with `FitStopped`)."""
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    members = build(EnsembleSpec(x.shape[1], cfg.hidden, cfg.members))
    epochs = []
    for m in members:
        boot = _balanced_bootstrap(y, rng)
        epochs.append(_fit_member(m, x[boot], y[boot], cfg, rng, stop))
    return members, int(np.mean(epochs))


def _balanced_bootstrap(y: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    # Resample within each class so every member sees both classes in their proportions.
    parts = [rng.choice(np.flatnonzero(y == c), size=int((y == c).sum()), replace=True) for c in (0.0, 1.0)]
    return np.concatenate(parts)


def mask_features(x: np.ndarray, ignore: tuple[int, ...]) -> np.ndarray:
    """`x` with the ignored observation components set to 0 (a copy if any)."""
    if not ignore:
        return x
    out = np.array(x, copy=True)
    out[:, list(ignore)] = 0.0
    return out


def ensemble_probs(members: list[MLP], x: np.ndarray, temperature: float = 1.0) -> np.ndarray:
    """(members, rows) probabilities, in one forward pass per member; a `temperature` above 1
    divides each member's logit first (see `Discriminator.score`)."""
    with torch.no_grad():
        xt = torch.as_tensor(np.asarray(x, dtype=np.float32))
        if temperature == 1.0:
            return np.stack([torch.sigmoid(m(xt)).numpy() for m in members])
        return np.stack([torch.sigmoid(m(xt) / temperature).numpy() for m in members])


def classification_metrics(p: np.ndarray, y: np.ndarray) -> dict[str, float]:
    pred = p >= 0.5
    truth = y >= 0.5
    tp = float(np.sum(pred & truth))
    metrics = {
        "accuracy": float(np.mean(pred == truth)),
        "precision": tp / max(float(pred.sum()), 1.0),
        "recall": tp / max(float(truth.sum()), 1.0),
        "brier": float(np.mean((p - y) ** 2)),
    }
    bins = np.minimum((p * 10).astype(int), 9)
    ece = sum(
        abs(float(p[bins == b].mean()) - float(y[bins == b].mean())) * float(np.mean(bins == b))
        for b in range(10)
        if np.any(bins == b)
    )
    metrics["ece"] = float(ece)
    return metrics


def check_trainable(y: np.ndarray, goal: str, cfg: DiscriminatorConfig, held_out: bool = True) -> None:
    """Enough labels of each class for `cfg`'s fit (`held_out`: with its held-out split)."""
    n_pos, n = int(y.sum()), len(y)
    if n < cfg.min_labels:
        raise PrimerError(f"goal {goal!r} has {n} labels; label at least {cfg.min_labels} frames first")
    if n_pos < 3 or n - n_pos < 3:
        raise PrimerError(
            f"goal {goal!r} has {n_pos} positive and {n - n_pos} negative labels; "
            "a discriminator needs at least 3 of each"
        )
    for what, count in (("positive", n_pos), ("negative", n - n_pos)):
        # As `stratified_split` takes them: the held-out labels, then each member's validation.
        rest = count - max(1, round(cfg.holdout * count)) if held_out else count
        if rest - max(1, round(cfg.val * rest)) < 1:
            raise PrimerError(
                f"goal {goal!r}: its {count} {what} labels, less the held-out share ({cfg.holdout:g})"
                f" and the validation share ({cfg.val:g}), leave none to fit on; label more frames"
                " or give smaller shares"
            )


def check_fitted(members: list[MLP]) -> None:
    """Every member's weights finite: a fit that diverged (too few labels for its settings, a
    learning rate too high) is refused, never stored or used."""
    for member in members:
        if not all(bool(torch.isfinite(t).all()) for t in member.state_dict().values()):
            raise PrimerError(
                "the fit diverged (weights that are not numbers): label more frames of each class,"
                " or fit with a smaller lr (--fit lr=...)"
            )


def train_discriminator(
    ws: Workspace, goal_name: str, cfg: DiscriminatorConfig | None = None
) -> DiscriminatorInfo:
    cfg = cfg or DiscriminatorConfig()
    goal, x, y = training_data(ws, goal_name, cfg)
    return save_discriminator(ws, goal, cfg, *fit_discriminator(x, y, cfg))


def training_data(
    ws: Workspace, goal_name: str, cfg: DiscriminatorConfig
) -> tuple[Goal, np.ndarray, np.ndarray]:
    """The goal and its labelled features (ignored components masked), checked trainable."""
    goal = get_goal(ws, goal_name)
    x, y, _ = labelled_dataset(ws, goal)
    check_trainable(y, goal_name, cfg)
    return goal, mask_features(x, cfg.ignore), y


def fit_discriminator(
    x: np.ndarray, y: np.ndarray, cfg: DiscriminatorConfig, stop: Callable[[], bool] | None = None
) -> tuple[list[MLP], dict[str, float], dict[str, list[float]]]:
    """The ensemble fitted on a stratified split of (x, y), its held-out metrics and the
    labelled data's support (no workspace: it runs wherever the job's work runs)."""
    t0 = time.monotonic()
    rng = np.random.default_rng(cfg.seed)
    train, held = stratified_split(y, cfg.holdout, rng)
    members, epochs = fit_ensemble(x[train], y[train], cfg, stop)
    check_fitted(members)
    ranged = x[y == 1] if cfg.support_of == "positives" else x
    support = Support.of(ranged, cfg.support_decay, cfg.support_margin).to_json()
    p = ensemble_probs(members, x[held]).mean(axis=0)
    metrics = classification_metrics(p, y[held])
    metrics.update(
        n_train=float(len(train)),
        n_holdout=float(len(held)),
        positives=float(y.sum()),
        negatives=float(len(y) - y.sum()),
        epochs=float(epochs),
        seconds=time.monotonic() - t0,
    )
    return members, metrics, support


def save_discriminator(
    ws: Workspace,
    goal: Goal,
    cfg: DiscriminatorConfig,
    members: list[MLP],
    metrics: dict[str, float],
    support: dict[str, list[float]],
) -> DiscriminatorInfo:
    """Store a fitted discriminator as the goal's next version."""
    info = validate_env(ws.env_id, ws.env_kwargs)
    spec = EnsembleSpec(members[0].norm.mean.shape[0], cfg.hidden, cfg.members)
    extra = {
        "features": goal.features,
        "obs_dim": int(np.prod(info.obs_shape)),
        "n_actions": info.n_actions,
        "support": support,
        "ignore": list(cfg.ignore),
        "support_decay": cfg.support_decay,
    }
    with ws.staged_folder() as staged:
        save_ensemble(staged.path, spec, members, extra)
        write_bytes_atomic(staged.path / "config.json", json.dumps(asdict(cfg), indent=2).encode())
        write_bytes_atomic(staged.path / "metrics.json", json.dumps(metrics, indent=2).encode())
        with ws.transaction() as db:  # the version is claimed where the row is stored
            row = db.execute(
                "SELECT COALESCE(MAX(version), 0) FROM discriminators WHERE goal_id = ?", (goal.id,)
            ).fetchone()
            version = int(row[0]) + 1
            rel = _folder(goal.name, version)
            staged.place(rel)
            db.execute(
                "INSERT INTO discriminators (goal_id, version, path, config, metrics, created_at)"
                " VALUES (?,?,?,?,?,?)",
                (goal.id, version, rel, json.dumps(asdict(cfg)), json.dumps(metrics), time.time()),
            )
    return get_discriminator_info(ws, goal.name, version)


SHOWN_METRICS = ("accuracy", "brier", "n_train", "n_holdout")
"""What every list of discriminators shows: a stored row must have them."""


def _folder(goal: str, version: int) -> str:
    return f"models/discriminators/{goal}/v{version}"


def _info(row: Any) -> DiscriminatorInfo:
    return DiscriminatorInfo(
        int(row["id"]),
        row["goal"],
        int(row["version"]),
        stored_folder(row["path"], _folder(row["goal"], row["version"]), f"discriminator {row['id']}"),
        stored_json(row["config"], f"discriminator {row['id']}: its config"),
        stored_metrics(row["metrics"], f"discriminator {row['id']}", SHOWN_METRICS),
        float(row["created_at"]),
    )


_SELECT = "SELECT d.*, g.name AS goal FROM discriminators d JOIN goals g ON g.id = d.goal_id"


def list_discriminators(ws: Workspace, problems: list[str] | None = None) -> list[DiscriminatorInfo]:
    """Every discriminator, oldest first. A damaged row is an error, or with `problems` it is
    left out and what is wrong with it appended there (one bad row hides no other)."""
    return checked_rows(ws.query(_SELECT + " ORDER BY g.id, d.version"), _info, problems)


def get_discriminator_info(ws: Workspace, goal_name: str, version: int | None = None) -> DiscriminatorInfo:
    goal = get_goal(ws, goal_name)
    if version is None:
        rows = ws.query(_SELECT + " WHERE d.goal_id = ? ORDER BY d.version DESC LIMIT 1", (goal.id,))
    else:
        rows = ws.query(_SELECT + " WHERE d.goal_id = ? AND d.version = ?", (goal.id, version))
    if not rows:
        which = "discriminator yet" if version is None else f"discriminator version {version}"
        raise PrimerError(f"goal {goal_name!r} has no {which}: `primer train-discriminator {goal_name}`")
    return _info(rows[0])


class Stored(NamedTuple):
    """A discriminator's folder, read and checked."""

    members: list[MLP]
    features: str
    n_actions: int
    obs_dim: int
    ignore: tuple[int, ...]
    support: Support | None


def read_stored(directory: Path) -> Stored:
    """The networks and every field of `spec.json` beside them, each checked (`StoredMeta`)."""
    spec, members, meta = load_ensemble(directory)
    raw = meta.bounds("support")
    # Older versions kept the decay beside the range; 0 without a range.
    decay = meta.number("support_decay", 0.0, 1e6, 0.0)
    features = meta.choice("features", FEATURES)
    n_actions, obs_dim = meta.whole("n_actions", 0, 2**16), meta.whole("obs_dim", 1, spec.dim)
    width = obs_dim + (n_actions if features == "obs+action" else 0)
    if width != spec.dim:  # the networks take `spec.dim` numbers: these fields must make as many
        fit = f"({features}: {width} numbers) does not fit networks of {spec.dim} inputs"
        raise meta.bad("features", fit)
    return Stored(
        members,
        features,
        n_actions,
        obs_dim,
        meta.wholes("ignore", 0, spec.dim - 1),
        Support.from_json(raw, decay) if raw else None,
    )


class Discriminator:
    """A loaded discriminator: features in, goal probability out (mean over members)."""

    def __init__(self, ws: Workspace | None, info: DiscriminatorInfo, directory: Path | None = None) -> None:
        """Load `info`'s version from the workspace, or from `directory` (a copy of its folder
        somewhere without the workspace)."""
        self.info = info
        if directory is None:
            assert ws is not None, "a discriminator loads from a workspace or a folder"
            directory = ws.folder(info.path)
        s = read_stored(directory)
        self.members, self.features, self.n_actions, self.obs_dim = (
            s.members,
            s.features,
            s.n_actions,
            s.obs_dim,
        )
        self.ignore, self.support = s.ignore, s.support
        self.temperature = 1.0
        """Of the reward `score` pays (PPO's `reward_temperature`); `prob` stays calibrated."""

    def featurize(self, obs: np.ndarray, actions: np.ndarray | None = None) -> np.ndarray:
        return mask_features(goal_features(self.features, obs, actions, self.n_actions), self.ignore)

    def prob(self, obs: np.ndarray, actions: np.ndarray | None = None) -> np.ndarray:
        x = self.featurize(obs, actions)
        p: np.ndarray = ensemble_probs(self.members, x).mean(axis=0)
        if self.support is not None:
            p = p * self.support.keep(x)
        return p

    def score(self, obs: np.ndarray, actions: np.ndarray | None = None) -> np.ndarray:
        """The per-step reward (`core.learn.reward_wrapper.StepScorer`): the probability, with each member's
        logit divided by `temperature` first. Above 1 the reward keeps rising towards the goal's
        middle, where the logits are largest, instead of being flat at 1 from just inside its
        edge: a policy paid to ride the edge of a goal leaves it at the slightest push."""
        if self.temperature == 1.0:
            return self.prob(obs, actions)
        x = self.featurize(obs, actions)
        p: np.ndarray = ensemble_probs(self.members, x, self.temperature).mean(axis=0)
        if self.support is not None:
            p = p * self.support.keep(x)
        return p


def is_stale(ws: Workspace, info: DiscriminatorInfo) -> bool:
    """Whether the goal's labels changed since `info` was trained: other counts, or a label
    written after it (a relabelled frame keeps the counts)."""
    row = ws.query(
        "SELECT COALESCE(SUM(l.positive), 0) AS pos, COUNT(*) AS n, MAX(l.created_at) AS t"
        " FROM labels l JOIN goals g ON g.id = l.goal_id WHERE g.name = ?",
        (info.goal,),
    )[0]
    pos, n = int(row["pos"]), int(row["n"])
    counted = info.metrics.get("positives"), info.metrics.get("negatives")
    if None not in counted and (pos, n - pos) != (int(counted[0] or 0), int(counted[1] or 0)):
        return True
    return row["t"] is not None and float(row["t"]) > info.created_at


def load_discriminator(ws: Workspace, goal_name: str, version: int | None = None) -> Discriminator:
    return Discriminator(ws, get_discriminator_info(ws, goal_name, version))


def score_episode(ws: Workspace, goal_name: str, episode: int) -> np.ndarray:
    """The discriminator's probability at every labelable step of an episode."""
    disc = load_discriminator(ws, goal_name)
    ro = load_rollout(ws, episode)
    if disc.features == "obs+action":
        return disc.prob(ro.observations[:-1], ro.actions)
    return disc.prob(ro.observations)
