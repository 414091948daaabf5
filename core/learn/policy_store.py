"""PPO policies stored without pickle: weights in safetensors, the rest in our own JSON.

SB3's `PPO.load` unpickles the entries of its zip, so a crafted zip runs code.
Primer keeps every policy it trains (primitives, job checkpoints, rounds) as a
folder of `policy.json` (spaces, network shape, PPO settings, counters, the
weights file's name and checksum) and `policy-<hash>.safetensors` (policy and,
for resuming, optimizer tensors), and rebuilds the PPO object from them. The
JSON is written last and names its weights file, so a folder always holds a
complete policy, old or new. SB3 zips are written only for export; a zip is read
only by `read_sb3_zip`, which never deserializes an entry (see there).
"""

import itertools
import json
import math
import re
from pathlib import Path
from typing import IO, Any

import numpy as np
import torch
from gymnasium import spaces
from safetensors import SafetensorError
from safetensors.torch import load as load_tensors
from safetensors.torch import save as save_tensors
from stable_baselines3 import PPO

from core.common.errors import PrimerError
from core.common.fileio import MAX_JSON_FILE, MAX_WEIGHTS_FILE, read_bounded, sha256_bytes, write_bytes_atomic
from core.common.jsonl import stored_loads
from core.common.numbers import is_finite, is_number
from core.common.text import quoted, shown
from core.envs.env import MAX_ACTIONS
from core.learn.nets import check_header_keys
from core.learn.sb3zip import read_zip

CONFIG = "policy.json"
FORMAT = "primer-ppo/1"
LEGACY_ZIP = "model.zip"

# PPO keyword arguments kept in the JSON, with the types they must have.
_HYPER: dict[str, tuple[type, ...]] = {
    "n_steps": (int,),
    "batch_size": (int,),
    "n_epochs": (int,),
    "gamma": (float, int),
    "gae_lambda": (float, int),
    "ent_coef": (float, int),
    "vf_coef": (float, int),
    "max_grad_norm": (float, int),
    "learning_rate": (float, int),
    "clip_range": (float, int),
    "normalize_advantage": (bool,),
}
_OPTIONAL: dict[str, tuple[type, ...]] = {
    "seed": (int,),
    "target_kl": (float, int),
    "clip_range_vf": (float, int),
}

HYPER_KEYS = (*_HYPER, *_OPTIONAL)
"""The PPO settings a stored policy keeps (`hyper_of`)."""

Spaces = tuple[spaces.Space[Any], spaces.Space[Any]]


def stored(directory: Path) -> bool:
    """Whether `directory` holds a policy in Primer's own form."""
    return (Path(directory) / CONFIG).is_file()


def files_of(directory: Path) -> list[Path]:
    """The files a stored policy consists of (its JSON and the weights it names)."""
    directory = Path(directory)
    config = _read_config(directory / CONFIG)
    return [directory / CONFIG, directory / config["weights"]]


# -- saving ---------------------------------------------------------------------


def save_policy(model: PPO, directory: Path, optimizer: bool = False) -> Path:
    """Store `model` in `directory`; with `optimizer`, Adam's state too (to resume training)."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    tensors = {f"policy/{k}": v.detach().cpu().contiguous() for k, v in model.policy.state_dict().items()}
    opt_groups = None
    if optimizer:
        sd = model.policy.optimizer.state_dict()
        for idx, state in sd["state"].items():
            for name, value in state.items():
                tensors[f"optimizer/{idx}/{name}"] = torch.as_tensor(value).detach().cpu().contiguous()
        opt_groups = sd["param_groups"]
    obs_json = _space_json(model.observation_space, "observation", tensors)
    act_json = _space_json(model.action_space, "action", tensors)
    data = save_tensors(tensors)
    digest = sha256_bytes(data)
    weights = f"policy-{digest[:16]}.safetensors"
    write_bytes_atomic(directory / weights, data)
    config = {
        "format": FORMAT,
        "weights": weights,
        "sha256": digest,
        "observation_space": obs_json,
        "action_space": act_json,
        "ppo": _hyper_of(model),
        "policy_kwargs": _policy_kwargs(model.policy_kwargs),
        "num_timesteps": int(model.num_timesteps),
        "n_updates": int(model._n_updates),
        "optimizer": opt_groups,
    }
    write_bytes_atomic(directory / CONFIG, json.dumps(config, indent=2).encode())
    for old in directory.glob("policy-*.safetensors"):
        if old.name != weights:
            old.unlink(missing_ok=True)
    return directory


def export_zip(model: PPO, fh: IO[bytes]) -> None:
    """Write `model` as an SB3 zip (for use outside Primer; Primer never reads it back)."""
    model.save(fh)  # type: ignore[arg-type]


def _space_json(space: spaces.Space[Any], key: str, tensors: dict[str, torch.Tensor]) -> dict[str, Any]:
    if isinstance(space, spaces.Discrete):
        return {"type": "Discrete", "n": int(space.n), "start": int(space.start)}
    if isinstance(space, spaces.Box):
        tensors[f"space/{key}/low"] = torch.from_numpy(np.ascontiguousarray(space.low))
        tensors[f"space/{key}/high"] = torch.from_numpy(np.ascontiguousarray(space.high))
        return {"type": "Box", "shape": list(space.shape), "dtype": str(space.dtype)}
    raise PrimerError(f"cannot store a policy whose {key} space is {space}")


def hyper_of(model: PPO) -> dict[str, Any]:
    """The PPO settings a stored policy keeps, as they are stored (a schedule by its start)."""
    return _hyper_of(model)


def _hyper_of(model: PPO) -> dict[str, Any]:
    def value(x: Any) -> Any:
        return None if x is None else float(x(1.0)) if callable(x) else x

    out = {k: value(getattr(model, k)) for k in (*_HYPER, *_OPTIONAL)}
    out["learning_rate"] = float(value(model.learning_rate))
    return out


def _check_size(kwargs: dict[str, Any], policy: dict[str, torch.Tensor], where: str) -> None:
    """Refuse, before anything is built, a stored network that needs more numbers than the
    weights file holds: policy.json is not covered by the weights' checksum, and a crafted
    `net_arch` of 40 layers of 4096 would take gigabytes to build. Only the hidden layers are
    counted (the input and output ones depend on the spaces), so a true network always fits."""
    arch = kwargs.get("net_arch", [64, 64])
    nets = list(arch.values()) if isinstance(arch, dict) else [arch, arch]  # the actor's and the critic's
    need = sum((a + 1) * b for layers in nets for a, b in itertools.pairwise(layers))
    stored = sum(t.numel() for t in policy.values())
    if need > stored:
        raise PrimerError(
            f"{where}: its net_arch needs at least {need:,} weights and the weights file holds {stored:,}"
        )


def _policy_kwargs(kwargs: dict[str, Any] | None) -> dict[str, Any]:
    kwargs = dict(kwargs or {})
    kwargs.pop("device", None)
    if set(kwargs) - {"net_arch"}:
        raise PrimerError(f"cannot store policy settings other than net_arch: {sorted(kwargs)}")
    if "net_arch" in kwargs:
        kwargs["net_arch"] = _net_arch(kwargs["net_arch"])
    return kwargs


def _net_arch(raw: Any) -> list[int] | dict[str, list[int]]:
    def layers(x: Any) -> list[int]:
        if not isinstance(x, list | tuple) or not all(
            isinstance(n, int) and not isinstance(n, bool) and 0 < n <= 4096 for n in x
        ):
            raise PrimerError(f"net_arch must list layer widths from 1 to 4096, not {x!r}")
        return [int(n) for n in x]

    if isinstance(raw, dict):
        if set(raw) - {"pi", "vf"}:
            raise PrimerError(f"net_arch may only name pi and vf, not {sorted(raw)}")
        return {k: layers(v) for k, v in raw.items()}
    return layers(raw)


# -- loading --------------------------------------------------------------------


def load_ppo(
    directory: Path,
    env: Any = None,
    device: str = "cpu",
    tensorboard_log: str | None = None,
    spaces_: Spaces | None = None,
) -> PPO:
    """The PPO stored in `directory` (by `save_policy`), attached to `env` if given.

    A folder with only an SB3 `model.zip` (written by an older Primer), or a path whose
    `.zip` sibling exists, is read by `read_sb3_zip` with the spaces of `env` or `spaces_`."""
    directory = Path(directory)
    if not stored(directory):
        legacy = (
            directory / LEGACY_ZIP if directory.is_dir() else directory.with_name(directory.name + ".zip")
        )
        if legacy.is_file():
            if env is None and spaces_ is None:
                raise PrimerError(f"{legacy} is an SB3 zip; Primer reads one only against its env's spaces")
            known = spaces_ or (env.observation_space, env.action_space)
            return read_sb3_zip(legacy, known, env=env, device=device, tensorboard_log=tensorboard_log)
        raise PrimerError(f"no stored policy in {directory}")
    config = _read_config(directory / CONFIG)
    tensors = _read_weights(directory, config)
    obs_space = _space(config["observation_space"], "observation", tensors, directory / CONFIG)
    act_space = _space(config["action_space"], "action", tensors, directory / CONFIG)
    policy = {k.removeprefix("policy/"): v for k, v in tensors.items() if k.startswith("policy/")}
    opt = None
    if config.get("optimizer") is not None:
        opt = {"param_groups": config["optimizer"], "state": _optimizer_state(tensors, str(directory))}
    where = str(directory / CONFIG)
    _check_size(_policy_kwargs(config["policy_kwargs"]), policy, where)
    model = build_ppo(
        (obs_space, act_space), config["ppo"], config["policy_kwargs"], env, device, tensorboard_log
    )
    restore(model, policy, opt, where)
    model.num_timesteps = _count(config, "num_timesteps", where)
    model._n_updates = _count(config, "n_updates", where)
    return model


def build_ppo(
    known: Spaces,
    hyper: dict[str, Any],
    policy_kwargs: dict[str, Any],
    env: Any,
    device: str,
    tensorboard_log: str | None,
) -> PPO:
    """A fresh PPO with these settings: on `env` (whose spaces must be `known`) or, without
    an env, on the spaces alone (enough to act)."""
    kwargs = {k: v for k, v in hyper.items() if v is not None}
    common: dict[str, Any] = {"policy_kwargs": policy_kwargs, "device": device, "verbose": 0, **kwargs}
    try:
        if env is not None:
            obs_ok = env.observation_space == known[0]
            act_ok = env.action_space == known[1]
            if not (obs_ok and act_ok):
                raise PrimerError(
                    f"the stored policy acts on {known[0]} -> {known[1]}, not on this env's "
                    f"{env.observation_space} -> {env.action_space}"
                )
            return PPO("MlpPolicy", env, tensorboard_log=tensorboard_log, **common)
        model = PPO("MlpPolicy", None, _init_setup_model=False, **common)  # type: ignore[arg-type]
        model.observation_space, model.action_space = known
        model.n_envs = 1
        model._setup_model()
        return model
    except (ValueError, TypeError, AssertionError) as exc:
        raise PrimerError(f"the stored PPO settings are not usable: {exc}") from None


def restore(
    model: PPO, policy: dict[str, torch.Tensor], optimizer: dict[str, Any] | None, where: str
) -> None:
    try:
        model.policy.load_state_dict(policy, strict=True)
        if optimizer is not None:
            model.policy.optimizer.load_state_dict(optimizer)
    except (RuntimeError, ValueError, KeyError, TypeError, IndexError, AttributeError) as exc:
        # torch heads its list of mismatches with a line ending in ':': the first of them says it
        lines = [line.strip() for line in str(exc).splitlines() if line.strip()] or [type(exc).__name__]
        first = " ".join(lines[:2]) if lines[0].endswith(":") else lines[0]
        raise PrimerError(
            f"{where}: the stored weights do not fit the network ({shown(first, 300)})"
        ) from None


def _read_config(path: Path) -> dict[str, Any]:
    try:
        config = stored_loads(read_bounded(path, MAX_JSON_FILE).decode("utf-8"))
    except (OSError, ValueError, RecursionError) as exc:  # a 5,000-digit number is a ValueError too
        raise PrimerError(f"cannot read {path}: {str(exc)[:200]}") from None
    if not isinstance(config, dict) or config.get("format") != FORMAT:
        raise PrimerError(f"{path} is not a Primer policy ({FORMAT})")
    weights = config.get("weights")
    if not isinstance(weights, str) or "/" in weights or not weights.startswith("policy-"):
        raise PrimerError(f"{path}: bad weights file name {weights!r}")
    for key, kind in (
        ("sha256", str),
        ("observation_space", dict),
        ("action_space", dict),
        ("ppo", dict),
        ("policy_kwargs", dict),
    ):
        if not isinstance(config.get(key), kind):
            raise PrimerError(f"{path}: {key!r} is missing or malformed")
    config["ppo"] = _check_hyper(config["ppo"], str(path))
    config["policy_kwargs"] = _policy_kwargs(config["policy_kwargs"])
    if config.get("optimizer") is not None and not isinstance(config["optimizer"], list):
        raise PrimerError(f"{path}: 'optimizer' is malformed")
    return config


def _check_hyper(raw: dict[str, Any], where: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, types in (*_HYPER.items(), *_OPTIONAL.items()):
        value = raw.get(key)
        if value is None and key in _OPTIONAL:
            out[key] = None
            continue
        if not isinstance(value, types) or (isinstance(value, bool) and bool not in types):
            raise PrimerError(f"{where}: PPO setting {key!r} is missing or malformed")
        low, high = _BOUNDS.get(key, (-math.inf, math.inf))
        if is_number(value) and not (is_finite(value) and low <= value <= high):
            raise PrimerError(f"{where}: PPO setting {key!r} must be a number from {low:g} to {high:g}")
        out[key] = value
    return out


_BOUNDS = {"n_steps": (1, 2**20), "batch_size": (1, 2**24), "n_epochs": (1, 1000), "seed": (0, 2**32 - 1)}
"""What a stored policy's PPO may take (`PPOConfig`'s bounds): 10^11 steps a rollout would ask
for terabytes before anything is read."""
BOX_DTYPES = frozenset({"float32", "float64", "uint8", "uint16", "uint32", "int8", "int16", "int32", "int64"})
"""The number types a stored Box space may have (an env's observations, a policy's actions)."""


def _count(config: dict[str, Any], key: str, where: str) -> int:
    value = config.get(key, 0)
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < 2**62:
        raise PrimerError(f"{where}: {key!r} must be a count, not {value!r}")
    return value


def _read_weights(directory: Path, config: dict[str, Any]) -> dict[str, torch.Tensor]:
    path = directory / config["weights"]
    try:
        data = read_bounded(path, MAX_WEIGHTS_FILE)
    except OSError as exc:
        raise PrimerError(f"cannot read {path}: {exc.strerror or exc}") from None
    if sha256_bytes(data) != config["sha256"]:
        raise PrimerError(f"{path} is damaged (its checksum does not match); run `primer doctor`")
    try:
        check_header_keys(data, path)
        tensors = load_tensors(data)
    except (SafetensorError, ValueError, OSError) as exc:
        raise PrimerError(f"{path} is not a readable safetensors file ({exc})") from None
    # A checksum proves only that the file is what its policy.json names: weights of NaN would
    # act at random, and train nothing.
    for key, t in tensors.items():  # a space's bounds may be infinite, its network's weights not
        if (
            key.startswith(("policy/", "optimizer/"))
            and t.is_floating_point()
            and not bool(torch.isfinite(t).all())
        ):
            raise PrimerError(f"{path}: {quoted(key, 60)} holds NaN or infinite weights; run `primer doctor`")
    return tensors


def _space(raw: dict[str, Any], key: str, tensors: dict[str, torch.Tensor], path: Path) -> spaces.Space[Any]:
    kind = raw.get("type")
    try:
        if kind == "Discrete":
            n, start = raw["n"], raw.get("start", 0)
            if not all(isinstance(v, int) and not isinstance(v, bool) for v in (n, start)):
                raise ValueError(f"bad Discrete {str(raw)[:80]}")
            if not 1 <= n <= MAX_ACTIONS or abs(start) > 2**31:
                raise ValueError(f"{n} actions from {start} (Primer handles 1 to {MAX_ACTIONS})")
            return spaces.Discrete(n, start=start)
        if kind == "Box":
            low = tensors[f"space/{key}/low"].numpy()
            high = tensors[f"space/{key}/high"].numpy()
            shape = tuple(raw["shape"])
            if low.shape != shape or high.shape != shape:
                raise ValueError(f"bounds do not have shape {shape}")
            if raw.get("dtype") not in BOX_DTYPES:
                dtype = shown(str(raw.get("dtype")), 20)
                raise ValueError(f"its dtype {dtype!r} is none of {', '.join(sorted(BOX_DTYPES))}")
            return spaces.Box(low, high, shape=shape, dtype=np.dtype(raw["dtype"]))
    except (KeyError, TypeError, ValueError) as exc:
        raise PrimerError(f"{shown(str(path))}: the stored {key} space is malformed ({exc})") from None
    unknown = shown(repr(kind), 40)
    raise PrimerError(f"{shown(str(path))}: the stored {key} space has an unknown type {unknown}")


OPTIMIZER_KEY = re.compile(r"optimizer/(\d{1,6})/(step|exp_avg|exp_avg_sq|max_exp_avg_sq)")
"""The stored Adam state: `optimizer/<parameter index>/<name>`, and nothing else."""


def _optimizer_state(tensors: dict[str, torch.Tensor], where: str) -> dict[int, dict[str, torch.Tensor]]:
    state: dict[int, dict[str, torch.Tensor]] = {}
    for key, value in tensors.items():
        if key.startswith("optimizer/"):
            m = OPTIMIZER_KEY.fullmatch(key)
            if m is None:
                raise PrimerError(f"{where}: the weights hold an unexpected optimizer entry {key[:80]!r}")
            state.setdefault(int(m.group(1)), {})[m.group(2)] = value
    return state


# -- SB3 zips ---------------------------------------------------------------------


def read_sb3_zip(
    path: Path,
    known: Spaces,
    env: Any = None,
    device: str = "cpu",
    tensorboard_log: str | None = None,
) -> PPO:
    """A PPO from an SB3 zip, with no entry deserialized: the spaces are `known` (the
    env's; the zip's description of its own must agree), the settings come from its
    plain-JSON entries, the weights through torch's weights-only loader. A zip whose
    pickled entries name anything but spaces, schedules and SB3 classes is refused."""
    content = read_zip(Path(path), known)
    model = build_ppo(known, content.hyper, content.policy_kwargs, env, device, tensorboard_log)
    restore(model, content.policy, content.optimizer, str(path))
    model.num_timesteps = content.num_timesteps
    model._n_updates = content.n_updates
    return model
