"""Where shipped data and the default workspace live, independent of the cwd."""

import os
from pathlib import Path

from core.common.errors import PrimerError

REPO_ROOT = Path(__file__).resolve().parents[2]
DATA_DIR = Path(os.environ.get("PRIMER_DATA", REPO_ROOT / "data"))
PRESETS_DIR = DATA_DIR / "presets"
DEFAULT_WORKSPACE = DATA_DIR / "workspace"


def expand(path: str | os.PathLike[str], what: str = "the path") -> Path:
    """`path` with a leading `~` or `~user` expanded, or a `PrimerError` naming `what` when
    there is no such home (pathlib raises a bare RuntimeError)."""
    try:
        return Path(path).expanduser()
    except RuntimeError:
        user = str(path).split("/", 1)[0]
        raise PrimerError(f"{what} {str(path)!r}: {user} names no home folder (no such user)") from None


def resolve_workspace(arg: str | os.PathLike[str] | None) -> Path:
    """The workspace folder: the argument, else `PRIMER_WORKSPACE`, else the default."""
    if arg:
        return expand(arg, "the workspace")
    env = os.environ.get("PRIMER_WORKSPACE")
    if env:
        return expand(env, "PRIMER_WORKSPACE")
    return DEFAULT_WORKSPACE
