"""Behavioral primitives: trained PPO policies, their storage, use and export.

A primitive acts in the env's own action space, so its exported SB3 zip is
usable outside Primer; inside, it is kept in `core.learn.policy_store`'s pickle-free
form. Sampling goes through a numpy generator of its own (not torch's global
one), so a recording with a seed can be repeated exactly.
"""

import json
import time
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.policies import BaseModel
from stable_baselines3.common.torch_layers import FlattenExtractor
from torch.nn import functional as F

from core.common.errors import PrimerError
from core.common.fileio import check_output, write_bytes_atomic, write_with
from core.common.text import shown
from core.common.typed_json import dump
from core.envs.env import make_env
from core.learn.policy_store import Spaces, export_zip, load_ppo, save_policy, stored
from core.learn.primitive_config import (
    CONFIGS,
    ClonedConfig,
    DaggerConfig,
    GoalConfig,
    OverConfig,
    PrimitiveConfig,
    TaskConfig,
    config_of,
)
from core.store.goals import check_name, get_goal
from core.store.workspace import MAX_TIME, Workspace, checked_rows, stored_folder, stored_json

C = TypeVar("C", GoalConfig, TaskConfig, ClonedConfig, DaggerConfig, OverConfig)


@dataclass(frozen=True)
class PrimitiveInfo:
    id: int
    name: str
    kind: str
    goal: str | None
    path: str
    config: PrimitiveConfig
    """How its job made it (one record per kind)."""
    steps: int
    seconds: float
    job_id: int | None
    created_at: float

    def to_json(self) -> dict[str, Any]:
        return {f.name: dump(getattr(self, f.name)) for f in fields(self)}

    def config_as(self, cls: type[C]) -> C:
        """Its config, which must be a `cls` (a task primitive's rounds, a goal primitive's
        candidates): another kind of primitive is an error that says which it is."""
        if not isinstance(self.config, cls):
            raise PrimerError(f"primitive {self.name!r} is a {self.kind} primitive, not a {cls.__name__} one")
        return self.config

    @property
    def candidates(self) -> int:
        """How many PPO runs made it: a goal primitive's candidates, else one."""
        return len(self.config.candidates or (None,)) if isinstance(self.config, GoalConfig) else 1


_SELECT = "SELECT p.*, g.name AS goal FROM primitives p LEFT JOIN goals g ON g.id = p.goal_id"


MAX_STORED_STEPS = 2**50
"""The most PPO steps a primitive's row may claim (years of training here); more is damage."""


def _info(row: Any) -> PrimitiveInfo:
    steps, seconds = row["steps"], row["seconds"]
    if not (isinstance(steps, int) and 0 <= steps <= MAX_STORED_STEPS) or not (
        isinstance(seconds, int | float) and 0 <= seconds <= MAX_TIME
    ):
        raise PrimerError(
            f"primitive {row['id']}: its steps or seconds in primer.sqlite are not what Primer writes;"
            " run `primer doctor`"
        )
    if row["goal_id"] is not None and row["goal"] is None:
        raise PrimerError(
            f"primitive {row['id']}: primer.sqlite has no goal {shown(str(row['goal_id']), 30)}, which"
            " it names; run `primer doctor`"
        )
    return PrimitiveInfo(
        int(row["id"]),
        row["name"],
        row["kind"],
        row["goal"],
        stored_folder(row["path"], f"models/primitives/{row['name']}", f"primitive {row['id']}"),
        config_of(
            row["kind"],
            stored_json(row["config"], f"primitive {row['id']}: its config"),
            f"primitive {row['name']!r}: its config",
        ),
        int(row["steps"]),
        float(row["seconds"]),
        row["job_id"],
        float(row["created_at"]),
    )


def list_primitives(ws: Workspace, problems: list[str] | None = None) -> list[PrimitiveInfo]:
    """Every primitive; a damaged row is an error, or with `problems` left out and described
    there (`checked_rows`)."""
    return checked_rows(ws.query(_SELECT + " ORDER BY p.id"), _info, problems)


def get_primitive(ws: Workspace, name: str) -> PrimitiveInfo:
    rows = ws.query(_SELECT + " WHERE p.name = ?", (name,))
    if not rows:
        known = ", ".join(p.name for p in list_primitives(ws, [])) or "none yet"
        raise PrimerError(f"no primitive {name!r} (primitives: {known})")
    return _info(rows[0])


def check_new_primitive(ws: Workspace, name: str) -> None:
    check_name(name, "primitive")
    if name == "random":
        raise PrimerError("'random' is the built-in random policy; pick another name")
    if ws.query("SELECT 1 FROM primitives WHERE name = ?", (name,)):
        raise PrimerError(f"primitive {name!r} already exists")


def next_ppo_seed(ws: Workspace, goal: str) -> int:
    """A PPO seed no primitive of `goal` has used (nor any of its candidates): training again
    with the same settings then draws a new run instead of repeating the last one exactly."""
    used = [-1]
    for p in list_primitives(ws, []):  # a damaged row (`primer doctor` names it) blocks no training
        if p.goal != goal:
            continue
        if isinstance(p.config, GoalConfig | TaskConfig):
            used.append(p.config.ppo.seed)
        if isinstance(p.config, GoalConfig):
            used += [c.seed for c in p.config.candidates or ()]
    return max(used) + 1


def register_primitive(
    ws: Workspace,
    model: PPO,
    name: str,
    kind: str,
    goal: str | None,
    disc_id: int | None,
    job_id: int | None,
    config: PrimitiveConfig,
    steps: int,
    seconds: float,
) -> PrimitiveInfo:
    if not isinstance(config, CONFIGS.get(kind, ())):
        raise PrimerError(f"a {kind} primitive's config is not a {type(config).__name__}")
    check_new_primitive(ws, name)  # before anything is written
    rel = f"models/primitives/{name}"
    raw = dump(config)
    goal_id = get_goal(ws, goal).id if goal else None
    with ws.staged_folder() as staged:
        save_policy(model, staged.path)
        write_bytes_atomic(staged.path / "config.json", json.dumps(raw, indent=2).encode())
        with ws.transaction() as db:
            if db.execute("SELECT 1 FROM primitives WHERE name = ?", (name,)).fetchone():
                raise PrimerError(f"primitive {name!r} already exists (stored meanwhile by another command)")
            staged.place(rel)
            db.execute(
                "INSERT INTO primitives (name, kind, goal_id, disc_id, job_id, path, config, steps,"
                " seconds, created_at) VALUES (?,?,?,?,?,?,?,?,?,?)",
                (name, kind, goal_id, disc_id, job_id, rel, json.dumps(raw), steps, seconds, time.time()),
            )
    return get_primitive(ws, name)


def _plain_actor(model: PPO) -> list[tuple[torch.Tensor, torch.Tensor]] | None:
    """The actor of SB3's default MLP policy on a flat Box observation as (weight, bias) per
    layer, tanh between them; None for any other policy. `F.linear` and `torch.tanh` are what
    those modules run, so the numbers are the same to the bit, without the modules' call
    overhead (40% of a preview's forward pass, measured)."""
    policy = model.policy
    extractor = getattr(policy, "pi_features_extractor", None)
    net = getattr(getattr(policy, "mlp_extractor", None), "policy_net", None)
    head = getattr(policy, "action_net", None)
    if not (
        isinstance(model.observation_space, spaces.Box)
        and len(model.observation_space.shape) == 1
        and isinstance(extractor, FlattenExtractor)
        and isinstance(net, torch.nn.Sequential)
        and isinstance(head, torch.nn.Linear)
    ):
        return None
    mods = list(net)
    linear = mods[0::2]
    if (
        not all(isinstance(m, torch.nn.Linear) for m in linear)
        or not all(isinstance(m, torch.nn.Tanh) for m in mods[1::2])
        or len(mods) % 2
    ):
        return None
    layers: list[torch.nn.Linear] = [*linear, head]  # type: ignore[list-item]  # checked above
    return [(m.weight, m.bias) for m in layers]


class PrimitivePolicy:
    """A primitive as a `Policy`: batched, with its own sampling RNG."""

    def __init__(
        self, model: PPO, name: str, deterministic: bool = False, info: PrimitiveInfo | None = None
    ) -> None:
        self.info = info
        self.name = name
        self.model = model
        self.deterministic = deterministic
        self.rng = np.random.default_rng(0)
        self._layers = _plain_actor(model)

    def reset(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)

    def _distribution(self, obs: np.ndarray) -> Any:
        with torch.no_grad():
            t = torch.as_tensor(np.asarray(obs, dtype=np.float32).reshape(len(obs), -1))
            return self.model.policy.get_distribution(t).distribution

    def probs(self, obs: np.ndarray) -> np.ndarray:
        """The action probabilities, by the same torch operations as SB3's Categorical (so the
        same numbers to the bit) without building the distribution object, which cost about a
        quarter of a preview step (measured)."""
        policy = self.model.policy
        if not isinstance(self.model.action_space, spaces.Discrete):
            raise PrimerError(f"primitive {self.name!r} does not have discrete actions")
        with torch.no_grad():
            t = torch.as_tensor(np.asarray(obs, dtype=np.float32).reshape(len(obs), -1))
            if self._layers is not None:  # the same operations, without the modules' calls
                logits = t
                for weight, bias in self._layers[:-1]:
                    logits = torch.tanh(F.linear(logits, weight, bias))
                logits = F.linear(logits, *self._layers[-1])
            else:
                features = BaseModel.extract_features(policy, t, policy.pi_features_extractor)  # as SB3
                logits = policy.action_net(policy.mlp_extractor.forward_actor(features))
            logits = logits - logits.logsumexp(dim=-1, keepdim=True)
            return np.asarray(torch.softmax(logits, dim=-1).numpy(), dtype=np.float64)

    def act_batch(self, obs: np.ndarray) -> np.ndarray:
        """One action per row of `obs`: the most likely, or sampled with this policy's own RNG
        (continuous actions clipped to the action space, as SB3 does before stepping)."""
        space = self.model.action_space
        if isinstance(space, spaces.Box):
            dist = self._distribution(obs)
            mean = np.asarray(dist.mean.numpy(), dtype=np.float64)
            if not self.deterministic:
                mean = mean + np.asarray(dist.stddev.numpy()) * self.rng.standard_normal(mean.shape)
            return np.clip(mean, space.low, space.high).astype(np.float32)
        p = self.probs(obs)
        if self.deterministic:
            best: np.ndarray = p.argmax(axis=1)
            return best
        u = self.rng.random((len(p), 1))
        sampled: np.ndarray = np.minimum((p.cumsum(axis=1) < u).sum(axis=1), p.shape[1] - 1)
        return sampled

    def act(self, obs: np.ndarray) -> Any:
        a = self.act_batch(np.asarray(obs)[None])[0]
        return int(a) if np.ndim(a) == 0 else a


def env_spaces(ws: Workspace) -> Spaces:
    env = make_env(ws.env_id, ws.env_kwargs)
    try:
        return env.observation_space, env.action_space
    finally:
        env.close()


def load_model(ws: Workspace, info: PrimitiveInfo) -> PPO:
    if info.kind == "over":  # its actions pick primitives, not the env's actions
        raise PrimerError(
            f"{info.name!r} is a policy over primitives: it is evaluated, recorded, previewed and"
            " exported as one policy, but not yet cloned, judged or put on another's menu"
        )
    directory = ws.folder(info.path)
    # A primitive saved by an older Primer has only an SB3 zip, read against the env's spaces.
    spaces_ = env_spaces(ws)
    model = load_ppo(directory, spaces_=None if stored(directory) else spaces_)
    if model.observation_space.shape != spaces_[0].shape or model.action_space != spaces_[1]:
        raise PrimerError(
            f"primitive {info.name!r} was trained on observations {model.observation_space.shape} and "
            f"actions {model.action_space}, but {ws.env_id} now gives {spaces_[0].shape} and "
            f"{spaces_[1]} (its env kit changed what it shows); train it again"
        )
    return model


def load_policy(ws: Workspace, name: str, deterministic: bool = False) -> PrimitivePolicy:
    info = get_primitive(ws, name)
    return PrimitivePolicy(load_model(ws, info), info.name, deterministic, info)


def export_primitive(ws: Workspace, name: str, out: Path | str, force: bool = False) -> PrimitiveInfo:
    info = get_primitive(ws, name)
    out = check_output(out, force, ws.root)
    if out.suffix != ".zip":
        raise PrimerError(f"--out must end in .zip (SB3 adds it otherwise): {out}")
    model = load_model(ws, info)
    write_with(out, lambda fh: export_zip(model, fh))
    return info
