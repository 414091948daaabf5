"""`core` must stay importable without textual or rich (docs/architecture.md)."""

import pkgutil
import subprocess
import sys

import core


def test_core_never_loads_textual_or_rich() -> None:
    modules = sorted(
        m.name for m in pkgutil.walk_packages(core.__path__, "core.") if m.name != "core.__main__"
    )
    code = (
        "import importlib, sys\n"
        f"for m in {modules!r}: importlib.import_module(m)\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('textual', 'rich', 'textual_image'))\n"
        "print(bad)\n"
        "sys.exit(1 if bad else 0)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    assert len(modules) > 10
