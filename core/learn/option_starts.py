"""Where an option ends at its goal, as states another primitive's training starts from.

A curriculum of goals trains each primitive where the one before it leaves off: "open the
door" from the states where "fetch the key" has the key, not from the env's start, where
opening the door means fetching the key first (docs/doorkey.md). The earlier primitive, run as
its option (`core.store.option_ends`) from fresh resets, ends at its goal on some of them;
each such end is a start state (`core.learn.start_states`): the reset seed and the action
prefix that reaches it, replayed exactly. A run that ends at its cap, or whose episode ends,
is not a start.
"""

from collections.abc import Callable
from typing import Any

import numpy as np

from core.common.errors import Bound, PrimerError
from core.envs.env import make_env
from core.learn.option_chain import chain_of, chain_runs
from core.learn.options_env import MenuRun
from core.learn.start_states import StartState
from core.store.option_ends import RunEnd, run_seed
from core.store.replay import env_action
from core.store.workspace import Workspace

START_RUNS = Bound(1, 2000, "each is a run of the option before training starts")
DEFAULT_START_RUNS = 100
"""Runs of the earlier option that make the start states: enough different layouts that PPO
does not learn one, few enough to take seconds."""


def option_end_starts(
    ws: Workspace, name: str, runs: int, first_seed: int, stop: Callable[[], bool] | None = None
) -> list[StartState] | None:
    """The states where primitive `name`, run as its option from `runs` resets (`first_seed`,
    `first_seed + 1`, ...), ended at its goal: at most one a run, none from a run that did not.
    A primitive itself trained after another runs after its chain (`core.learn.option_chain`),
    each option of it from where the one before ended; a run whose chain stops short is none.
    None once `stop()` says so (a cancelled job), checked before each run."""
    START_RUNS.check("runs of the option before", runs)
    names = chain_of(ws, name)
    chain = chain_runs(ws, names, last_too=True)
    env: Any = make_env(ws.env_id, ws.env_kwargs)
    out: list[StartState] = []
    try:
        for seed in range(first_seed, first_seed + runs):
            if stop is not None and stop():
                return None
            obs, _ = env.reset(seed=seed)
            actions: list[Any] = []
            for k, run in enumerate(chain):
                obs, reached = _run_option(env, run, np.asarray(obs), run_seed(seed, k), actions)
                if not reached:
                    break
            else:
                out.append(StartState(seed, np.asarray(actions)))
    finally:
        env.close()
    if not out:
        how = f"after {' then '.join(names[:-1])}" if len(names) > 1 else "from the env's start"
        raise PrimerError(
            f"{name!r} did not end at its goal in any of {runs} runs {how}: there is nowhere to"
            " start from (train it further, or start from the env's own start)"
        )
    return out


def _run_option(env: Any, run: MenuRun, obs: np.ndarray, seed: int, actions: list[Any]) -> tuple[Any, bool]:
    """Run `run`'s option from `obs` until it ends, its actions appended to `actions`: the last
    observation, and whether it ended at its goal (not at its cap, nor with the episode)."""
    run.policy.reset(seed)
    end = RunEnd(run.option, 1)
    while True:
        a = run.policy.act_batch(obs[None])[0]
        before = obs
        obs, _, term, trunc, _ = env.step(env_action(np.asarray(a)))
        obs = np.asarray(obs)
        actions.append(a)
        if term or trunc:  # the episode is over: nothing to start from
            return obs, False
        if end.step(before, a, obs):
            return obs, bool(end.at_goal)
