"""Small PyTorch networks shared by discriminators and reward models.

Weights live in safetensors files and shapes in JSON beside them, so loading a
model never unpickles anything.
"""

import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from safetensors import SafetensorError
from safetensors.torch import load, save
from torch import nn

from core.errors import PrimerError
from core.fileio import sha256_bytes, write_bytes_atomic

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


def load_ensemble(directory: Path) -> tuple[EnsembleSpec, list[MLP], dict[str, Any]]:
    try:
        meta = json.loads((directory / SPEC).read_text(encoding="utf-8"))
        raw = meta.pop("spec")
        spec = EnsembleSpec(
            int(raw["dim"]),
            tuple(int(h) for h in raw["hidden"]),
            int(raw["members"]),
            float(raw.get("dropout", 0.0)),
        )
    except (
        OSError,
        UnicodeDecodeError,
        ValueError,
        RecursionError,
        KeyError,
        TypeError,
        AttributeError,
    ) as exc:
        raise PrimerError(f"cannot read {directory / SPEC} ({exc}); run `primer doctor`") from None
    if not (0 < spec.dim <= 2**16 and 0 < spec.members <= 64 and all(0 < h <= 4096 for h in spec.hidden)):
        raise PrimerError(f"{directory / SPEC}: implausible network shape {spec}")
    expected = meta.pop("sha256", None)
    try:
        data = (directory / WEIGHTS).read_bytes()
    except OSError as exc:
        raise PrimerError(f"cannot read {directory / WEIGHTS}: {exc.strerror or exc}") from None
    if expected is not None and sha256_bytes(data) != expected:
        raise PrimerError(
            f"{directory / WEIGHTS} is damaged (its checksum does not match); run `primer doctor`"
        )
    members = build(spec)
    try:
        tensors = load(data)
        for i, m in enumerate(members):
            m.load_state_dict({k.split(".", 1)[1]: v for k, v in tensors.items() if k.startswith(f"m{i}.")})
            m.eval()
    except (SafetensorError, RuntimeError, ValueError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise PrimerError(f"{directory / WEIGHTS} does not hold this network ({first})") from None
    return spec, members, meta
