"""The range of the data a learned model was fitted on, and how fast to stop trusting it outside.

A network's output far from its training data is a guess, and PPO finds the
guesses that pay (docs/primitives.md, docs/land.md). Discriminators and reward
models both scale their output by `keep(x) = exp(-decay * outside(x))`, where
`outside` sums, over features, how far a row lies beyond the range, in units
of that feature's range.
"""

from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Support:
    lo: np.ndarray
    hi: np.ndarray
    decay: float

    @classmethod
    def of(cls, x: np.ndarray, decay: float, margin: float = 0.0) -> "Support":
        """The range of rows `x`, widened by `margin` of each feature's range on both sides."""
        lo, hi = x.min(axis=0), x.max(axis=0)
        pad = margin * (hi - lo)
        return cls(np.asarray(lo - pad, dtype=np.float32), np.asarray(hi + pad, dtype=np.float32), decay)

    def outside(self, x: np.ndarray) -> np.ndarray:
        rel = (x - self.lo) / (self.hi - self.lo + 1e-6)
        excess: np.ndarray = (np.maximum(0.0, -rel) + np.maximum(0.0, rel - 1.0)).sum(axis=1)
        return excess

    def keep(self, x: np.ndarray) -> np.ndarray:
        """How much of the model's output to keep per row: 1 inside the range, decaying outside."""
        if not self.decay:
            return np.ones(len(x))
        kept: np.ndarray = np.exp(-self.decay * self.outside(x))
        return kept

    def to_json(self) -> dict[str, Any]:
        return {"lo": self.lo.tolist(), "hi": self.hi.tolist(), "decay": self.decay}

    @classmethod
    def from_json(cls, raw: dict[str, Any], decay: float | None = None) -> "Support":
        d = float(raw["decay"]) if decay is None else decay
        return cls(np.asarray(raw["lo"], dtype=np.float32), np.asarray(raw["hi"], dtype=np.float32), d)
