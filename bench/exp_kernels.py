"""Whether one seed trains the same model under another CPU's MKL kernels.

    python bench/exp_kernels.py [--steps 4096]

Trains the same seeded SB3 PPO on LunarLander-v3 (one thread) in a fresh process per setting of
MKL's code branch and prints a digest of the weights and the seconds. `MKL_ENABLE_INSTRUCTIONS`
caps the instructions MKL may use, which is what running on an older CPU does; `MKL_CBWR` pins
MKL to one branch (conditional numerical reproducibility), which is what Primer sets
(`core/__init__.py`). Equal digests mean equal models, bit for bit.
"""

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

TRAIN = """
import hashlib, sys
import torch
torch.set_num_threads(1)
import gymnasium as gym
from stable_baselines3 import PPO
model = PPO("MlpPolicy", gym.make("LunarLander-v3"), seed=0, n_steps=1024, batch_size=64,
            n_epochs=4, verbose=0)
model.learn(int(sys.argv[1]))
h = hashlib.sha256()
for t in model.policy.state_dict().values():
    h.update(t.numpy().tobytes())
print(h.hexdigest()[:16])
"""

SETTINGS: tuple[tuple[str, dict[str, str]], ...] = (
    ("MKL chooses (MKL_CBWR unset)", {}),
    ("an AVX2 CPU (MKL_ENABLE_INSTRUCTIONS=AVX2)", {"MKL_ENABLE_INSTRUCTIONS": "AVX2"}),
    ("an SSE4.2 CPU (MKL_ENABLE_INSTRUCTIONS=SSE4_2)", {"MKL_ENABLE_INSTRUCTIONS": "SSE4_2"}),
    ("MKL's AVX2 branch (MKL_CBWR=AVX2)", {"MKL_CBWR": "AVX2"}),
    ("MKL's AVX2 branch on an AVX2 CPU", {"MKL_CBWR": "AVX2", "MKL_ENABLE_INSTRUCTIONS": "AVX2"}),
    ("Primer's pin (MKL_CBWR=COMPATIBLE)", {"MKL_CBWR": "COMPATIBLE"}),
    ("Primer's pin on an AVX2 CPU", {"MKL_CBWR": "COMPATIBLE", "MKL_ENABLE_INSTRUCTIONS": "AVX2"}),
)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--steps", type=int, default=4096)
    a = p.parse_args()
    base = {k: v for k, v in os.environ.items() if not k.startswith("MKL_")}
    print(f"{'setting':48} {'weights':16} seconds")
    for name, extra in SETTINGS:
        start = time.perf_counter()
        done = subprocess.run(
            [sys.executable, "-c", TRAIN, str(a.steps)],
            env={**base, **extra},
            cwd=ROOT,
            capture_output=True,
            text=True,
            check=True,
        )
        print(f"{name:48} {done.stdout.strip():16} {time.perf_counter() - start:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
