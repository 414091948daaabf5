"""A non-editable install runs from any folder, with its presets, defaults and styles."""

import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_the_listed_packages_are_the_folders_of_the_code_and_the_shipped_data() -> None:
    listed = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]
    folders = {
        ".".join(p.parent.relative_to(ROOT).parts)
        for top in ("core", "tui")
        for p in (ROOT / top).rglob("__init__.py")
    }
    assert sorted(listed) == sorted(folders | {"core.shipped", "core.shipped.presets"})


def test_an_installed_copy_runs_from_another_folder_with_its_shipped_data(tmp_path: Path) -> None:
    wheels, target, home, source = (tmp_path / d for d in ("wheels", "site", "home", "source"))
    home.mkdir()
    # Built from a copy: a build in the checkout would leave its build/ folder there.
    skip = shutil.ignore_patterns("__pycache__", "workspace", "bench-workspace")
    for part in ("core", "tui", "data"):
        shutil.copytree(ROOT / part, source / part, ignore=skip)
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, source / name)
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    subprocess.run(
        [*pip, "wheel", "--no-deps", "--no-build-isolation", "-w", str(wheels), str(source)],
        check=True,
        capture_output=True,
        cwd=tmp_path,
    )
    (wheel,) = wheels.glob("primer-*.whl")
    install = [*pip, "install", "--no-deps", "--target", str(target), str(wheel)]
    subprocess.run(install, check=True, cwd=tmp_path)
    env = {k: v for k, v in os.environ.items() if not k.startswith("PRIMER_")} | {
        "HOME": str(home),
        "PYTHONPATH": str(target),
        "XDG_DATA_HOME": "",
    }

    def primer(*args: str) -> str:
        command = [sys.executable, "-m", "core", *args]
        done = subprocess.run(command, cwd=home, env=env, capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr
        return done.stdout

    where = subprocess.run(
        [
            sys.executable,
            "-c",
            "import core, tui.app; from core.common.paths import DEFAULT_WORKSPACE as w; "
            "print(core.__file__, tui.app.__file__, w, sep='\\n')",
        ],
        cwd=home,
        env=env,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    assert where[0].startswith(str(target)) and where[1].startswith(str(target))
    # an installed copy's own folder is no place for a workspace
    assert where[2] == str(home / ".local" / "share" / "primer" / "workspace")
    assert (target / "tui" / "primer.tcss").is_file()
    primer("-w", "ws", "init", "--env", "LunarLander-v3")
    added = primer("-w", "ws", "goal", "add", "stable", "--preset", "lunarlander:stable")
    assert "lunarlander:stable" in added
    assert "stable" in primer("-w", "ws", "goals")


def test_an_installed_copy_keeps_its_workspace_in_the_users_data_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from core.common.paths import _default_workspace

    checkout = tmp_path / "checkout"
    (checkout / "workspace").mkdir(parents=True)
    assert _default_workspace(checkout) == checkout / "workspace"  # a checkout's own folder
    installed = tmp_path / "site" / "core" / "shipped"
    installed.mkdir(parents=True)
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    assert _default_workspace(installed) == tmp_path / "xdg" / "primer" / "workspace"
    monkeypatch.setenv("XDG_DATA_HOME", "relative/data")  # ignored, as the XDG spec says
    assert _default_workspace(installed) == tmp_path / "home" / ".local" / "share" / "primer" / "workspace"
