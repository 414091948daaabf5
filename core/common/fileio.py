"""Writing files safely: atomically, exclusively, and never over what must not be overwritten.

Every file Primer writes goes to a temporary file created exclusively
(`O_EXCL`, by `tempfile`) in the target's own folder, so a symlink planted at a
predictable name is never followed, and is then renamed into place: a reader
sees the old file or the new one, never half of one. Temporary names carry the
writer's pid, so a sweep can tell a dead writer's leftovers from a live one's.
Output paths a user names are checked before any work: not a folder, not in a
missing folder, not an existing file unless `force`, never inside a workspace.
"""

import contextlib
import errno
import hashlib
import os
import re
import stat
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO

from core.common.errors import PrimerError
from core.common.paths import expand

TMP_SUFFIX = ".tmp"
# mkstemp makes owner-only files; a finished file gets the mode `open` would have given it.
_UMASK = os.umask(0)
os.umask(_UMASK)
TMP_MARK = "primer-"
_TMP_NAME = re.compile(r"^\..+\.primer-(\d+)\.[A-Za-z0-9_]{8}\.tmp$")
"""`.NAME.primer-PID.RANDOM.tmp`, the only names a sweep removes: the mark keeps another
program's hidden `.tmp` files (a workspace may be a home folder) out of it."""


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


@contextmanager
def atomic_writer(path: Path) -> Iterator[IO[bytes]]:
    """A binary file that becomes `path` when the block ends without an error (and is
    removed otherwise). A file system that refuses (read-only, full) is a `PrimerError`
    saying so: what was there stays, and the caller (a screen, a command) says it in words."""
    path = Path(path)
    prefix = f".{path.name}.{TMP_MARK}{os.getpid()}."
    with refusals(path):
        fd, tmp = tempfile.mkstemp(prefix=prefix, suffix=TMP_SUFFIX, dir=path.parent)
    try:
        with refusals(path):
            os.fchmod(fd, 0o666 & ~_UMASK)
            with os.fdopen(fd, "wb") as fh:
                yield fh
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, path)  # replaces a symlink at `path` itself, never its target
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


@contextmanager
def refusals(path: Path) -> Iterator[None]:
    """An OSError of the file system writing `path` as a `PrimerError` in words."""
    try:
        yield
    except OSError as exc:
        if exc.errno == errno.ENOSPC:
            full = "the disk is full; free some space (what is stored stays)"
            raise PrimerError(f"cannot write {path}: {full}") from None
        if exc.errno == errno.EROFS:
            raise PrimerError(f"cannot write {path}: the file system is read-only") from None
        raise PrimerError(f"cannot write {path}: {exc.strerror or exc}") from None


MAX_JSON_FILE = 16 * 2**20
"""The largest settings or report file (JSON) Primer reads; its own are a few KiB."""
MAX_WEIGHTS_FILE = 256 * 2**20
"""The largest weights file Primer reads; its networks are a few MiB at most."""


def links_under(folder: Path) -> list[Path]:
    """Every symbolic link inside `folder`, none of them followed."""
    found = []
    for top, dirs, files in os.walk(folder):
        found += [Path(top) / name for name in sorted((*dirs, *files)) if (Path(top) / name).is_symlink()]
    return found


def shared_under(folder: Path) -> list[Path]:
    """Every file inside `folder` that is a hard link to a file elsewhere too (Primer makes none:
    one was planted, and writing to it would write to that other file)."""
    found = []
    for top, _, files in os.walk(folder):
        for name in sorted(files):
            path = Path(top) / name
            try:
                if not path.is_symlink() and path.stat().st_nlink > 1:
                    found.append(path)
            except OSError:
                continue
    return found


def odd_under(folder: Path) -> list[Path]:
    """Every file inside `folder` that is neither a regular file, a folder nor a link: a FIFO, a
    socket or a device, which Primer never makes and never reads (reading one waits forever)."""
    found = []
    for top, dirs, files in os.walk(folder):
        for name in sorted((*dirs, *files)):
            path = Path(top) / name
            try:
                mode = path.lstat().st_mode
            except OSError:
                continue
            if not (stat.S_ISREG(mode) or stat.S_ISDIR(mode) or stat.S_ISLNK(mode)):
                found.append(path)
    return found


def check_regular(path: Path) -> None:
    """OSError unless `path` is a regular file: reading a FIFO or a device planted where a
    workspace file belongs would wait forever, or never end."""
    if not stat.S_ISREG(os.stat(path).st_mode):
        raise OSError(f"{path} is not a regular file")


def read_bounded(path: Path, limit: int) -> bytes:
    """The bytes of `path`, or OSError if it cannot be read, is not a regular file, or holds
    more than `limit`: memory stays bounded whatever a file claims to be."""
    check_regular(path)
    with open(path, "rb") as fh:
        data = fh.read(limit + 1)
    if len(data) > limit:
        raise OSError(f"{path} holds more than {limit // 2**20} MiB, more than Primer reads from such a file")
    return data


def read_tail(path: Path, limit: int) -> bytes:
    """The last `limit` bytes of `path` (a log that grew long is shown by its end), or OSError
    if it cannot be read or is not a regular file."""
    check_regular(path)
    with open(path, "rb") as fh:
        size = fh.seek(0, os.SEEK_END)
        fh.seek(max(0, size - limit))
        return fh.read(limit)


def write_bytes_atomic(path: Path, data: bytes) -> None:
    with atomic_writer(path) as fh:
        fh.write(data)


def write_with(path: Path, write: Callable[[IO[bytes]], None]) -> None:
    with atomic_writer(path) as fh:
        write(fh)


def check_output(out: Path | str, force: bool = False, workspace: Path | None = None) -> Path:
    """`out` as a path it is safe to write a new file to, or a `PrimerError` saying why not."""
    if not str(out).strip():
        raise PrimerError("the output path is empty")
    out = expand(out, "the output path")
    if out.is_dir():
        raise PrimerError(f"{out} is a folder; name a file to write")
    parent = out.parent
    if not parent.exists():
        raise PrimerError(f"cannot write {out}: folder {parent} does not exist")
    if not parent.is_dir():
        raise PrimerError(f"cannot write {out}: {parent} is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise PrimerError(f"cannot write {out}: folder {parent} is not writable")
    if workspace is not None and _inside(out, Path(workspace)):
        raise PrimerError(f"{out} is inside the workspace {workspace}; write exports somewhere else")
    other = workspace_holding(out)
    if other is not None:  # another workspace's database or files: --force never writes there
        raise PrimerError(f"{out} is inside the Primer workspace {other}; write exports somewhere else")
    if out.exists() or out.is_symlink():
        if not force:
            raise PrimerError(f"{out} exists; pass --force to overwrite it")
        if not out.is_file() and not out.is_symlink():
            raise PrimerError(f"{out} is not a regular file; refusing to overwrite it")
    return out


WORKSPACE_DB = "primer.sqlite"
"""The name of a workspace's database, which marks a folder as a workspace."""


def workspace_holding(path: Path) -> Path | None:
    """The workspace folder `path` lies in (a folder holding `WORKSPACE_DB`, the path's own or
    one above it, links resolved), or None."""
    try:
        here = path.resolve()
    except (OSError, RuntimeError):
        return None
    for folder in (here.parent, *here.parent.parents):
        with contextlib.suppress(OSError):
            if (folder / WORKSPACE_DB).exists() or (folder / WORKSPACE_DB).is_symlink():
                return folder
    return None


def _inside(path: Path, root: Path) -> bool:
    """Whether `path` lies in `root`, resolved, or as written: through a folder of the workspace
    that is a link elsewhere (perhaps into another workspace) it is still the workspace's path."""
    written = Path(os.path.abspath(path))
    for where, base in ((path.resolve(), root.resolve()), (written, Path(os.path.abspath(root)))):
        try:
            where.relative_to(base)
        except ValueError:
            continue
        return True
    return False


WORKSPACE_FOLDERS = ("episodes", "demos", "segments", "models", "jobs")
"""The folders Primer writes in a workspace: the only places its temporary files can be."""


def stale_temporaries(root: Path, min_age: float = 60.0) -> list[Path]:
    """Primer's temporary files in the workspace at `root` whose writer is gone: its pid is
    dead, or the file is a day old (a pid can be reused). Files younger than `min_age` seconds
    are left alone, and so is everything else: only Primer's own folders are searched (a
    workspace may sit in a home folder), never through a symbolic link, and only names its
    writers give (`_TMP_NAME`), so another program's files are never touched."""
    now = time.time()
    found = []
    for folder in (Path(root), *(Path(root) / f for f in WORKSPACE_FOLDERS)):
        if folder.is_symlink() or not folder.is_dir():
            continue
        walk = os.walk(folder) if folder != Path(root) else [(str(folder), [], os.listdir(folder))]
        for where, _, names in walk:
            for name in names:
                m = _TMP_NAME.match(name)
                path = Path(where) / name
                if m is None:
                    continue
                try:
                    st = path.lstat()
                except OSError:
                    continue
                age = now - st.st_mtime
                if not stat.S_ISREG(st.st_mode) or age < min_age:
                    continue
                if age > 86400 or not _alive(int(m.group(1))):
                    found.append(path)
    return found


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True
    return True
