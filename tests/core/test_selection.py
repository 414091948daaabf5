"""Choosing among PPO candidates by their own objective."""

import json
import os
import signal
import time

import numpy as np

from core.feedback.selection import hold_score, hold_score_of, objective_of
from core.jobs import get_job, pump, resume_job, wait_job
from core.learn.discriminator import load_discriminator
from core.learn.evaluation import EvalConfig, run_episodes
from core.learn.primitive_config import GoalConfig
from core.learn.primitives import get_primitive, load_policy
from core.store.workspace import Workspace
from tests.core.ppo_helpers import ppo_spec, start, wait_until


class Half:
    """A stand-in discriminator that calls every state half a goal."""

    features = "obs"

    def score(self, obs: np.ndarray, actions: np.ndarray | None = None) -> np.ndarray:
        return np.full(len(obs), 0.5)

    prob = score


class FullThrottle:
    """Main engine only: flies up and never ends before a short time limit."""

    def reset(self, seed: int) -> None: ...

    def act_batch(self, obs: np.ndarray) -> np.ndarray:
        return np.full(len(obs), 2)


class EnginesOff:
    """Falls and crashes (terminates) within about 100 steps."""

    def reset(self, seed: int) -> None: ...

    def act_batch(self, obs: np.ndarray) -> np.ndarray:
        return np.zeros(len(obs), dtype=np.int64)


def test_objective_counts_the_absorbing_tail_only_when_asked(ws: Workspace) -> None:
    disc, horizon = Half(), 1000
    runs = run_episodes(ws, EnginesOff(), EvalConfig(episodes=3))
    assert objective_of(runs, disc, False, True, horizon) == 0.5  # every step earns the last state's 0.5
    assert 0.0 < objective_of(runs, disc, False, False, horizon) < 0.1  # only the ~100 steps it lived


def test_a_candidate_that_ends_early_scores_what_its_window_holds(ws: Workspace) -> None:
    """A goal done well and fast (the lander off the side, or down, within the window) is not
    scored down for the steps it did not live, as a score over the whole time limit was."""
    crash = run_episodes(ws, EnginesOff(), EvalConfig(episodes=3))
    assert max(len(e["actions"]) for e in crash) < 200 <= 1000
    assert hold_score_of(crash, Half(), EvalConfig()) == 0.5  # type: ignore[arg-type]
    assert hold_score(ws, EnginesOff(), Half(), episodes=3) == 0.5  # type: ignore[arg-type]
    # No episode reaches the window: nothing held, so nothing scored.
    assert hold_score_of(crash, Half(), EvalConfig(warmup=500, horizon=600)) == 0.0  # type: ignore[arg-type]


def test_a_hold_score_pools_steps_over_episodes() -> None:
    """As the hold rate is pooled: a long episode weighs more than a short one."""

    class Ramp(Half):
        def prob(self, obs: np.ndarray, actions: np.ndarray | None = None) -> np.ndarray:
            return obs[:, 0]

    long = {"obs": np.ones((201, 1)), "actions": np.zeros(200, dtype=np.int64)}  # 150 window steps at 1
    short = {"obs": np.zeros((61, 1)), "actions": np.zeros(60, dtype=np.int64)}  # 11 window steps at 0
    assert hold_score_of([long, short], Ramp(), EvalConfig()) == 150 / 161  # type: ignore[arg-type]


class MostlyUp:
    """Samples: the main engine 60% of the time, else nothing."""

    def reset(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)

    def act_batch(self, obs: np.ndarray) -> np.ndarray:
        return np.where(self.rng.random(len(obs)) < 0.6, 2, 0)


class Height(Half):
    def prob(self, obs: np.ndarray, actions: np.ndarray | None = None) -> np.ndarray:
        return 1 / (1 + np.exp(-obs[:, 1]))


def test_a_hold_score_stops_episodes_at_its_window_and_scores_as_whole_ones(ws: Workspace) -> None:
    """A candidate's episodes stop at the window's end: the same score, to the bit, for a policy
    that samples (one generator draws for every running episode, and no draw before the
    window's end changes), with no step past it run."""
    short = EvalConfig(episodes=6, seed=750_000, warmup=10, horizon=60)
    whole = run_episodes(ws, MostlyUp(), short)
    cut = run_episodes(ws, MostlyUp(), short, max_steps=short.horizon)
    assert min(len(e["actions"]) for e in whole) > short.horizon  # all run past this window
    assert [len(e["actions"]) for e in cut] == [short.horizon] * 6 and all(e["cut"] for e in cut)
    for a, b in zip(whole, cut, strict=True):
        assert np.array_equal(np.asarray(a["actions"])[: short.horizon], b["actions"])
    assert hold_score_of(cut, Height(), short) == hold_score_of(whole, Height(), short)  # type: ignore[arg-type]
    # The candidates' own window, where some episodes end inside it and some run past it.
    cfg = EvalConfig(episodes=6, seed=750_000)
    whole = run_episodes(ws, MostlyUp(), cfg)
    lengths = [len(e["actions"]) for e in whole]
    assert min(lengths) < cfg.horizon < max(lengths), lengths
    score = hold_score(ws, MostlyUp(), Height(), episodes=6)  # type: ignore[arg-type]
    assert score == hold_score_of(whole, Height(), cfg) and 0.5 < score < 1  # type: ignore[arg-type]


def test_candidates_keep_the_best_by_their_own_objective(trained: Workspace) -> None:
    job = wait_job(trained, start(trained, ppo_spec(trained, "best", 1024, candidates=2)).id)
    assert job.state == "done", job.error
    cands = job.result["candidates"]
    assert [c["seed"] for c in cands] == [0, 1]
    scores = [c["score"] for c in cands]
    assert scores == [min(c["most_likely"], c["sampled"]) for c in cands]  # the worse way counts
    assert job.result["chosen_seed"] == int(np.argmax(scores))
    made = get_primitive(trained, "best").config_as(GoalConfig)
    assert made.ppo.seed == job.result["chosen_seed"]
    assert [c.to_json() for c in made.candidates or ()] == cands
    # The kept model is the chosen one: its score, measured again, is the chosen score.
    again = hold_score(
        trained, load_policy(trained, "best", deterministic=True), load_discriminator(trained, "stable")
    )
    assert again == cands[job.result["chosen_seed"]]["most_likely"]
    assert job.step >= 2048


def test_resume_skips_finished_candidates(trained: Workspace) -> None:
    job = start(trained, ppo_spec(trained, "r", 2048, candidates=2))
    second = trained.path(f"jobs/{job.id}/checkpoint-1/state.json")
    wait_until(lambda: second.exists())
    os.kill(get_job(trained, job.id).pid or 0, signal.SIGKILL)
    wait_until(lambda: (pump(trained), get_job(trained, job.id).state)[1] == "failed")
    first = trained.path(f"jobs/{job.id}/checkpoint/policy.json")
    before = first.stat().st_mtime_ns
    assert (
        json.loads(trained.path(f"jobs/{job.id}/checkpoint/state.json").read_text())["num_timesteps"] >= 2048
    )
    time.sleep(0.05)
    resumed = wait_job(trained, resume_job(trained, job.id).id)
    assert resumed.state == "done", resumed.error
    assert first.stat().st_mtime_ns == before  # candidate 0 was not trained again
    assert len(resumed.result["candidates"]) == 2


def test_a_candidate_scores_the_worse_of_its_two_ways() -> None:
    from stable_baselines3 import PPO

    from core.envs.env import make_env
    from core.feedback.selection import both_ways

    model = PPO("MlpPolicy", make_env("LunarLander-v3"), n_steps=64, batch_size=64, device="cpu")
    seen: list[bool] = []

    def score(policy: object) -> float:
        seen.append(policy.deterministic)  # type: ignore[attr-defined]
        return 0.9 if policy.deterministic else 0.4  # type: ignore[attr-defined]

    assert both_ways(score, model) == {"score": 0.4, "most_likely": 0.9, "sampled": 0.4}
    assert sorted(seen) == [False, True]
