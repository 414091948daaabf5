"""Goal predicates shipped as data, for scripted labelling and hold rates.

A preset is `FILE:GOAL` (for example `lunarlander:stable`) naming
`data/presets/FILE.json`. Predicates are plain clauses on observation or action
components, or on a quantity of the observation the env's kit names (a measure, such as
MiniGrid's `key_distance`), so presets are data that can be read and extended without code,
and loading one never executes anything a kit does not ship.
"""

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from core.common.errors import PrimerError
from core.common.fileio import MAX_JSON_FILE, read_bounded
from core.common.jsonl import loads
from core.common.paths import PRESETS_DIR
from core.common.text import quoted, shown
from core.envs.kits.base import Measure
from core.envs.kits.registry import measures_of
from core.store.goal_settings import check_gamma, check_support_of

_OPS = ("lt", "gt", "le", "ge", "eq", "abs_lt", "abs_gt", "abs_le", "abs_ge")


@dataclass(frozen=True)
class Clause:
    source: str  # "obs", "action" or "measure" (a quantity of the observation its env kit gives)
    index: int  # the component; for a measure, 0
    op: str
    value: float
    measure: Measure | None = None

    def holds(self, obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
        if self.measure is not None:
            return self._compare(self.measure(obs))
        width = obs.shape[1] if self.source == "obs" else 1 if actions.ndim == 1 else actions.shape[1]
        if self.index >= width:
            raise PrimerError(
                f"a preset clause reads {self.source} component {self.index}, but there are {width}"
            )
        x = obs[:, self.index] if self.source == "obs" else _action_component(actions, self.index)
        return self._compare(x)

    def _compare(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x).astype(np.float64)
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
    ignore: tuple[int, ...] = ()
    """Observation components a goal made from this preset does not depend on."""
    absorbing: bool | None = None
    """Whether its primitive values an episode's end as staying there (None: by features)."""
    support_of: str | None = None
    """Whose range its discriminator trusts (`core.store.goal_settings.SUPPORT_OF`; None: the labels')."""
    gamma: float | None = None
    """The discount its primitive's PPO uses (None: PPO's default)."""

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


_FILE = re.compile(r"[a-z0-9][a-z0-9_-]{0,63}")
_FEATURES = ("obs", "obs+action")
_SETTINGS = ("ignore", "absorbing", "support_of", "gamma")
MAX_INDEX = 4096


def preset_file(file: str, directory: Path = PRESETS_DIR) -> Path:
    """The shipped preset file `file` names (never a path of the user's choosing)."""
    if not _FILE.fullmatch(file):
        raise PrimerError(f"preset file must be the name of a shipped preset file, not {file!r}")
    return directory / f"{file}.json"


def read_preset_file(path: Path) -> dict[str, Any]:
    try:  # a FIFO or a device there would never end; a huge file is not one Primer ships
        text = read_bounded(path, MAX_JSON_FILE).decode("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise PrimerError(f"{path} cannot be read as a preset file: {exc}") from None
    # Strict: no NaN, no integer of thousands of digits, no key twice (which would win is a guess).
    data = loads(text, str(path), "is not valid JSON")
    if not isinstance(data, dict) or not isinstance(data.get("goals", {}), dict):
        raise PrimerError(f"{path}: expected an object with a 'goals' object")
    if not isinstance(data.get("env_id", ""), str):
        raise PrimerError(f"{path}: 'env_id' must be text")
    return data


def available_presets(directory: Path = PRESETS_DIR) -> list[str]:
    names = []
    for path in sorted(directory.glob("*.json")):
        names += [f"{path.stem}:{g}" for g in read_preset_file(path).get("goals", {})]
    return names


def load_preset(name: str, directory: Path = PRESETS_DIR) -> Preset:
    if not isinstance(name, str) or ":" not in name:
        raise PrimerError(f"preset must be FILE:GOAL, for example cartpole:upright, not {name!r}")
    file, goal = name.split(":", 1)
    path = preset_file(file, directory)
    if not path.is_file():
        known = ", ".join(available_presets(directory)) or "none"
        raise PrimerError(f"no preset file {path} (presets: {known})")
    data = read_preset_file(path)
    spec = data.get("goals", {}).get(goal)
    if spec is None:
        known = ", ".join(available_presets(directory)) or "none"
        raise PrimerError(f"no preset {name!r} (presets: {known})")
    where = f"{path}: goal {goal!r}"
    if not isinstance(spec, dict) or set(spec) - {"features", "description", "all", *_SETTINGS}:
        raise PrimerError(
            f"{where} must be an object with features, description, all and optionally {', '.join(_SETTINGS)}"
        )
    features, description, clauses = spec.get("features", "obs"), spec.get("description", ""), spec.get("all")
    if features not in _FEATURES or not isinstance(description, str):
        raise PrimerError(f"{where}: features must be one of {', '.join(_FEATURES)}, description text")
    if not isinstance(clauses, list) or not clauses:
        raise PrimerError(f"{where}: 'all' must be a non-empty list of clauses")
    env_id = data.get("env_id", "")
    parsed = tuple(_clause(c, where, env_id) for c in clauses)
    if features == "obs" and any(c.source == "action" for c in parsed):
        raise PrimerError(f"{where}: a clause judges the action, so features must be obs+action")
    ignore, absorbing = spec.get("ignore", []), spec.get("absorbing")
    if not isinstance(ignore, list) or any(
        isinstance(i, bool) or not isinstance(i, int) or not 0 <= i < MAX_INDEX for i in ignore
    ):
        raise PrimerError(f"{where}: ignore must be a list of component indices from 0 to {MAX_INDEX - 1}")
    if absorbing is not None and not isinstance(absorbing, bool):
        raise PrimerError(f"{where}: absorbing must be true, false or absent")
    support_of, gamma = spec.get("support_of"), spec.get("gamma")
    try:
        check_support_of(support_of)
        check_gamma(gamma)
    except PrimerError as exc:
        raise PrimerError(f"{where}: {exc}") from None
    return Preset(
        name=name,
        env_id=env_id,
        features=features,
        description=description,
        clauses=parsed,
        ignore=tuple(sorted(set(ignore))),
        absorbing=absorbing,
        support_of=support_of,
        gamma=None if gamma is None else float(gamma),
    )


def presets_for(env_id: str, directory: Path = PRESETS_DIR) -> dict[str, Preset]:
    """The shipped presets of `env_id` by goal name: what the tool proposes for a new goal of
    that name (its features and settings). The first file that names a goal wins."""
    out: dict[str, Preset] = {}
    for name in available_presets(directory):
        goal = name.split(":", 1)[1]
        if goal not in out and (preset := load_preset(name, directory)).env_id == env_id:
            out[goal] = preset
    return out


def matching_preset(env_id: str, goal: str, directory: Path = PRESETS_DIR) -> Preset | None:
    """The shipped preset for `env_id` named `goal`, if there is one."""
    return presets_for(env_id, directory).get(goal)


def _clause(raw: Any, where: str, env_id: str) -> Clause:
    if not isinstance(raw, dict):
        raise PrimerError(f"{where} has a malformed clause {shown(repr(raw), 200)}")
    sources = [k for k in raw if k in ("obs", "action", "measure")]
    ops = [k for k in raw if k in _OPS]
    if len(sources) != 1 or len(ops) != 1 or len(raw) != 2:
        raise PrimerError(f"{where} has a malformed clause {shown(repr(raw), 200)}")
    index, value = raw[sources[0]], raw[ops[0]]
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise PrimerError(f"{where}: clause {shown(repr(raw), 200)} needs a finite number")
    if sources[0] == "measure":
        return Clause("measure", 0, ops[0], float(value), _measure(index, where, env_id))
    if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < MAX_INDEX:
        raise PrimerError(
            f"{where}: clause {shown(repr(raw), 200)} needs a component index from 0 to {MAX_INDEX - 1}"
        )
    return Clause(sources[0], index, ops[0], float(value))


def _measure(name: Any, where: str, env_id: str) -> Measure:
    given = measures_of(env_id) if env_id else {}
    if not isinstance(name, str) or name not in given:
        there = f"it gives {', '.join(sorted(given))}" if given else "it gives none"
        raise PrimerError(
            f"{where}: a clause measures {quoted(str(name), 40)}, which the env kit of"
            f" {quoted(env_id, 80) if env_id else 'no env_id'} does not give ({there})"
        )
    return given[name]
