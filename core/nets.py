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
from safetensors.torch import load_file, save_file
from torch import nn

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
    tmp = directory / ".model.safetensors.tmp"
    save_file(tensors, str(tmp))
    tmp.replace(directory / "model.safetensors")
    meta = {"spec": asdict(spec), **extra}
    (directory / ".spec.json.tmp").write_text(json.dumps(meta, indent=2))
    (directory / ".spec.json.tmp").replace(directory / "spec.json")


def load_ensemble(directory: Path) -> tuple[EnsembleSpec, list[MLP], dict[str, Any]]:
    meta = json.loads((directory / "spec.json").read_text())
    raw = meta.pop("spec")
    spec = EnsembleSpec(raw["dim"], tuple(raw["hidden"]), raw["members"], raw.get("dropout", 0.0))
    members = build(spec)
    tensors = load_file(str(directory / "model.safetensors"))
    for i, m in enumerate(members):
        m.load_state_dict({k.split(".", 1)[1]: v for k, v in tensors.items() if k.startswith(f"m{i}.")})
        m.eval()
    return spec, members, meta
