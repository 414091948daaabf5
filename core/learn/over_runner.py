"""Run a policy over primitives exported by Primer, with numpy and Stable-Baselines3 alone.

`primer export NAME --out f.zip` writes a policy over primitives as a bundle that holds this
file as `run_over.py`. Unzip it, or import it from anywhere, then:

    from run_over import load
    policy = load("f.zip")               # most likely actions; deterministic=False samples
    obs, _ = env.reset(seed=1)
    policy.reset()                       # at the start of every episode
    while ...:
        obs, reward, terminated, truncated, _ = env.step(policy.act(obs))

The policy keeps which primitive is running, so it acts in one episode at a time: its top
policy (`top.zip`, an SB3 PPO whose action i runs menu item i) picks a primitive, which acts
until its run ends, then the top policy picks the next. A run ends after `segment` steps, or,
for a primitive that ends at its goal, once its goal's probability is at least `prob` at
`hold` steps in a row, or after `max_steps`. The probability is the goal's discriminator's of
what the step led to: the observation after it (or, for an `obs+action` goal, the observation
and the action taken at it). `manifest.json` says all of it; each discriminator is an ensemble
of small networks in `ends/<i>.npz` (`GoalProb` reads it).

A menu item may be a policy over primitives itself (`"kind": "over"`): its `menu/<i>.zip` is
such a bundle in turn, which runs `segment` steps of the outer policy and starts afresh at each
choice of it (reset, then its own top policy picks its first primitive).

Primer samples a run's actions with seeds of the episode's seed and the run's place in it; this
runner samples with SB3's own generator, so its sampled episodes differ from Primer's, while
its most likely ones are the same step for step.
"""

import io
import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3 import PPO

FORMAT = "primer-over-policy"
VERSION = 2
"""2: menu items may be policies over primitives (`kind`); 1 (no `kind`) is read as well."""
READS = (1, 2)
MAX_LEVEL = 3
"""Levels of policies over primitives (Primer's too): every level multiplies the env steps of a
decision, and a menu that names its own policy must end in an error, not recurse forever."""


class GoalProb:
    """A goal's discriminator: the mean of its members' sigmoid outputs, each member a
    standardisation then tanh layers; features are the observation (and the action, one-hot
    or raw), ignored components set to 0, and outside the range it was trained on the
    probability decays by exp(-decay * how far out)."""

    def __init__(self, arrays: dict[str, np.ndarray], spec: dict[str, Any]) -> None:
        self.with_action, self.one_hot = bool(spec["with_action"]), spec["action"] == "one-hot"
        self.n_actions, self.decay = int(spec["n_actions"]), float(spec["decay"])
        self.mask, self.lo, self.hi = arrays["mask"], arrays["lo"], arrays["hi"]
        self.members = []
        for m in range(int(spec["members"])):
            layers = [(arrays[f"m{m}.w{k}"], arrays[f"m{m}.b{k}"]) for k in range(int(spec["layers"]))]
            self.members.append((arrays[f"m{m}.mean"], arrays[f"m{m}.std"], layers))

    def __call__(self, obs: np.ndarray, action: Any) -> float:
        x = np.asarray(obs, dtype=np.float32).reshape(-1)
        if self.with_action:
            if self.one_hot:
                a = np.zeros(self.n_actions, dtype=np.float32)
                a[int(action)] = 1.0
            else:
                a = np.asarray(action, dtype=np.float32).reshape(-1)
            x = np.concatenate([x, a])
        x = x * self.mask
        probs = []
        for mean, std, layers in self.members:
            h = (x - mean) / std
            for k, (w, b) in enumerate(layers):
                h = h @ w.T + b
                if k < len(layers) - 1:
                    h = np.tanh(h)
            probs.append(1.0 / (1.0 + np.exp(-float(h[0]))))
        p = float(np.mean(probs))
        if self.decay:
            rel = (x - self.lo) / (self.hi - self.lo + 1e-6)
            p *= float(np.exp(-self.decay * (np.maximum(0.0, -rel) + np.maximum(0.0, rel - 1.0)).sum()))
        return p


class Flat:
    """A menu primitive that acts in the env: an SB3 PPO."""

    def __init__(self, model: PPO, deterministic: bool) -> None:
        self.model, self.deterministic = model, deterministic

    def reset(self) -> None:
        pass

    def act(self, obs: np.ndarray) -> Any:
        action, _ = self.model.predict(obs, deterministic=self.deterministic)
        return action


class OverPolicy:
    """The exported policy over primitives; see the module's note."""

    def __init__(self, bundle: zipfile.ZipFile, deterministic: bool = True, level: int = 1) -> None:
        self.manifest = json.loads(bundle.read("manifest.json"))
        if self.manifest.get("format") != FORMAT or self.manifest.get("version") not in READS:
            raise ValueError(f"not a {FORMAT} bundle of version {' or '.join(map(str, READS))}")
        if level > MAX_LEVEL:
            raise ValueError(f"policies over primitives nested more than {MAX_LEVEL} levels deep")
        self.deterministic, self.segment = deterministic, int(self.manifest["segment"])
        self.top = PPO.load(io.BytesIO(bundle.read(self.manifest["top"])), device="cpu")
        self.menu: list[tuple[Flat | OverPolicy, dict[str, Any] | None, GoalProb | None]] = []
        for item in self.manifest["menu"]:
            data = io.BytesIO(bundle.read(item["policy"]))
            policy: Flat | OverPolicy
            if item.get("kind", "primitive") == "over":
                with zipfile.ZipFile(data) as inner:
                    policy = OverPolicy(inner, deterministic, level + 1)
            else:
                policy = Flat(PPO.load(data, device="cpu"), deterministic)
            end, prob = item["end"], None
            if end is not None:
                with np.load(io.BytesIO(bundle.read(end["discriminator"])), allow_pickle=False) as z:
                    prob = GoalProb({k: z[k] for k in z.files}, end)
            self.menu.append((policy, end, prob))
        self.reset()

    def reset(self) -> None:
        """Forget the run going: call at the start of every episode."""
        self.running: int | None = None
        self.steps = self.held = 0
        self.last: tuple[np.ndarray, Any] | None = None

    def _run_over(self, obs: np.ndarray) -> bool:
        """Whether the step that led to `obs` ended the running primitive's run."""
        assert self.running is not None and self.last is not None
        _, end, prob = self.menu[self.running]
        self.steps += 1
        if end is None or prob is None:
            return self.steps >= self.segment
        before, action = self.last
        p = prob(before, action) if end["with_action"] else prob(obs, None)
        self.held = self.held + 1 if p >= float(end["prob"]) else 0
        return self.held >= int(end["hold"]) or self.steps >= int(end["max_steps"])

    def act(self, obs: np.ndarray) -> Any:
        """The action at `obs`, the observation of the episode's current step."""
        obs = np.asarray(obs)
        if self.running is not None and self._run_over(obs):
            self.running = None
        if self.running is None:
            choice, _ = self.top.predict(obs, deterministic=self.deterministic)
            self.running, self.steps, self.held = int(choice), 0, 0
            self.menu[self.running][0].reset()
        action = self.menu[self.running][0].act(obs)
        self.last = (obs, action)
        return int(action) if np.ndim(action) == 0 else action


def load(path: str | Path, deterministic: bool = True) -> OverPolicy:
    """The policy over primitives in the bundle at `path` (`primer export` of one)."""
    with zipfile.ZipFile(path) as bundle:
        return OverPolicy(bundle, deterministic)
