"""The scripted demonstrator: a stand-in for a person who sees where each preview is heading.

A plan (`FILE:PLAN` in `data/presets/FILE.json`, e.g. `lunarlander:land`) names a
controller of the env's kit and a bonus. A preview's value is its env return plus
an estimate of what is still to come from its last state: the controller flown
from there to the episode's end, plus the bonus if that end (or the preview's
own) is a success. With `depth` 2 the estimate first takes the best next menu item from
the preview's end, then the controller (greedy on the segment's own return
hovers to the time limit; one level of look-ahead is fooled by noisy
primitives). A plan without a controller looks ahead through menu items only, so
any env can be demonstrated by script. The demonstrator picks the preview of
highest value.
"""

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from core.common.errors import Bound, PrimerError
from core.common.paths import PRESETS_DIR
from core.common.seeds import check_data_seeds
from core.envs.kits import Controller, EnvKit, kit_for
from core.feedback.demonstration import DemoSession
from core.feedback.previews import PreviewRunner, rng_seed_for
from core.store.comparisons import Segment, list_comparisons
from core.store.demonstrations import MenuItem
from core.store.episodes import reserve_seeds
from core.store.presets import preset_file, read_preset_file
from core.store.workspace import Workspace

DEPTH = Bound(1, 4, "each level of look-ahead previews every menu item from every preview's end")
DEMONSTRATIONS = Bound(1, 1000, "each one is stored with its comparisons")


@dataclass(frozen=True)
class Plan:
    name: str
    env_id: str
    controller: str | None
    success_bonus: float
    depth: int
    description: str
    look_ahead: str = "return"
    """How the judge values what is still to come from a segment's end: "return", the plan's
    controller's return flown from there (plus the bonus for a success); "steps", how few steps
    the controller still needs to a success, as a person sees how far a clip ends from done
    without knowing how long its episode has run (an env that pays less the later it is
    reached, like MiniGrid's, makes the return depend on that)."""


LOOK_AHEADS = ("return", "steps")


def load_plan(name: str) -> Plan:
    if ":" not in name:
        raise PrimerError(f"a plan is FILE:PLAN, for example cartpole:balance, not {name!r}")
    file, plan = name.split(":", 1)
    path = preset_file(file)
    data = read_preset_file(path) if path.is_file() else {}
    plans = data.get("plans", {})
    spec = plans.get(plan) if isinstance(plans, dict) else None
    if spec is None:
        known = [
            f"{p.stem}:{k}"
            for p in sorted(PRESETS_DIR.glob("*.json"))
            for k in read_preset_file(p).get("plans", {})
        ]
        raise PrimerError(f"no plan {name!r} (plans: {', '.join(known) or 'none'})")
    env_id = str(data.get("env_id", ""))
    controllers = kit_for(env_id).controllers()
    # No controller: the look-ahead is menu items only (any env can be demonstrated so).
    if not isinstance(spec, dict) or (
        spec.get("controller") is not None and spec["controller"] not in controllers
    ):
        controller = spec.get("controller") if isinstance(spec, dict) else spec
        have = ", ".join(controllers) or "none"
        raise PrimerError(
            f"plan {name!r}: unknown controller {controller!r} (the {env_id or 'generic'} kit has {have})"
        )
    # `landing_bonus` is the key's older name.
    bonus = spec.get("success_bonus", spec.get("landing_bonus", 0.0))
    depth, about = spec.get("depth", 1), spec.get("description", "")
    look = spec.get("look_ahead", "return")
    if look not in LOOK_AHEADS:
        raise PrimerError(f"plan {name!r}: look_ahead is one of {', '.join(LOOK_AHEADS)}, not {look!r}")
    if (
        isinstance(bonus, bool)
        or not isinstance(bonus, int | float)
        or not math.isfinite(bonus)
        or isinstance(depth, bool)
        or not isinstance(depth, int)
        or not DEPTH.lo <= depth <= DEPTH.hi
        or not isinstance(about, str)
    ):
        raise PrimerError(f"plan {name!r}: success_bonus must be a number, depth 1 to 4, description text")
    return Plan(
        name=name,
        env_id=env_id,
        controller=spec.get("controller"),
        success_bonus=float(bonus),
        depth=depth,
        description=about,
        look_ahead=str(look),
    )


def fly(env: Any, obs: Any, controller: Controller, kit: EnvKit) -> tuple[float, int, bool]:
    """`controller` from this state to the episode's end: its return, its steps, and whether the
    end is a success."""
    total, steps = 0.0, 0
    while True:
        obs, r, term, trunc, info = env.step(controller(env, obs))
        total, steps = total + float(r), steps + 1
        if term or trunc:
            return total, steps, bool(kit.success(env, obs, float(r), bool(term), info))


def fly_to_end(env: Any, obs: Any, controller: Controller, kit: EnvKit, bonus: float) -> float:
    """`controller`'s return from this state to the episode's end, plus `bonus` for a success."""
    total, _, success = fly(env, obs, controller, kit)
    return total + (bonus if success else 0.0)


class ScriptedDemonstrator:
    """Chooses among a session's previews by look-ahead value."""

    def __init__(
        self,
        runner: PreviewRunner,
        plan: Plan,
        depth: int | None = None,
        seed: int = 0,
        mistake: float = 0.0,
    ) -> None:
        self.runner, self.plan = runner, plan
        self.depth = DEPTH.check("the look-ahead depth", plan.depth if depth is None else depth)
        if not 0.0 <= mistake <= 1.0:
            raise PrimerError(f"a demonstrator's mistake rate is in [0, 1], not {mistake}")
        self.mistake = mistake
        """Chance that a choice is another item than the best, drawn uniformly (a person's slip)."""
        self._slips = np.random.default_rng([seed, 15485863])
        self.kit = kit_for(plan.env_id)
        self.controller = self.kit.controllers()[plan.controller] if plan.controller else None
        self.seed = seed
        self._calls = 0

    def value(self, seg: Segment, depth: int) -> float:
        if seg.ended:
            return seg.ret + (self.plan.success_bonus if seg.success else 0.0)
        if depth <= 1:
            return seg.ret + self.rollout(seg)
        self._calls += 1
        seeds = [rng_seed_for(self.seed, self._calls, i, 0) for i in range(len(self.runner.menu))]
        nexts = self.runner.run(seg.seed, seg.end_prefix, len(seg.actions), seeds)
        return seg.ret + max(self.value(n, depth - 1) for n in nexts)

    def rollout(self, seg: Segment) -> float:
        """The controller from the segment's end to the episode's end: its return plus the bonus
        (nothing without a controller)."""
        if self.controller is None:
            return 0.0
        env, obs = self.runner.pool.take(seg.seed, seg.end_prefix)
        try:
            return fly_to_end(env, obs, self.controller, self.kit, self.plan.success_bonus)
        finally:
            env.close()

    def choose(self, previews: list[Segment]) -> int:
        best = int(np.argmax([self.value(s, self.depth) for s in previews]))
        if len(previews) > 1 and self.mistake > 0 and self._slips.random() < self.mistake:
            other = int(self._slips.integers(len(previews) - 1))
            return other if other < best else other + 1
        return best


def run_scripted(
    ws: Workspace,
    plan_name: str,
    menu: list[MenuItem],
    episodes: int,
    seed: int | None = None,
    segment: int = 20,
    depth: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    mistake: float = 0.0,
) -> dict[str, Any]:
    """Run `episodes` scripted demonstrations from consecutive reset seeds (each choice a slip
    with probability `mistake`); a summary."""
    DEMONSTRATIONS.check("--episodes", episodes)
    plan = load_plan(plan_name)
    if plan.env_id and plan.env_id != ws.env_id:
        raise PrimerError(f"plan {plan_name!r} is for {plan.env_id}, this workspace is {ws.env_id}")
    if seed is not None:
        check_data_seeds(seed, episodes)
    # Claimed, so that demonstrations run side by side never share a seed.
    first = reserve_seeds(ws, episodes) if seed is None else seed
    runner = PreviewRunner(ws, menu)
    who = f"scripted:{plan_name}"
    t0 = time.monotonic()
    demos = []
    try:
        chooser = ScriptedDemonstrator(runner, plan, depth, seed=first, mistake=mistake)
        for k in range(episodes):
            session = DemoSession(ws, menu, segment, seed=first + k, who=who, previewer=runner)
            while not session.done:
                t = time.monotonic()
                previews = session.previews(prefetch=False)
                option = chooser.choose(previews)
                session.choose(option, seconds=time.monotonic() - t)
            demos.append(session.stop())
            if progress:
                progress(k + 1, episodes)
    finally:
        runner.close()
    choices = sum(d.choices for d in demos)
    return {
        "plan": plan_name,
        "depth": depth if depth is not None else plan.depth,
        "segment": segment,
        "menu": [m.label for m in menu],
        "episodes": episodes,
        "succeeded": sum(d.success for d in demos),
        "choices": choices,
        "comparisons": sum(len(list_comparisons(ws, demo_id=d.id)) for d in demos),
        "seconds": round(time.monotonic() - t0, 1),
        "demos": [d.to_json() for d in demos],
    }
