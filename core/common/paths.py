"""Where shipped data and the default workspace live, independent of the cwd.

The shipped data (`data/`: presets and defaults) is the package `core.shipped`: an install maps
it to the checkout's `data/` folder (editable) or copies it (`pip install .`), and it is read
through `importlib.resources`, so Primer runs from any folder.
"""

import os
from importlib.resources import files
from pathlib import Path

from core.common.errors import PrimerError

SHIPPED = "core.shipped"


def _shipped() -> Path:
    try:
        return Path(str(files(SHIPPED)))
    except ModuleNotFoundError:  # a checkout run without an install (PYTHONPATH=.)
        return Path(__file__).resolve().parents[2] / "data"


def _default_workspace(data: Path) -> Path:
    """A checkout's `data/workspace` (its contents git-ignored); an installed copy's own data is
    no place to write, so there the user's data folder (`$XDG_DATA_HOME/primer/workspace`)."""
    if (data / "workspace").is_dir():
        return data / "workspace"
    xdg = Path(os.environ.get("XDG_DATA_HOME", ""))
    try:  # a relative XDG_DATA_HOME is to be ignored (the XDG spec)
        home = xdg if xdg.is_absolute() else Path.home() / ".local" / "share"
    except (RuntimeError, KeyError):  # no home folder at all: the folder the command runs in
        home = Path.cwd()
    return home / "primer" / "workspace"


DATA_DIR = Path(os.environ.get("PRIMER_DATA") or _shipped())
PRESETS_DIR = DATA_DIR / "presets"
DEFAULT_WORKSPACE = _default_workspace(DATA_DIR)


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
    if env is not None and not env.strip():  # set to nothing: a slip, as `-w ''` is, not the default
        raise PrimerError(
            "PRIMER_WORKSPACE is set but empty: name a folder, or unset it for the default"
            f" ({DEFAULT_WORKSPACE})"
        )
    if env:
        return expand(env, "PRIMER_WORKSPACE")
    return DEFAULT_WORKSPACE
