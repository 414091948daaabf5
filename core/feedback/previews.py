"""Previews: what each primitive of a menu would do over the next N steps, from the exact state.

A state is `(seed, action prefix)` (docs/method.md); an env is put there by replay,
and a preview consumes it. `EnvPool` keeps spare envs at known states: the env
a preview ends in is a spare at that preview's end, and `prefetch` builds more
while nobody is waiting (a person watches previews for seconds), so the next
decision starts from ready envs instead of replaying the whole prefix.

`PreviewRunner` computes previews in this process; `PreviewPool` spreads the
menu over worker processes (`core.feedback.preview_worker`) with the same interface.
Each preview samples its policy with its own seed, so it can be recomputed
exactly from what is stored.
"""

import hashlib
from collections import OrderedDict
from typing import Any, Protocol

import numpy as np
from gymnasium import spaces

from core.common.errors import PrimerError
from core.common.lists import comma_list
from core.envs.env import action_space_of, as_actions, make_env
from core.envs.kits import kit_for
from core.envs.kits.base import Thumbnailer
from core.envs.thumbs import thumbnailer_for
from core.store.comparisons import Segment
from core.store.demonstrations import MAX_MENU, MenuItem
from core.store.option_ends import GoalEnd, RunEnd
from core.store.replay import age_decorations, env_action
from core.store.workspace import Workspace


def repeat_items(ws: Workspace) -> list[tuple[str, str]]:
    """The env's own actions as menu items (`repeat:A`, each with its name where the kit has
    one), for an env with at most `MAX_MENU` discrete actions; none otherwise."""
    env = make_env(ws.env_id, ws.env_kwargs)
    space = env.action_space
    env.close()
    if not isinstance(space, spaces.Discrete) or space.n > MAX_MENU:
        return []
    kit = kit_for(ws.env_id)
    out = []
    for a in range(int(space.start), int(space.start + space.n)):
        name = kit.action_name(a)
        out.append((f"repeat:{a}", f"repeat:{a} ({name})" if name else f"repeat:{a}"))
    return out


def parse_menu(ws: Workspace, spec: str | list[str] | None, ends: GoalEnd | None = None) -> list[MenuItem]:
    """`"stabilize,left,repeat:0"` -> menu items, checked against the workspace; None: every
    primitive of the workspace. A goal primitive runs as an option by the rule it was trained
    with, or by `ends` where given (then every primitive on the menu must be a goal's)."""
    from core.learn.goal_options import stored_end
    from core.learn.primitives import get_primitive, list_primitives

    if spec is None:
        spec = [p.name for p in list_primitives(ws)]
        if not spec:
            raise PrimerError("no primitives yet to demonstrate with: train some (`primer train-primitive`)")
        if len(spec) > MAX_MENU:
            raise PrimerError(
                f"the workspace has {len(spec)} primitives; pick at most {MAX_MENU} with --primitives"
            )
    parts = (
        list(comma_list(spec, "the menu"))
        if isinstance(spec, str)
        else [p.strip() for p in spec if p.strip()]
    )
    if not parts:
        raise PrimerError("the menu is empty: name primitives, e.g. --primitives stabilize,left,right,drop")
    if len(parts) > MAX_MENU:
        raise PrimerError(f"at most {MAX_MENU} menu items (keys 1-9), got {len(parts)}")
    env = make_env(ws.env_id, ws.env_kwargs)
    space = env.action_space
    env.close()
    items = []
    for p in parts:
        if p.startswith("repeat:"):
            try:
                a = int(p.split(":", 1)[1])
            except ValueError:
                raise PrimerError(f"{p!r}: repeat takes an action number, e.g. repeat:0") from None
            if not isinstance(space, spaces.Discrete) or not space.contains(a):
                raise PrimerError(f"{p!r}: {a} is not an action of {ws.env_id} ({space})")
            items.append(MenuItem("repeat", action=a, action_name=kit_for(ws.env_id).action_name(a) or ""))
        else:
            info = get_primitive(ws, p)  # a clear error naming the known primitives
            if ends is not None and info.kind != "goal":
                raise PrimerError(f"{p!r} is not a goal's primitive, so it cannot end at its goal")
            items.append(MenuItem("primitive", name=p, ends=ends or stored_end(ws, p)))
    if len({i.label for i in items}) != len(items):
        raise PrimerError("a menu item appears twice")
    return items


def state_key(seed: int, prefix: np.ndarray) -> tuple[int, int, str]:
    return (
        int(seed),
        len(prefix),
        hashlib.blake2b(np.ascontiguousarray(prefix).tobytes(), digest_size=12).hexdigest(),
    )


class EnvPool:
    """Spare envs at known states; `take` replays when none is ready."""

    def __init__(
        self, env_id: str, env_kwargs: dict[str, Any], render: bool = False, limit: int = 48
    ) -> None:
        self.env_id, self.env_kwargs, self.render, self.limit = env_id, env_kwargs, render, limit
        self._spares: OrderedDict[tuple[int, int, str], list[tuple[Any, np.ndarray]]] = OrderedDict()
        self.replayed_steps = 0

    def count(self, seed: int, prefix: np.ndarray) -> int:
        return len(self._spares.get(state_key(seed, prefix), []))

    def take(self, seed: int, prefix: np.ndarray) -> tuple[Any, np.ndarray]:
        """An env at the state (and its observation); nobody else holds it."""
        key = state_key(seed, prefix)
        spares = self._spares.get(key)
        if spares:
            env_obs = spares.pop()
            if not spares:
                del self._spares[key]
            return env_obs
        return self._replay(seed, prefix)

    def give(self, seed: int, prefix: np.ndarray, env: Any, obs: np.ndarray) -> None:
        key = state_key(seed, prefix)
        self._spares.setdefault(key, []).append((env, obs))
        self._spares.move_to_end(key)
        while sum(len(v) for v in self._spares.values()) > self.limit:
            _, old = next(iter(self._spares.items()))
            env_old, _ = old.pop(0)
            env_old.close()
            if not old:
                self._spares.popitem(last=False)

    def fill(self, seed: int, prefix: np.ndarray, count: int) -> bool:
        """Build one more spare if fewer than `count` are ready; False when nothing was needed."""
        if self.count(seed, prefix) >= count:
            return False
        env, obs = self._replay(seed, prefix)
        self.give(seed, prefix, env, obs)
        return True

    def _replay(self, seed: int, prefix: np.ndarray) -> tuple[Any, np.ndarray]:
        env = make_env(self.env_id, self.env_kwargs, render=self.render)
        obs, _ = env.reset(seed=int(seed))
        for a in prefix:
            if self.render:
                age_decorations(env)
            obs, *_ = env.step(env_action(a))
        self.replayed_steps += len(prefix)
        return env, obs

    def close(self) -> None:
        for spares in self._spares.values():
            for env, _ in spares:
                env.close()
        self._spares.clear()


class Previewer(Protocol):
    """Computes previews of menu items from a state; local or spread over processes."""

    menu: list[MenuItem]

    def run(
        self, seed: int, prefix: np.ndarray, steps: int, rng_seeds: list[int], thumb_width: int | None = None
    ) -> list[Segment]: ...

    def prefetch(self, states: list[tuple[int, np.ndarray]]) -> None: ...

    def close(self) -> None: ...


class PreviewRunner:
    """Previews in this process. `items` restricts which menu items it computes."""

    def __init__(self, ws: Workspace, menu: list[MenuItem], items: list[int] | None = None) -> None:
        from core.learn.goal_options import option_for
        from core.learn.over_policy import load_any_policy

        self.menu = menu
        self.env_id, self.env_kwargs = ws.env_id, ws.env_kwargs
        self.items = list(range(len(menu))) if items is None else items
        self.policies = {
            i: load_any_policy(ws, menu[i].name) for i in self.items if menu[i].kind == "primitive"
        }
        self.options = {i: option_for(ws, menu[i].name, end) for i in self.policies if (end := menu[i].ends)}
        self._thumbs: dict[int, Thumbnailer] = {}
        render = thumbnailer_for(self.env_id).needs_render_mode
        self.pool = EnvPool(self.env_id, self.env_kwargs, render=render)
        self.kit = kit_for(self.env_id)
        self.action_space = action_space_of(self.env_id, self.env_kwargs)
        self._pending: list[tuple[int, np.ndarray]] = []

    def thumbnailer(self, width: int) -> Thumbnailer:
        if width not in self._thumbs:
            self._thumbs[width] = thumbnailer_for(self.env_id, width)
        return self._thumbs[width]

    def run(
        self, seed: int, prefix: np.ndarray, steps: int, rng_seeds: list[int], thumb_width: int | None = None
    ) -> list[Segment]:
        """One preview per item of `self.items`, in that order; `rng_seeds` is indexed by menu position."""
        self._pending = []
        return [self.preview(i, seed, prefix, steps, rng_seeds[i], thumb_width) for i in self.items]

    def preview(
        self, item: int, seed: int, prefix: np.ndarray, steps: int, rng_seed: int, thumb_width: int | None
    ) -> Segment:
        env, obs = self.pool.take(seed, prefix)
        spec = self.menu[item]
        policy = self.policies.get(item)
        if policy is not None:
            policy.reset(rng_seed)
        thumbs = self.thumbnailer(thumb_width) if thumb_width else None
        frames = [thumbs.draw(env, None)] if thumbs else []
        acts, obs_list, rews = [], [np.asarray(obs)], []
        term = trunc = success = False
        end = RunEnd(self.options.get(item), steps)
        while True:
            a = policy.act_batch(np.asarray(obs)[None])[0] if policy is not None else spec.action
            if self.pool.render:
                age_decorations(env)
            before = obs
            obs, r, term, trunc, info = env.step(env_action(np.asarray(a)))
            acts.append(a)
            obs_list.append(np.asarray(obs))
            rews.append(float(r))
            if thumbs:
                frames.append(thumbs.draw(env, a))
            if term or trunc:
                success = bool(self.kit.success(env, obs, float(r), bool(term), info))
                break
            if end.step(before, a, obs):
                break
        seg = Segment(
            env_id=self.env_id,
            seed=int(seed),
            prefix=np.asarray(prefix),
            actions=as_actions(acts, self.action_space),
            observations=np.asarray(obs_list, dtype=np.float32),
            rewards=np.asarray(rews, dtype=np.float64),
            terminated=bool(term),
            truncated=bool(trunc),
            label=spec.label,
            rng_seed=int(rng_seed) if policy is not None else None,
            success=success,
            frames=np.stack(frames) if frames else None,
            at_goal=end.at_goal,
        )
        if seg.ended:
            env.close()
        else:
            self.pool.give(seed, seg.end_prefix, env, obs)
        return seg

    @property
    def has_pending(self) -> bool:
        return bool(self._pending)

    def prefetch(self, states: list[tuple[int, np.ndarray]]) -> None:
        """Remember states a next decision may start from; `work` builds envs there."""
        self._pending = list(states)

    def work(self) -> bool:
        """Build one spare env for a pending state; False when all are ready."""
        for seed, prefix in self._pending:
            if self.pool.fill(seed, prefix, len(self.items)):
                return True
        self._pending = []
        return False

    def close(self) -> None:
        self.pool.close()


def rng_seed_for(policy_seed: int, decision: int, item: int, draw: int) -> int:
    """The sampling seed of one preview: a function of the demonstration's seed and its place."""
    return int(np.random.SeedSequence([policy_seed, decision, item, draw]).generate_state(1)[0])
