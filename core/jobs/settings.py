"""Where a workspace's jobs run and how many at once: a workspace setting (`primer config`),
which one command may override (`--backend`, `--slots`) for the jobs it starts."""

import json
import os
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from typing import Any

from core.common.errors import Bound, PrimerError
from core.common.jsonl import stored_loads
from core.jobs.backend_protocol import Backend, OptionValue
from core.jobs.backends import BACKEND_NAMES, all_options, backend_named, option_key
from core.jobs.work import Executor
from core.store.workspace import Workspace

SLOTS = Bound(1, 4096, "jobs that run at once on one machine")
META_KEY = "jobs"
OPTIONS_VAR = "PRIMER_JOB_OPTIONS"
"""Carries a command's backend options (`--address`) to the job processes it starts, as JSON
(they read the rest of the settings from the workspace, and their backend from their row)."""


@dataclass(frozen=True)
class JobSettings:
    """How jobs run (stored in the workspace)."""

    backend: str = "local"
    """Where a job's work runs: one of `core.jobs.backends.BACKENDS` ("local": the job's own
    process)."""
    slots: int = 1
    """How many jobs run at once; more wait in the queue."""
    options: Mapping[str, OptionValue] = field(default_factory=dict)
    """The backends' options by `<backend>_<option>` (`ray_address`); those not given take their
    backend's defaults."""

    def __post_init__(self) -> None:
        if self.backend not in BACKEND_NAMES:
            raise PrimerError(f"the job backend is one of {', '.join(BACKEND_NAMES)}, not {self.backend!r}")
        SLOTS.check("slots", self.slots)
        known = all_options()
        for key, value in self.options.items():
            if key not in known:
                raise PrimerError(f"unknown job setting {key!r}; known: {', '.join(_names())}")
            known[key][1].check(value, key)
        # Every option present, defaults filled in: settings equal when they run jobs alike.
        filled = {key: self.options.get(key, o.default) for key, (_, o) in known.items()}
        object.__setattr__(self, "options", filled)

    def of(self, backend: Backend) -> dict[str, OptionValue]:
        """A backend's options by their short names, defaults filled in."""
        return {o.name: self.options[option_key(backend, o)] for o in backend.options}

    def to_json(self) -> dict[str, Any]:
        return {"backend": self.backend, "slots": self.slots, **self.options}

    @classmethod
    def from_json(cls, raw: Any) -> "JobSettings":
        if not isinstance(raw, dict):
            raise PrimerError(f"job settings must be an object, not {raw!r}")
        unknown = sorted(set(raw) - set(_names()))
        if unknown:
            raise PrimerError(f"unknown job settings {', '.join(unknown)}; known: {', '.join(_names())}")
        options = {k: v for k, v in raw.items() if k not in ("backend", "slots")}
        return cls(raw.get("backend", "local"), raw.get("slots", 1), options)

    def changed(self, **changes: Any) -> "JobSettings":
        """These settings with some changed by name (`backend`, `slots` or an option's)."""
        top = {k: changes.pop(k) for k in ("backend", "slots") if k in changes}
        return replace(self, **top, options={**self.options, **changes})


def _names() -> list[str]:
    return ["backend", "slots", *all_options()]


_OVERRIDE: dict[str, Any] = {}


def stored_settings(ws: Workspace) -> JobSettings:
    rows = ws.query("SELECT value FROM meta WHERE key = ?", (META_KEY,))
    if not rows:
        return JobSettings()
    try:
        raw = stored_loads(rows[0][0])
    except (TypeError, ValueError, RecursionError):  # not JSON, or an integer of 5,000 digits
        raise PrimerError(
            "the workspace's job settings are damaged; `primer config --reset` rewrites them"
        ) from None
    try:
        return JobSettings.from_json(raw)
    except PrimerError as exc:  # stored, not typed now: say where it is and how to mend it
        raise PrimerError(
            f"the workspace's job settings are damaged ({exc}); `primer config --reset` rewrites them"
        ) from None


def job_settings(ws: Workspace) -> JobSettings:
    """The workspace's settings with the options a command carried to this job process
    (`OPTIONS_VAR`) and this process's override (`override_settings`) on top."""
    return stored_settings(ws).changed(**_carried(), **_OVERRIDE)


def command_settings() -> JobSettings:
    """The default settings with this process's override on top: what the fresh workspaces a
    command makes (a comparison's) run their jobs with."""
    return JobSettings().changed(**_carried(), **_OVERRIDE)


def _carried() -> dict[str, Any]:
    raw = os.environ.get(OPTIONS_VAR, "")
    try:
        given = stored_loads(raw) if raw else {}
    except (ValueError, RecursionError):
        raise PrimerError(f"${OPTIONS_VAR} is not JSON: {raw[:80]!r}") from None
    if not isinstance(given, dict) or not set(given) <= set(all_options()):
        raise PrimerError(f"${OPTIONS_VAR} holds no backend options: {raw[:80]!r}")
    return {k: v for k, v in given.items() if k not in _OVERRIDE}


def save_settings(ws: Workspace, settings: JobSettings) -> None:
    with ws.transaction() as db:
        db.execute(
            "INSERT OR REPLACE INTO meta (key, value) VALUES (?, ?)",
            (META_KEY, json.dumps(settings.to_json())),
        )


def override_settings(**changes: Any) -> None:
    """Change the settings for what this process starts (a command's `--backend`, `--slots`,
    `--address`); None leaves a setting as stored. Checked now, so a bad override fails before
    any work; the options reach the job processes it starts through `OPTIONS_VAR`."""
    given = {k: v for k, v in changes.items() if v is not None}
    JobSettings().changed(**given)  # refuses unknown names and bad values
    _OVERRIDE.update(given)
    options = {k: v for k, v in _OVERRIDE.items() if k not in ("backend", "slots")}
    if options:
        os.environ[OPTIONS_VAR] = json.dumps({**_carried(), **options})


def clear_override() -> None:
    _OVERRIDE.clear()
    os.environ.pop(OPTIONS_VAR, None)


@contextmanager
def overridden(**changes: Any) -> Iterator[None]:
    """`override_settings` for the length of a `with` block."""
    before, carried = dict(_OVERRIDE), os.environ.get(OPTIONS_VAR)
    override_settings(**changes)
    try:
        yield
    finally:
        _OVERRIDE.clear()
        _OVERRIDE.update(before)
        if carried is None:
            os.environ.pop(OPTIONS_VAR, None)
        else:
            os.environ[OPTIONS_VAR] = carried


def backend_of(settings: JobSettings) -> Backend:
    return backend_named(settings.backend)


def executor_for(backend: str, settings: JobSettings) -> Executor:
    """The executor of a job stored with `backend` (the settings may have changed since)."""
    b = backend_named(backend)
    return b.executor(settings.of(b))


def describe(settings: JobSettings) -> str:
    """Where jobs run and how many at once, in words."""
    b = backend_of(settings)
    return f"{b.describe(settings.of(b))}, {settings.slots} at a time"


def seeds_side_by_side(settings: JobSettings, seeds: int) -> int:
    """How many seeds of a comparison run side by side unless told."""
    return backend_of(settings).seeds_at_once(seeds)


@contextmanager
def command_cluster(settings: JobSettings) -> Iterator[None]:
    """Around a command that starts many jobs: its backend's shared cluster, and the options
    the jobs started inside run with."""
    b = backend_of(settings)
    with b.cluster(settings.of(b)) as changes, overridden(**{f"{b.name}_{k}": v for k, v in changes.items()}):
        yield
