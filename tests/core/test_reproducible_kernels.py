"""The same seed trains the same model on any machine: MKL's kernels are pinned to one branch."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

# mkl_cbwr_get(1) answers which branch MKL runs: 2 is AUTO (MKL chooses), 3 COMPATIBLE.
MKL_CBWR_AUTO = 2
MKL_CBWR_COMPATIBLE = 3

# A fresh process (core first, then torch's first matrix product, as in every job) reports
# MKL's branch; torch builds without MKL have no such symbol.
PROBE = """
import ctypes, glob, os, sys
import core
import torch
torch.ones(64, 64) @ torch.ones(64, 64)
so = glob.glob(os.path.join(os.path.dirname(torch.__file__), "lib", "libtorch_cpu.so"))
lib = ctypes.CDLL(so[0]) if so else None
if lib is None or not hasattr(lib, "mkl_serv_cbwr_get"):
    sys.exit(3)
print(os.environ.get("MKL_CBWR"), lib.mkl_serv_cbwr_get(1))
"""


def probe(env: dict[str, str]) -> str:
    done = subprocess.run(
        [sys.executable, "-c", PROBE],
        env=env,
        cwd=Path(__file__).resolve().parents[2],
        capture_output=True,
        text=True,
        timeout=120,
    )
    if done.returncode == 3:
        pytest.skip("this torch build has no MKL")
    assert done.returncode == 0, done.stderr
    return done.stdout.strip()


def test_mkl_runs_its_compatible_branch_in_every_process_that_imports_core() -> None:
    env = {k: v for k, v in os.environ.items() if k != "MKL_CBWR"}
    assert probe(env) == f"COMPATIBLE {MKL_CBWR_COMPATIBLE}"


def test_a_users_own_mkl_setting_is_kept() -> None:
    assert probe({**os.environ, "MKL_CBWR": "AUTO"}) == f"AUTO {MKL_CBWR_AUTO}"
