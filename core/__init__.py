"""Primer's engine: workspaces, episodes, exact replay, goals and labels.

This package never imports `textual` or `rich`, so every capability is reachable
headlessly from the CLI, scripts and tests.
"""

import os

__version__ = "0.1.0"

# MKL picks its kernels by CPU (AVX-512 on one machine, AVX2 on another), and they round
# differently, so one seed trained other models on another machine. Its compatible branch
# (conditional numerical reproducibility) is the one branch MKL runs on every x86 CPU, Intel's
# and AMD's alike: on AMD it refuses the AVX2 branch and chooses by itself again. It cost 3% of
# PPO's speed here (docs/ray.md). Set before torch's first matrix product, which is when MKL
# reads it; MKL_CBWR=AUTO lets MKL choose again.
os.environ.setdefault("MKL_CBWR", "COMPATIBLE")
