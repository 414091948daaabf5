"""Reward models from comparisons, in the style of Christiano et al. 2017.

A per-step reward r(features) (an ensemble of small MLPs); a segment's value is
the sum of r over the states it reaches; P(a ≻ b) follows Bradley-Terry with a
`noise` chance of a random answer. Each member trains on a bootstrap of the
training comparisons with L2 weight decay; held-out comparison accuracy is
reported. The output is normalised over the states of the training data (mean
0, std 1), so its scale means the same for every model.

A segment that ended the episode by termination is padded to the common length
with its last state (`absorbing`), the same treatment PPO gives an absorbed end,
so that a short segment ending in a crash is compared on equal terms. A primitive
that ends at its goal runs for as long as it takes; its segments are compared over
their pair's longer length (at least a fixed segment's N), the shorter one padded
with its last state: what each reaches counts, held for the same number of steps,
not only the sum of a run that stopped sooner.
"""

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from core.common.errors import Bound, PrimerError
from core.common.fileio import write_bytes_atomic
from core.common.typed_json import load
from core.envs.env import validate_env
from core.learn.features import goal_features
from core.learn.limits import MEMBERS
from core.learn.nets import MLP, EnsembleSpec, load_ensemble, save_ensemble
from core.learn.support import Support
from core.store.comparisons import HUMAN_SOURCES, SOURCES, Comparison, Segment, list_comparisons, load_segment
from core.store.demonstrations import list_demos
from core.store.episodes import kit_changed
from core.store.goals import FEATURES, check_name
from core.store.workspace import Workspace, checked_rows, stored_folder, stored_json, stored_metrics

MIN_COMPARISONS = 10


MORE_OF = {
    "demo": "demonstrate with `primer demo`",
    "judge": "judge a learner's pairs on the Judge screen, or train with `--judge-pairs`",
    "rule": "train with `--rule-pairs`, which compare the demonstrations with the learner",
}
"""Where more comparisons of each source come from (`comparisons import` brings any)."""


class TooFewComparisons(PrimerError):
    """Fewer comparisons than a reward model needs; front ends say how to make more their way."""

    def __init__(self, count: int, sources: tuple[str, ...]) -> None:
        self.count, self.sources = count, sources
        super().__init__(f"{self.what()} ({'; '.join(MORE_OF[s] for s in sources if s in MORE_OF)})")

    def what(self) -> str:
        return (
            f"{self.count} comparisons from {', '.join(self.sources)}: a reward model needs at least "
            f"{MIN_COMPARISONS}"
        )


EPOCHS = Bound(1, 100_000, "each is a pass over every comparison")
BATCH = Bound(1, 1_000_000, "comparisons per gradient step")
PROGRESS = Bound(0, 100_000, "pairs implied per demonstration")
SEED = Bound(0, 2**32 - 1, "Gymnasium's and NumPy's seeds are 32-bit")
WIDTH = Bound(1, 4096, "units of one layer")


@dataclass(frozen=True)
class RewardConfig:
    """Hyperparameters of a reward model (saved beside it)."""

    sources: tuple[str, ...] = SOURCES
    """Comparison sources it learns from (`demo`, `judge`, `rule`)."""
    features: str = "obs"
    """What a step's reward sees: the state reached (`obs`), or the state and the action taken
    there (`obs+action`, which sees what the agent does, e.g. firing an engine)."""
    members: int = 3
    """Ensemble members, each on its own bootstrap of the training comparisons."""
    hidden: tuple[int, ...] = (64, 64)
    """Hidden layers of each member."""
    noise: float = 0.1
    """Chance that an answer was random (Bradley-Terry with a floor)."""
    weight_decay: float = 1e-4
    """L2 penalty (Adam weight decay)."""
    lr: float = 1e-3
    """Adam learning rate."""
    epochs: int = 60
    """Passes over the training comparisons."""
    batch_size: int = 64
    """Comparisons per gradient step."""
    holdout: float = 0.2
    """Fraction of comparisons held out for the accuracy."""
    absorbing: bool = True
    """Pad a terminated segment with its last state (see the module note)."""
    support_decay: float = 10.0
    """Outside the range of the states in the comparisons, the reward decays towards the lowest
    reward seen on the data, at this rate per feature range (0: off). States nobody compared are
    not trusted, least of all as the end of an episode, which an absorbing end multiplies."""
    progress: int = 0
    """Pairs per successful demonstration that its order implies, added to the training pairs: a
    segment chosen later in it is better than one chosen earlier (0: none). A demonstration's
    own comparisons set each choice against the other previews from the same state, never one
    stage against another, so nothing in them says that landing beats hovering forever; the
    person who steered to the goal says it by the order (T-REX, Brown et al. 2019)."""
    seed: int = 0
    """Seed of the split, the bootstraps and the initial weights."""

    def __post_init__(self) -> None:
        # Every construction is checked, a stored job's config included: a crafted one must not
        # start an ensemble of a billion networks.
        for name, bound in (
            ("members", MEMBERS),
            ("epochs", EPOCHS),
            ("batch_size", BATCH),
            ("progress", PROGRESS),
            ("seed", SEED),
        ):
            bound.check(f"the reward model's {name}", getattr(self, name))
        if not isinstance(self.hidden, tuple) or not 1 <= len(self.hidden) <= 8:
            raise PrimerError("the reward model's hidden layers must be a list of 1 to 8 sizes")
        for size in self.hidden:
            WIDTH.check("a hidden layer of the reward model", size)
        if (
            not isinstance(self.sources, tuple)
            or not self.sources
            or any(s not in SOURCES for s in self.sources)
        ):
            raise PrimerError(f"the reward model's sources must be among {', '.join(SOURCES)}")
        if self.features not in FEATURES:
            raise PrimerError(f"the reward model's features must be one of {', '.join(FEATURES)}")
        for name, lo, hi in (("noise", 0, 0.5), ("holdout", 0, 0.9), ("lr", 0, 1), ("weight_decay", 0, 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not lo <= value <= hi:
                raise PrimerError(
                    f"the reward model's {name} must be a number from {lo} to {hi}, not {value!r}"
                )
        if not isinstance(self.support_decay, int | float) or not 0 <= self.support_decay < float("inf"):
            raise PrimerError("the reward model's support_decay must be a number of 0 or more")
        if not isinstance(self.absorbing, bool):
            raise PrimerError("the reward model's absorbing must be true or false")

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, raw: dict[str, Any]) -> "RewardConfig":
        if not isinstance(raw, dict):
            raise PrimerError("a stored reward model config is not a JSON object; run `primer doctor`")
        return load(cls, raw, "the reward model's config")


@dataclass(frozen=True)
class RewardModelInfo:
    id: int
    name: str
    version: int
    path: str
    config: dict[str, Any]
    metrics: dict[str, float]
    created_at: float

    def to_json(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "name": self.name,
            "version": self.version,
            "config": self.config,
            "metrics": self.metrics,
            "created_at": self.created_at,
        }


def step_features(seg: Segment, features: str, n_actions: int) -> np.ndarray:
    """One row per step: the state reached, or the state and the action taken in it."""
    if features == "obs+action":
        return goal_features(features, seg.observations[:-1], np.asarray(seg.actions), n_actions)
    return np.asarray(seg.observations[1:], dtype=np.float32)


def pack(
    segments: list[Segment],
    length: int,
    absorbing: bool,
    features: str = "obs",
    n_actions: int = 0,
    horizons: list[int] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Each segment's step features as [n, length, d] and per-step weights [n, length]. A
    segment shorter than its horizon (`horizons[i]`, else `length`) is padded with its last
    state up to it when it ended by termination (`absorbing`) or is an option's run that did
    not end the episode: it stays where it got."""
    rows = [step_features(s, features, n_actions) for s in segments]
    d = rows[0].shape[1]
    x = np.zeros((len(segments), length, d), dtype=np.float32)
    w = np.zeros((len(segments), length), dtype=np.float32)
    for i, s in enumerate(segments):
        target = min(length, horizons[i]) if horizons is not None else length
        reached = rows[i][:target]
        x[i, : len(reached)] = reached
        w[i, : len(reached)] = 1.0
        stays = (absorbing and s.terminated) or (s.at_goal is not None and not s.ended)
        if stays and len(reached) < target:
            x[i, len(reached) : target] = reached[-1]
            w[i, len(reached) : target] = 1.0
    return x, w


def pair_horizons(better: list[Segment], worse: list[Segment]) -> list[int]:
    """The steps each pair is compared over: its longer segment's, and at least the longest
    fixed-length segment's (a demonstration's N), so that pairs of fixed segments are compared
    over N whatever else the data holds, and options that ran different lengths are compared by
    where each got, held to the same horizon."""
    fixed = max((len(s.actions) for s in better + worse if s.at_goal is None), default=0)
    return [max(len(b.actions), len(w.actions), fixed) for b, w in zip(better, worse, strict=True)]


def bt_loss(rb: torch.Tensor, rw: torch.Tensor, noise: float) -> torch.Tensor:
    """-log P(b ≻ w) with P = noise/2 + (1 - noise) * sigmoid(Rb - Rw)."""
    p = noise / 2 + (1 - noise) * torch.sigmoid(rb - rw)
    return -torch.log(p).mean()


def fit_members(
    xb: np.ndarray, wb: np.ndarray, xw: np.ndarray, ww: np.ndarray, cfg: RewardConfig
) -> list[MLP]:
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    d = xb.shape[2]
    states = np.concatenate([xb[wb > 0], xw[ww > 0]])
    tb, tw = torch.as_tensor(xb), torch.as_tensor(xw)
    mb, mw = torch.as_tensor(wb), torch.as_tensor(ww)
    members = []
    for _ in range(cfg.members):
        net = MLP(d, cfg.hidden)
        net.norm.fit(states)
        opt = torch.optim.Adam(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
        boot = rng.integers(0, len(xb), len(xb))
        for _ in range(cfg.epochs):
            order = boot[rng.permutation(len(boot))]
            for k in range(0, len(order), cfg.batch_size):
                idx = torch.as_tensor(order[k : k + cfg.batch_size])
                rb = (net(tb[idx]) * mb[idx]).sum(dim=1)
                rw = (net(tw[idx]) * mw[idx]).sum(dim=1)
                loss = bt_loss(rb, rw, cfg.noise)
                opt.zero_grad()
                loss.backward()  # type: ignore[no-untyped-call]
                opt.step()
        net.eval()
        members.append(net)
    return members


def member_rewards(members: list[MLP], x: np.ndarray) -> np.ndarray:
    """[members, rows] raw per-step rewards."""
    with torch.no_grad():
        t = torch.as_tensor(np.asarray(x, dtype=np.float32).reshape(-1, x.shape[-1]))
        return np.stack([m(t).numpy() for m in members])


def checked_segment(ws: Workspace, segment: int, shape: tuple[int, ...]) -> Segment:
    """Segment `segment`, whose observations are of the `shape` the env gives now."""
    seg = load_segment(ws, segment)
    stored = np.asarray(seg.observations).shape[1:]
    if changed := kit_changed(f"segment {segment}", stored, ws.env_id, shape):
        raise changed
    return seg


def comparison_data(ws: Workspace, comps: list[Comparison]) -> tuple[list[Segment], list[Segment]]:
    cache: dict[int, Segment] = {}
    shape = validate_env(ws.env_id, ws.env_kwargs).obs_shape

    def seg(i: int) -> Segment:
        if i not in cache:
            cache[i] = checked_segment(ws, i, shape)
        return cache[i]

    return [seg(c.better) for c in comps], [seg(c.worse) for c in comps]


def fit_reward(
    better: list[Segment],
    worse: list[Segment],
    cfg: RewardConfig,
    n_actions: int = 0,
    implied: tuple[list[Segment], list[Segment]] = ([], []),
) -> tuple["RewardModel", dict[str, float]]:
    """Fit on (better, worse) pairs, and on `implied` pairs (trained on, never held out); the
    model and its held-out and training accuracy on the given pairs."""
    if cfg.features not in ("obs", "obs+action"):
        raise PrimerError(f"reward features are obs or obs+action, not {cfg.features!r}")
    given = len(better)
    better, worse = better + implied[0], worse + implied[1]
    horizons = pair_horizons(better, worse)
    length = max(horizons)
    xb, wb = pack(better, length, cfg.absorbing, cfg.features, n_actions, horizons)
    xw, ww = pack(worse, length, cfg.absorbing, cfg.features, n_actions, horizons)
    rng = np.random.default_rng(cfg.seed)
    order = rng.permutation(given)
    n_hold = max(1, round(cfg.holdout * given))
    held, train = order[:n_hold], np.concatenate([order[n_hold:], np.arange(given, len(better))])
    members = fit_members(xb[train], wb[train], xw[train], ww[train], cfg)
    # Normalise the ensemble's mean over the training states.
    states = np.concatenate([xb[train][wb[train] > 0], xw[train][ww[train] > 0]])
    mean_r = member_rewards(members, states).mean(axis=0)
    shift, scale = float(mean_r.mean()), float(mean_r.std() + 1e-8)
    support = Decay(Support.of(states, cfg.support_decay), float(((mean_r - shift) / scale).min()))
    model = RewardModel(members, shift, scale, length, support, features=cfg.features, n_actions=n_actions)

    def accuracy(rows: np.ndarray) -> float:
        rb = (model.score_features(xb[rows].reshape(-1, xb.shape[2])).reshape(wb[rows].shape) * wb[rows]).sum(
            1
        )
        rw = (model.score_features(xw[rows].reshape(-1, xw.shape[2])).reshape(ww[rows].shape) * ww[rows]).sum(
            1
        )
        return float(np.mean(rb > rw))

    metrics = {
        "accuracy": accuracy(held),
        "train_accuracy": accuracy(train[train < given]),
        "n_train": float(len(train)),
        "n_holdout": float(len(held)),
    }
    return model, metrics


def train_reward_model(
    ws: Workspace, name: str, cfg: RewardConfig | None = None, comps: list[Comparison] | None = None
) -> RewardModelInfo:
    """Fit a new version of reward model `name` on the workspace's comparisons of `cfg.sources`."""
    cfg = cfg or RewardConfig()
    check_name(name, "reward model")
    bad = [s for s in cfg.sources if s not in SOURCES]
    if bad or not cfg.sources:
        raise PrimerError(f"comparison sources are {', '.join(SOURCES)}; got {', '.join(bad) or 'none'}")
    comps = comps if comps is not None else list_comparisons(ws, tuple(cfg.sources))
    if len(comps) < MIN_COMPARISONS:
        raise TooFewComparisons(len(comps), tuple(cfg.sources))
    t0 = time.monotonic()
    better, worse = comparison_data(ws, comps)
    n_actions = validate_env(ws.env_id, ws.env_kwargs).n_actions or 0
    implied = progress_pairs(ws, cfg.progress, cfg.seed) if cfg.progress else ([], [])
    model, metrics = fit_reward(better, worse, cfg, n_actions, implied)
    counts = {s: sum(c.source == s for c in comps) for s in SOURCES}
    metrics |= {
        "human_comparisons": float(sum(counts[s] for s in HUMAN_SOURCES)),
        "progress_pairs": float(len(implied[0])),
        **{f"comparisons_{s}": float(n) for s, n in counts.items()},
        "seconds": time.monotonic() - t0,
    }
    return _save(ws, name, model, cfg, metrics)


def progress_pairs(ws: Workspace, per_demo: int, seed: int) -> tuple[list[Segment], list[Segment]]:
    """Up to `per_demo` (later, earlier) pairs of the segments chosen in each demonstration that
    succeeded, drawn at random from all its ordered pairs."""
    rng = np.random.default_rng(seed + 7919)
    shape = validate_env(ws.env_id, ws.env_kwargs).obs_shape
    better: list[Segment] = []
    worse: list[Segment] = []
    cache: dict[int, Segment] = {}
    for d in list_demos(ws):
        if not d.success:
            continue
        chosen = [
            int(r["better_id"])
            for r in ws.query(
                "SELECT decision, MIN(better_id) AS better_id FROM comparisons"
                " WHERE source = 'demo' AND demo_id = ? GROUP BY decision ORDER BY decision",
                (d.id,),
            )
        ]
        pairs = [(j, i) for i in range(len(chosen)) for j in range(i + 1, len(chosen))]
        if not pairs:
            continue
        picks = rng.choice(len(pairs), size=min(per_demo, len(pairs)), replace=False)
        for k in sorted(int(p) for p in picks):
            later, earlier = pairs[k]
            for i in (chosen[later], chosen[earlier]):
                if i not in cache:
                    cache[i] = checked_segment(ws, i, shape)
            better.append(cache[chosen[later]])
            worse.append(cache[chosen[earlier]])
    return better, worse


def _save(
    ws: Workspace, name: str, model: "RewardModel", cfg: RewardConfig, metrics: dict[str, float]
) -> RewardModelInfo:
    spec = EnsembleSpec(int(model.members[0].norm.mean.shape[0]), cfg.hidden, cfg.members)
    extra = {
        "features": model.features,
        "n_actions": model.n_actions,
        "shift": model.shift,
        "scale": model.scale,
        "segment_length": model.length,
        "support": model.support.to_json() if model.support else None,
    }
    with ws.staged_folder() as staged:
        save_ensemble(staged.path, spec, model.members, extra)
        write_bytes_atomic(staged.path / "config.json", json.dumps(cfg.to_json(), indent=2).encode())
        write_bytes_atomic(staged.path / "metrics.json", json.dumps(metrics, indent=2).encode())
        with ws.transaction() as db:  # the version is claimed where the row is stored
            row = db.execute(
                "SELECT COALESCE(MAX(version), 0) FROM reward_models WHERE name = ?", (name,)
            ).fetchone()
            version = int(row[0]) + 1
            rel = f"models/rewards/{name}/v{version}"
            staged.place(rel)
            db.execute(
                "INSERT INTO reward_models (name, version, path, config, metrics, created_at)"
                " VALUES (?,?,?,?,?,?)",
                (name, version, rel, json.dumps(cfg.to_json()), json.dumps(metrics), time.time()),
            )
    return get_reward_model_info(ws, name, version)


def _info(r: Any) -> RewardModelInfo:
    return RewardModelInfo(
        r["id"],
        r["name"],
        r["version"],
        stored_folder(r["path"], f"models/rewards/{r['name']}/v{r['version']}", f"reward model {r['id']}"),
        stored_json(r["config"], f"reward model {r['id']}: its config"),
        stored_metrics(r["metrics"], f"reward model {r['id']}", ("accuracy", "n_train", "n_holdout")),
        r["created_at"],
    )


def list_reward_models(ws: Workspace, problems: list[str] | None = None) -> list[RewardModelInfo]:
    """Every reward model by name and version. A damaged row is an error, or with `problems`
    it is left out and what is wrong with it appended there."""
    return checked_rows(ws.query("SELECT * FROM reward_models ORDER BY name, version"), _info, problems)


def get_reward_model_info(ws: Workspace, name: str, version: int | None = None) -> RewardModelInfo:
    if version is None:
        rows = ws.query("SELECT * FROM reward_models WHERE name = ? ORDER BY version DESC LIMIT 1", (name,))
    else:
        rows = ws.query("SELECT * FROM reward_models WHERE name = ? AND version = ?", (name, version))
    if not rows:
        known = ", ".join(sorted({m.name for m in list_reward_models(ws)})) or "none yet"
        raise PrimerError(
            f"no reward model {name!r}{'' if version is None else f' v{version}'} (models: {known})"
        )
    return _info(rows[0])


@dataclass(frozen=True)
class Decay:
    """The support decay of a reward model: outside the range of the compared states the
    reward moves towards `floor`, the lowest reward seen on the data."""

    support: Support
    floor: float

    def apply(self, x: np.ndarray, r: np.ndarray) -> np.ndarray:
        out: np.ndarray = self.floor + (r - self.floor) * self.support.keep(x)
        return out

    def to_json(self) -> dict[str, Any]:
        return {**self.support.to_json(), "floor": self.floor}

    @classmethod
    def from_json(cls, raw: dict[str, Any]) -> "Decay":
        return cls(Support.from_json(raw), float(raw["floor"]))


class RewardModel:
    """Steps in, normalised reward out (`core.learn.reward_wrapper.StepScorer`)."""

    def __init__(
        self,
        members: list[MLP],
        shift: float,
        scale: float,
        length: int,
        support: Decay | None = None,
        info: RewardModelInfo | None = None,
        features: str = "obs",
        n_actions: int = 0,
    ) -> None:
        self.members, self.shift, self.scale, self.length = members, shift, scale, length
        self.support, self.info, self.features, self.n_actions = support, info, features, n_actions

    def featurize(self, obs: np.ndarray, actions: np.ndarray | None = None) -> np.ndarray:
        return goal_features(self.features, np.atleast_2d(obs), actions, self.n_actions)

    def members_reward(self, x: np.ndarray) -> np.ndarray:
        """[members, rows] for feature rows, each normalised like the mean (no support decay)."""
        return (member_rewards(self.members, np.atleast_2d(x)) - self.shift) / self.scale

    def score_features(self, x: np.ndarray) -> np.ndarray:
        x = np.atleast_2d(np.asarray(x, dtype=np.float32))
        r: np.ndarray = self.members_reward(x).mean(axis=0)
        return self.support.apply(x, r) if self.support is not None else r

    def score(self, obs: np.ndarray, actions: np.ndarray | None = None) -> np.ndarray:
        """Per-step reward of states reached (`obs`), or of states and the actions taken there."""
        return self.score_features(self.featurize(obs, actions))


def load_reward_model(ws: Workspace, name: str, version: int | None = None) -> RewardModel:
    info = get_reward_model_info(ws, name, version)
    return read_reward_model(ws.folder(info.path), info)


def read_reward_model(directory: Path, info: "RewardModelInfo | None" = None) -> RewardModel:
    """A reward model from its folder (the workspace's, or a copy elsewhere), every stored
    field checked."""
    spec, members, meta = load_ensemble(directory)
    raw = meta.bounds("support")
    features, n_actions = meta.choice("features", FEATURES, "obs"), meta.whole("n_actions", 0, 2**16, 0)
    if features == "obs+action" and n_actions >= spec.dim:
        raise meta.bad("n_actions", f"({n_actions}) leaves no observation in networks of {spec.dim} inputs")
    return RewardModel(
        members,
        meta.number("shift", -1e12, 1e12),
        meta.number("scale", 1e-12, 1e12),
        meta.whole("segment_length", 1, 1_000_000),
        Decay.from_json(raw) if raw else None,
        info,
        features,
        n_actions,
    )
