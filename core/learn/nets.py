"""Small PyTorch networks shared by discriminators and reward models.

Weights live in safetensors files and shapes in JSON beside them, so loading a
model never unpickles anything.
"""

import itertools
import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from safetensors import SafetensorError
from safetensors.torch import load, save
from torch import nn

from core.common.errors import PrimerError
from core.common.fileio import MAX_WEIGHTS_FILE, read_bounded, sha256_bytes, write_bytes_atomic
from core.common.jsonl import stored_loads
from core.common.numbers import is_finite
from core.common.text import quoted, shown

WEIGHTS = "model.safetensors"
SPEC = "spec.json"

# Small MLPs run fastest on one thread, and this leaves the other cores to training
# jobs and the UI (several torch threads per process fight over 2 cores here).
torch.set_num_threads(1)


class Normalizer(nn.Module):
    """Fixed input standardisation, fitted once on the training data."""

    mean: torch.Tensor
    std: torch.Tensor

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.register_buffer("mean", torch.zeros(dim))
        self.register_buffer("std", torch.ones(dim))

    def fit(self, x: np.ndarray) -> None:
        self.mean.copy_(torch.as_tensor(x.mean(axis=0), dtype=torch.float32))
        self.std.copy_(torch.as_tensor(x.std(axis=0) + 1e-6, dtype=torch.float32))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.mean) / self.std


class MLP(nn.Module):
    """Normaliser, then tanh hidden layers, then one output per row."""

    def __init__(self, dim: int, hidden: tuple[int, ...], dropout: float = 0.0) -> None:
        super().__init__()
        self.norm = Normalizer(dim)
        layers: list[nn.Module] = []
        last = dim
        for h in hidden:
            layers += [nn.Linear(last, h), nn.Tanh()]
            if dropout:
                layers.append(nn.Dropout(dropout))
            last = h
        layers.append(nn.Linear(last, 1))
        self.body = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out: torch.Tensor = self.body(self.norm(x)).squeeze(-1)
        return out


@dataclass(frozen=True)
class EnsembleSpec:
    """Enough to rebuild an ensemble of MLPs before loading its weights."""

    dim: int
    hidden: tuple[int, ...]
    members: int
    dropout: float = 0.0


def parameter_count(spec: EnsembleSpec) -> int:
    """Numbers in the ensemble's layers (the normaliser's few are left out): what its weights
    file must hold at least, 4 bytes each."""
    sizes = (spec.dim, *spec.hidden, 1)
    return spec.members * sum((a + 1) * b for a, b in itertools.pairwise(sizes))


def build(spec: EnsembleSpec) -> list[MLP]:
    return [MLP(spec.dim, spec.hidden, spec.dropout) for _ in range(spec.members)]


def save_ensemble(directory: Path, spec: EnsembleSpec, members: list[MLP], extra: dict[str, Any]) -> None:
    directory.mkdir(parents=True, exist_ok=True)
    tensors = {
        f"m{i}.{k}": v.detach().contiguous() for i, m in enumerate(members) for k, v in m.state_dict().items()
    }
    data = save(tensors)
    write_bytes_atomic(directory / WEIGHTS, data)
    # The spec, written last, holds the weights' checksum: a reader sees both or neither.
    meta = {"spec": asdict(spec), **extra, "sha256": sha256_bytes(data)}
    write_bytes_atomic(directory / SPEC, json.dumps(meta, indent=2).encode())


MAX_SPEC_FILE = 2**20
FLOAT32_MAX = float(np.finfo(np.float32).max)


class StoredMeta:
    """The fields of a `spec.json` beside an ensemble, each checked where it is read: its
    checksum covers the weights, not these, so a damaged or crafted field must be refused
    here with the file's name instead of failing somewhere later."""

    def __init__(self, raw: dict[str, Any], where: Path, dim: int) -> None:
        self.raw, self.where, self.dim = raw, where, dim

    def bad(self, key: str, why: str) -> PrimerError:
        return PrimerError(f"{self.where}: {key!r} {why}; run `primer doctor`")

    def whole(self, key: str, lo: int, hi: int, default: int | None = None) -> int:
        v = self.raw.get(key)
        v = default if v is None else v  # absent, or stored as null (no such count)
        if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
            raise self.bad(key, f"must be a whole number from {lo} to {hi}, not {str(v)[:40]}")
        return v

    def number(self, key: str, lo: float, hi: float, default: float | None = None) -> float:
        v = self.raw.get(key, default)
        if isinstance(v, bool) or not isinstance(v, int | float) or not lo <= float(v) <= hi:
            raise self.bad(key, f"must be a number from {lo} to {hi}, not {str(v)[:40]}")
        return float(v)

    def choice(self, key: str, options: tuple[str, ...], default: str | None = None) -> str:
        v = self.raw.get(key, default)
        if v not in options:
            raise self.bad(key, f"must be one of {', '.join(options)}, not {str(v)[:40]}")
        return str(v)

    def wholes(self, key: str, lo: int, hi: int) -> tuple[int, ...]:
        v = self.raw.get(key, [])
        if not isinstance(v, list) or len(v) > hi - lo + 1:
            raise self.bad(key, "must be a list of whole numbers")
        for x in v:
            if isinstance(x, bool) or not isinstance(x, int) or not lo <= x <= hi:
                raise self.bad(key, f"must hold whole numbers from {lo} to {hi}, not {str(x)[:40]}")
        return tuple(v)

    def bounds(self, key: str) -> dict[str, Any] | None:
        """A feature range (`core.learn.support`): `lo` and `hi`, one finite number per feature, a
        `decay` of at least 0 and a finite `floor`; None if absent."""
        v = self.raw.get(key)
        if not v:
            return None
        if not isinstance(v, dict):
            raise self.bad(key, "must be an object")
        for side in ("lo", "hi"):
            row = v.get(side)
            if not isinstance(row, list) or len(row) != self.dim:
                raise self.bad(key, f"needs {side!r}: {self.dim} numbers, one per feature")
            # Features are float32: a bound past its range overflows to infinity where it is used.
            if not all(is_finite(x) and abs(x) <= FLOAT32_MAX for x in row):
                raise self.bad(key, f"{side!r} must hold finite numbers within float32's range")
        if any(a > b for a, b in zip(v["lo"], v["hi"], strict=True)):
            raise self.bad(key, "has a feature whose 'lo' is above its 'hi'")
        for extra, lo in (("decay", 0.0), ("floor", -1e6)):
            x = v.get(extra, 0.0)
            if isinstance(x, bool) or not isinstance(x, int | float) or not lo <= x <= 1e6:
                raise self.bad(key, f"{extra!r} must be a number from {lo:g} to 1e6")
        return v


def check_header_keys(data: bytes, where: Path) -> None:
    """A safetensors file's header names each tensor once: with a name twice, which one the
    reader takes would be a guess (its JSON is read here as every stored JSON is)."""
    if len(data) < 8:
        raise ValueError("it is shorter than a safetensors header")
    size = int.from_bytes(data[:8], "little")
    if size > min(len(data) - 8, 100 * 2**20):
        raise ValueError("its header runs past its end")
    try:
        stored_loads(data[8 : 8 + size])
    except (ValueError, RecursionError, UnicodeDecodeError) as exc:
        raise ValueError(f"its header: {str(exc)[:80]}") from None


def _ensemble_spec(meta: Any, where: Path) -> EnsembleSpec:
    """The network shape `spec.json` holds under "spec", each field checked by type (the
    checksum covers the weights, not this file): what is wrong is said in its words."""
    if not isinstance(meta, dict) or not isinstance(meta.get("spec"), dict):
        raise PrimerError(f"{where} is not a discriminator's spec (no 'spec' object); run `primer doctor`")
    raw = meta.pop("spec")

    def whole(key: str) -> int:
        v = raw.get(key)
        if isinstance(v, bool) or not isinstance(v, int):
            raise PrimerError(
                f"{where}: 'spec.{key}' must be a whole number, not {shown(repr(v), 40)}; run `primer doctor`"
            )
        return v

    hidden = raw.get("hidden")
    if not isinstance(hidden, list) or any(isinstance(h, bool) or not isinstance(h, int) for h in hidden):
        raise PrimerError(f"{where}: 'spec.hidden' must be a list of whole numbers; run `primer doctor`")
    dropout = raw.get("dropout", 0.0)
    if isinstance(dropout, bool) or not isinstance(dropout, int | float):
        raise PrimerError(f"{where}: 'spec.dropout' must be a number; run `primer doctor`")
    return EnsembleSpec(whole("dim"), tuple(hidden), whole("members"), float(dropout))


def load_ensemble(directory: Path) -> tuple[EnsembleSpec, list[MLP], StoredMeta]:
    where = directory / SPEC
    try:
        meta = stored_loads(read_bounded(where, MAX_SPEC_FILE).decode("utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError, OverflowError) as exc:
        why = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
        raise PrimerError(f"cannot read {where} ({why}); run `primer doctor`") from None
    spec = _ensemble_spec(meta, where)
    plausible = 0 < spec.dim <= 2**16 and 0 < spec.members <= 64 and 0 < len(spec.hidden) <= 8
    if not (plausible and all(0 < h <= 4096 for h in spec.hidden) and 0 <= spec.dropout < 1):
        raise PrimerError(f"{where}: implausible network shape {shown(str(spec), 200)}; run `primer doctor`")
    expected = meta.pop("sha256", None)
    try:
        data = read_bounded(directory / WEIGHTS, MAX_WEIGHTS_FILE)
    except OSError as exc:
        raise PrimerError(f"cannot read {directory / WEIGHTS}: {exc.strerror or exc}") from None
    if expected is not None and sha256_bytes(data) != expected:
        raise PrimerError(
            f"{directory / WEIGHTS} is damaged (its checksum does not match); run `primer doctor`"
        )
    # The spec is not covered by the checksum: a crafted shape must not build a network of
    # gigabytes before the weights show it is not theirs.
    if 4 * parameter_count(spec) > len(data):
        raise PrimerError(
            f"{where}: the network shape {spec} needs {4 * parameter_count(spec):,} bytes of weights,"
            f" and {directory / WEIGHTS} holds {len(data):,}; run `primer doctor`"
        )
    try:
        check_header_keys(data, directory / WEIGHTS)
        members = build(spec)
        tensors = load(data)
        theirs = {k.split(".", 1)[0] for k in tensors}
        if theirs != {f"m{i}" for i in range(spec.members)}:  # more members stored than the spec says
            raise ValueError(f"it holds members {', '.join(sorted(theirs)[:8])}; {SPEC} says {spec.members}")
        if bad := next((k for k, t in tensors.items() if not bool(torch.isfinite(t).all())), None):
            what = f"{quoted(bad, 60)} holds NaN or infinite weights"
            raise PrimerError(f"{directory / WEIGHTS}: {what}; run `primer doctor`")
        for i, m in enumerate(members):
            m.load_state_dict({k.split(".", 1)[1]: v for k, v in tensors.items() if k.startswith(f"m{i}.")})
            m.eval()
    except (SafetensorError, RuntimeError, ValueError, MemoryError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise PrimerError(f"{directory / WEIGHTS} does not hold this network ({first})") from None
    return spec, members, StoredMeta(meta, where, spec.dim)
