"""Reward models from comparisons: fitting, storage, the CLI, and what PPO learns on them."""

import json
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv

from core.common.errors import PrimerError
from core.feedback.learner_judge import store_judged
from core.learn.reward_model import RewardConfig, fit_reward, load_reward_model, train_reward_model
from core.learn.reward_wrapper import LearnedReward
from core.store.comparisons import Segment
from core.store.episodes import load_rollout
from core.store.workspace import Workspace

Run = Callable[..., tuple[int, str, str]]


def lunar_segments(ws: Workspace, length: int = 15) -> list[Segment]:
    out = []
    for ep in range(1, 7):
        ro = load_rollout(ws, ep)
        for s in range(0, ro.length - length, length):
            out.append(
                Segment(
                    ws.env_id,
                    ro.seed,
                    ro.actions[:s],
                    ro.actions[s : s + length],
                    ro.observations[s : s + length + 1],
                    ro.rewards[s : s + length],
                    False,
                    False,
                    "random",
                )
            )
    return out


def judged_by_height(segs: list[Segment], n: int, seed: int = 0) -> list[tuple[Segment, Segment]]:
    """Higher mean altitude is better: a reward any state model can learn."""
    rng = np.random.default_rng(seed)
    pairs = []
    for i, j in rng.integers(0, len(segs), size=(n, 2)):
        a, b = segs[i], segs[j]
        ha, hb = a.observations[1:, 1].sum(), b.observations[1:, 1].sum()
        if i != j and ha != hb:
            pairs.append((a, b) if ha > hb else (b, a))
    return pairs


def test_fit_learns_a_known_ranking(ws: Workspace) -> None:
    pairs = judged_by_height(lunar_segments(ws), 300)
    model, metrics = fit_reward([p[0] for p in pairs], [p[1] for p in pairs], RewardConfig(epochs=40))
    assert metrics["accuracy"] > 0.9 and metrics["train_accuracy"] > 0.9
    ys = np.linspace(-0.2, 1.4, 9)
    obs = np.zeros((9, 8), dtype=np.float32)
    obs[:, 1] = ys
    r = model.score(obs)
    assert np.corrcoef(ys, r)[0, 1] > 0.9  # the learned reward rises with the height


def test_train_store_load_and_the_cli(ws: Workspace, run_cli: Run) -> None:
    segs = lunar_segments(ws)
    assert store_judged(ws, judged_by_height(segs, 120)) > 100
    info = train_reward_model(ws, "up", RewardConfig(epochs=20))
    assert (
        info.version == 1
        and info.metrics["comparisons_judge"] > 100
        and info.metrics["comparisons_demo"] == 0
    )
    states = np.concatenate([s.observations[1:] for s in segs])
    r = load_reward_model(ws, "up").score(states)
    assert abs(r.mean()) < 0.3 and 0.7 < r.std() < 1.3  # normalised over the data it saw
    code, out, err = run_cli("train-reward", "up", "--comparisons", "judge", "--json")
    assert code == 0, err
    assert json.loads(out)["version"] == 2 and json.loads(out)["metrics"]["accuracy"] > 0.8
    code, out, _ = run_cli("reward-models", "--json")
    assert [m["version"] for m in json.loads(out)] == [1, 2]
    code, _, err = run_cli("train-reward", "up", "--from-demos")
    assert code == 2 and "0 comparisons from demo" in err
    code, _, err = run_cli("train-reward", "up", "--comparisons", "votes")
    assert code == 2 and "--comparisons takes" in err
    code, _, err = run_cli("train-primitive", "p", "--reward", "nope", "--steps", "10")
    assert code == 2 and "no reward model 'nope'" in err


def test_too_few_comparisons_say_where_more_of_each_source_come_from(ws: Workspace) -> None:
    with pytest.raises(PrimerError, match="at least 10") as exc:
        train_reward_model(ws, "r")
    assert "`primer demo`" in str(exc.value)
    for sources, hint in (("rule", "--rule-pairs"), ("judge", "Judge screen")):
        with pytest.raises(PrimerError, match="at least 10") as exc:
            train_reward_model(ws, "r", RewardConfig(sources=(sources,)))
        assert hint in str(exc.value) and "primer demo" not in str(exc.value), exc.value


class Corridor(gym.Env[np.ndarray, int]):
    """x starts at 0; actions move it -1, +1 or not at all. x = +4 is the goal (it ends the
    episode well), x = -4 a crash (ends it badly); otherwise the time limit ends it at 40 steps.
    The true reward, which only the judge sees: -0.1 a step, +10 at the goal, -10 at a crash."""

    def __init__(self) -> None:
        self.observation_space = spaces.Box(-5, 5, (2,), np.float32)
        self.action_space = spaces.Discrete(3)
        self.x, self.t = 0, 0

    def obs(self) -> np.ndarray:
        return np.array([self.x / 4, self.t / 40], np.float32)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self.x, self.t = 0, 0
        return self.obs(), {}

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict]:
        self.x += (-1, 1, 0)[action]
        self.t += 1
        goal, crash = self.x >= 4, self.x <= -4
        r = -0.1 + (10.0 if goal else 0.0) - (10.0 if crash else 0.0)
        return self.obs(), r, goal or crash, self.t >= 40, {"goal": goal, "crash": crash}


def corridor_segments(n: int, length: int, rng: np.random.Generator) -> list[Segment]:
    env = Corridor()
    segs = []
    while len(segs) < n:
        obs, _ = env.reset()
        o, a, r = [obs], [], []
        done = term = False
        while not done:
            act = int(rng.integers(3))
            obs, rew, term, trunc, _ = env.step(act)
            o.append(obs)
            a.append(act)
            r.append(rew)
            done = term or trunc
        for s in range(0, len(a), length):
            e = min(s + length, len(a))
            segs.append(
                Segment(
                    "Corridor",
                    0,
                    np.array(a[:s]),
                    np.array(a[s:e]),
                    np.array(o[s : e + 1]),
                    np.array(r[s:e]),
                    term and e == len(a),
                    (not term) and e == len(a),
                    "random",
                )
            )
    return segs


def corridor_ends(seed: int, absorbing: bool) -> dict[str, int]:
    rng = np.random.default_rng(seed)
    segs = corridor_segments(400, 5, rng)
    pairs = []
    for i, j in rng.integers(0, len(segs), size=(900, 2)):
        a, b = segs[i], segs[j]
        if i != j and a.ret != b.ret:
            pairs.append((a, b) if a.ret > b.ret else (b, a))
    cfg = RewardConfig(epochs=30, seed=seed, absorbing=absorbing)
    model, metrics = fit_reward([p[0] for p in pairs], [p[1] for p in pairs], cfg)
    assert metrics["accuracy"] > 0.8
    venv = LearnedReward(DummyVecEnv([Corridor] * 4), model, absorbing=absorbing, gamma=0.99, horizon=40)
    agent = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=4, gamma=0.99, seed=seed, device="cpu")
    agent.learn(12_000)
    env = Corridor()
    ends = {"goal": 0, "crash": 0, "time limit": 0}
    for _ in range(20):
        obs, _ = env.reset()
        while True:
            action, _ = agent.predict(obs, deterministic=True)
            obs, _, term, trunc, info = env.step(int(action))
            if term or trunc:
                ends["goal" if info["goal"] else "crash" if info["crash"] else "time limit"] += 1
                break
    return ends


@pytest.mark.parametrize("seed", [0, 1])
def test_ppo_on_the_learned_reward_neither_hovers_nor_dives(seed: int) -> None:
    """The two failures of a learned reward with variable-length episodes: a per-step reward that is
    positive where the agent flies teaches it to hover to the time limit, a negative one to end the
    episode as soon as it can (a crash is the nearest end). With absorbing ends, in training and in
    the comparisons, PPO on the learned reward goes for the goal."""
    ends = corridor_ends(seed, absorbing=True)
    assert ends["goal"] == 20, ends


def test_without_absorbing_ends_the_same_reward_teaches_hovering() -> None:
    """The failure the treatment above prevents is real in this setting (so that test can fail)."""
    ends = corridor_ends(0, absorbing=False)
    assert ends["time limit"] >= 15, ends
