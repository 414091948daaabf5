"""Goal predicates shipped as data, for scripted labelling and hold rates.

A preset is `FILE:GOAL` (for example `lunarlander:stable`) naming
`data/presets/FILE.json`. Predicates are plain clauses on observation or action
components, so presets are data that can be read and extended without code, and
loading one never executes anything.
"""

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from core.errors import PrimerError
from core.paths import PRESETS_DIR

_OPS = ("lt", "gt", "le", "ge", "eq", "abs_lt", "abs_gt", "abs_le", "abs_ge")


@dataclass(frozen=True)
class Clause:
    source: str  # "obs" or "action"
    index: int
    op: str
    value: float

    def holds(self, obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
        x = obs[:, self.index] if self.source == "obs" else _action_component(actions, self.index)
        x = x.astype(np.float64)
        v = self.value
        if self.op.startswith("abs_"):
            x = np.abs(x)
        op = self.op.removeprefix("abs_")
        if op == "lt":
            return x < v
        if op == "gt":
            return x > v
        if op == "le":
            return x <= v
        if op == "ge":
            return x >= v
        result: np.ndarray = x == v
        return result


def _action_component(actions: np.ndarray, index: int) -> np.ndarray:
    return actions if actions.ndim == 1 else actions[:, index]


@dataclass(frozen=True)
class Preset:
    """A named predicate: `holds(obs, actions)` gives one bool per step."""

    name: str
    env_id: str
    features: str
    description: str
    clauses: tuple[Clause, ...]

    @property
    def uses_action(self) -> bool:
        return any(c.source == "action" for c in self.clauses)

    def holds(self, obs: np.ndarray, actions: np.ndarray | None = None) -> np.ndarray:
        """Per-step truth for rows of `obs` (and the matching `actions`)."""
        obs = np.atleast_2d(obs)
        if self.uses_action and (actions is None or len(actions) != len(obs)):
            raise PrimerError(f"preset {self.name} needs one action per observation")
        acts = np.zeros(len(obs)) if actions is None else np.asarray(actions)
        out = np.ones(len(obs), dtype=bool)
        for clause in self.clauses:
            out &= clause.holds(obs, acts)
        return out


def available_presets(directory: Path = PRESETS_DIR) -> list[str]:
    names = []
    for path in sorted(directory.glob("*.json")):
        data = json.loads(path.read_text(encoding="utf-8"))
        names += [f"{path.stem}:{g}" for g in data.get("goals", {})]
    return names


def load_preset(name: str, directory: Path = PRESETS_DIR) -> Preset:
    if ":" not in name:
        raise PrimerError(f"preset must be FILE:GOAL, for example lunarlander:stable, not {name!r}")
    file, goal = name.split(":", 1)
    path = directory / f"{file}.json"
    known = ", ".join(available_presets(directory)) or "none"
    if not path.exists():
        raise PrimerError(f"no preset file {path} (presets: {known})")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise PrimerError(f"{path} is not valid JSON: {exc}") from None
    spec = data.get("goals", {}).get(goal)
    if spec is None:
        raise PrimerError(f"no preset {name!r} (presets: {known})")
    return Preset(
        name=name,
        env_id=data.get("env_id", ""),
        features=spec.get("features", "obs"),
        description=spec.get("description", ""),
        clauses=tuple(_clause(c, path, goal) for c in spec["all"]),
    )


def _clause(raw: dict[str, Any], path: Path, goal: str) -> Clause:
    source = "obs" if "obs" in raw else "action" if "action" in raw else None
    ops = [k for k in raw if k in _OPS]
    if source is None or len(ops) != 1:
        raise PrimerError(f"{path}: goal {goal!r} has a malformed clause {raw}")
    return Clause(source, int(raw[source]), ops[0], float(raw[ops[0]]))
