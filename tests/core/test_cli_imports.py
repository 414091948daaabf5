"""The CLI's help and listings answer without loading torch or stable-baselines3 (seconds when busy)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

HEAVY = ("torch", "stable_baselines3")


def heavy_modules_loaded(*argv: str) -> list[str]:
    """Run `primer ARGV` in a fresh interpreter; the heavy top-level packages it imported."""
    code = (
        "import json, sys\n"
        "from core.cli import main\n"
        "try:\n"
        f"    main({list(argv)!r})\n"
        "except SystemExit:\n"
        "    pass\n"
        f"print('HEAVY', json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in {HEAVY!r})))\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    line = next(ln for ln in r.stdout.splitlines() if ln.startswith("HEAVY "))
    loaded: list[str] = json.loads(line.removeprefix("HEAVY "))
    return loaded


def test_help_does_not_import_torch() -> None:
    assert heavy_modules_loaded("--help") == []


@pytest.mark.parametrize("command", [["episodes"], ["labels", "stable"], ["goals"], ["jobs"]])
def test_listings_do_not_import_torch(ws_path: Path, command: list[str]) -> None:
    assert heavy_modules_loaded(*command, "-w", str(ws_path)) == []
