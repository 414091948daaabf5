"""A policy over primitives, acting as one flat policy: it picks a primitive of its menu, runs it
to its end (`core.learn.options_env`: an option at its goal or cap, another after its segment),
then picks the next. It keeps which run is going and how far, so it acts in one episode at a
time (`stateful`): reset at the start of each, then one observation a step. Its runs sample with
seeds of the reset seed and the decision, as the env it was trained in does.

Its menu may hold policies over primitives too, so demonstrations and policies compose level by
level: such an item runs a fixed segment, picking its own primitives inside it, and starts
afresh at its next choice. A policy whose menu's primitives act in the env is level 1; each
level of nesting adds one, up to `MAX_LEVEL`.
"""

from typing import Any

import numpy as np

from core.common.errors import PrimerError
from core.learn.goal_options import option_of
from core.learn.options_env import MenuRun
from core.learn.over_runner import MAX_LEVEL
from core.learn.policy_store import load_ppo
from core.learn.primitive_config import OverConfig
from core.learn.primitives import PrimitiveInfo, PrimitivePolicy, get_primitive, load_policy
from core.store.option_ends import RunEnd, run_seed
from core.store.workspace import Workspace


class OverPolicy:
    """`top` picks runs of `runs`; see the module's note."""

    stateful = True

    def __init__(
        self,
        top: PrimitivePolicy,
        runs: list[MenuRun],
        segment: int,
        name: str,
        info: PrimitiveInfo | None = None,
    ) -> None:
        self.top, self.runs, self.segment, self.info = top, runs, segment, info
        self.name = name
        self.reset(0)

    def reset(self, seed: int) -> None:
        self.top.reset(seed)
        self._seed, self._decision = int(seed), 0
        self._run: int | None = None
        self._end: RunEnd | None = None
        self._last: tuple[np.ndarray, Any] | None = None

    @property
    def run_name(self) -> str | None:
        """The primitive running now (None before the first step)."""
        return None if self._run is None else self.runs[self._run].name

    def act_batch(self, obs: np.ndarray) -> np.ndarray:
        if len(obs) != 1:
            raise PrimerError(f"{self.name!r} is a policy over primitives: it acts in one episode at a time")
        o = np.asarray(obs[0])
        if self._end is not None and self._last is not None and self._end.step(*self._last, o):
            self._run = None  # the step just taken ended the run
        if self._run is None:
            self._start(o)
        assert self._run is not None
        a = self.runs[self._run].policy.act_batch(o[None])[0]
        self._last = (o, a)
        return np.asarray([a])

    def act(self, obs: np.ndarray) -> Any:
        a = self.act_batch(np.asarray(obs)[None])[0]
        return int(a) if np.ndim(a) == 0 else a

    def _start(self, o: np.ndarray) -> None:
        self._run = int(self.top.act_batch(o[None])[0])
        run = self.runs[self._run]
        run.policy.reset(run_seed(self._seed, self._decision))
        self._decision += 1
        self._end = RunEnd(run.option, self.segment)


def load_any_policy(ws: Workspace, name: str, deterministic: bool = False) -> "PrimitivePolicy | OverPolicy":
    """Primitive `name` as a policy, whatever its kind: a policy over primitives with its menu
    loaded, level by level (each acting the same way: its most likely actions, or sampled)."""
    level_of(ws, name)  # a stored menu too deep, or naming itself, is refused before loading any
    return _load(ws, name, deterministic)


def _load(ws: Workspace, name: str, deterministic: bool) -> "PrimitivePolicy | OverPolicy":
    info = get_primitive(ws, name)
    if info.kind != "over":
        return load_policy(ws, name, deterministic)
    config, model = load_top(ws, info)
    runs = [MenuRun(n, _load(ws, n, deterministic), option_of(ws, n)) for n in config.menu]
    return OverPolicy(PrimitivePolicy(model, name, deterministic, info), runs, config.segment, name, info)


def level_of(ws: Workspace, name: str, _depth: int = 0) -> int:
    """0 for a primitive that acts in the env; for a policy over primitives one more than the
    highest level of its menu. Deeper than `MAX_LEVEL` (a stored menu that names its own policy
    among them) is an error."""
    info = get_primitive(ws, name)
    if info.kind != "over":
        return 0
    if _depth >= MAX_LEVEL:
        raise PrimerError(
            f"{name!r} nests policies over primitives more than {MAX_LEVEL} levels deep"
            " (in primer.sqlite; run `primer doctor`)"
        )
    menu = info.config_as(OverConfig).menu  # empty only if edited: `load_top` says so
    return 1 + max((level_of(ws, n, _depth + 1) for n in menu), default=0)


def check_menu(ws: Workspace, menu: tuple[str, ...] | list[str]) -> None:
    """A new policy over `menu` would be at most `MAX_LEVEL` levels: each item is there, and a
    policy over primitives among them is below the top level."""
    for name in menu:
        if level_of(ws, name) >= MAX_LEVEL:
            raise PrimerError(
                f"{name!r} is a policy over primitives {MAX_LEVEL} levels deep: a menu takes"
                f" policies over primitives up to {MAX_LEVEL - 1} levels"
            )


def load_top(ws: Workspace, info: PrimitiveInfo) -> tuple[OverConfig, Any]:
    """A policy over primitives' record and its top policy, which must choose among as many
    actions as its menu has primitives (a row changed underneath may say otherwise)."""
    config = info.config_as(OverConfig)
    model = load_ppo(ws.folder(info.path))
    if getattr(model.action_space, "n", None) != len(config.menu):
        raise PrimerError(
            f"{info.name!r} chooses among {model.action_space} but its menu has {len(config.menu)}"
            " primitives (in primer.sqlite; run `primer doctor`)"
        )
    return config, model
