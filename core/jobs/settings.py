"""Where a workspace's jobs run and how many at once: a workspace setting (`primer config`),
which one command may override (`--backend`, `--slots`) for the jobs it starts."""

import json
import os
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

from core.common.errors import PrimerError
from core.store.workspace import Workspace

BACKEND_NAMES = ("local", "ray")
"""The backends a workspace may name (`core.jobs.backends.BACKENDS` holds one object each)."""
META_KEY = "jobs"


@dataclass(frozen=True)
class JobSettings:
    """How jobs run (stored in the workspace)."""

    backend: str = "local"
    """Where a job's work runs: "local" (the job's own process on this machine) or "ray" (Ray
    tasks and actors, on a local cluster or the one at `ray_address`)."""
    slots: int = 1
    """How many jobs run at once; more wait in the queue."""
    ray_address: str = ""
    """The Ray cluster to join ("ray://host:10001" or "host:6379"); empty: `RAY_ADDRESS` if set,
    else a local cluster started for the job."""
    ray_cpus: int = 0
    """CPUs of a local cluster started for a job (0: every core of this machine)."""

    def __post_init__(self) -> None:
        if self.backend not in BACKEND_NAMES:
            raise PrimerError(f"the job backend is one of {', '.join(BACKEND_NAMES)}, not {self.backend!r}")
        for name, lo in (("slots", 1), ("ray_cpus", 0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= 4096:
                raise PrimerError(f"{name} must be a whole number from {lo} to 4096, not {v!r}")
        if not isinstance(self.ray_address, str) or any(c.isspace() for c in self.ray_address):
            raise PrimerError(f"ray_address must be an address without spaces, not {self.ray_address!r}")

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, raw: Any) -> "JobSettings":
        if not isinstance(raw, dict):
            raise PrimerError(f"job settings must be an object, not {raw!r}")
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(raw) - known)
        if unknown:
            raise PrimerError(f"unknown job settings {', '.join(unknown)}; known: {', '.join(sorted(known))}")
        return cls(**raw)


_OVERRIDE: dict[str, Any] = {}


def stored_settings(ws: Workspace) -> JobSettings:
    rows = ws.query("SELECT value FROM meta WHERE key = ?", (META_KEY,))
    if not rows:
        return JobSettings()
    try:
        raw = json.loads(rows[0][0])
    except (json.JSONDecodeError, RecursionError):
        raise PrimerError(
            "the workspace's job settings are damaged; `primer config --reset` rewrites them"
        ) from None
    return JobSettings.from_json(raw)


def job_settings(ws: Workspace) -> JobSettings:
    """The workspace's settings with this process's override (`override_settings`) on top."""
    return replace(stored_settings(ws), **_OVERRIDE)


def command_settings() -> JobSettings:
    """The default settings with this process's override on top: what the fresh workspaces a
    command makes (a comparison's) run their jobs with."""
    return replace(JobSettings(), **_OVERRIDE)


def save_settings(ws: Workspace, settings: JobSettings) -> None:
    with ws.transaction() as db:
        db.execute(
            "INSERT OR REPLACE INTO meta (key, value) VALUES (?, ?)",
            (META_KEY, json.dumps(settings.to_json())),
        )


ADDRESS_VAR = "PRIMER_RAY_ADDRESS"
"""Carries a command's `--address` to the job processes it starts (they read the rest of the
settings from the workspace, and their backend from their row)."""


def override_settings(**changes: Any) -> None:
    """Change the settings for what this process starts (a command's `--backend`, `--slots`,
    `--address`); None leaves a setting as stored. Checked now, so a bad override fails before
    any work."""
    given = {k: v for k, v in changes.items() if v is not None}
    replace(JobSettings(), **given)  # refuses unknown names and bad values
    _OVERRIDE.update(given)
    if "ray_address" in given:
        os.environ[ADDRESS_VAR] = given["ray_address"]


def ray_address(settings: JobSettings) -> str:
    """The cluster a job joins: its command's `--address`, else the setting, else `RAY_ADDRESS`
    (empty: a local cluster)."""
    return os.environ.get(ADDRESS_VAR) or settings.ray_address or os.environ.get("RAY_ADDRESS", "")


def clear_override() -> None:
    _OVERRIDE.clear()
    os.environ.pop(ADDRESS_VAR, None)


@contextmanager
def overridden(**changes: Any) -> Iterator[None]:
    """`override_settings` for the length of a `with` block."""
    before, address = dict(_OVERRIDE), os.environ.get(ADDRESS_VAR)
    override_settings(**changes)
    try:
        yield
    finally:
        _OVERRIDE.clear()
        _OVERRIDE.update(before)
        if address is None:
            os.environ.pop(ADDRESS_VAR, None)
        else:
            os.environ[ADDRESS_VAR] = address
