"""Where shipped data and the default workspace live, independent of the cwd."""

import os
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
DATA_DIR = Path(os.environ.get("PRIMER_DATA", REPO_ROOT / "data"))
PRESETS_DIR = DATA_DIR / "presets"
DEFAULT_WORKSPACE = DATA_DIR / "workspace"


def resolve_workspace(arg: str | os.PathLike[str] | None) -> Path:
    """The workspace folder: the argument, else `PRIMER_WORKSPACE`, else the default."""
    if arg:
        return Path(arg).expanduser()
    env = os.environ.get("PRIMER_WORKSPACE")
    if env:
        return Path(env).expanduser()
    return DEFAULT_WORKSPACE
