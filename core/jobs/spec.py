"""Typed job specs: frozen dataclasses stored as JSON and read back into the same type.

A spec's fields carry their defaults and a docstring each; `to_json` writes them all, and
`from_json` reads a stored spec back checking every value's type, filling defaults only for
fields added since it was stored, and refusing names it does not know (so a typo in a spec
someone wrote by hand is an error, not a default).
"""

import dataclasses
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, ClassVar, Protocol, Self

from core.common.errors import PrimerError
from core.common.typed_json import dump, load
from core.jobs.context import JobContext
from core.store.workspace import Workspace

if TYPE_CHECKING:
    from core.learn.ppo import PPORun


class JobSpec:
    """Base of every job kind's spec (a frozen dataclass)."""

    kind: ClassVar[str]
    legacy: ClassVar[dict[str, str | None]] = {}
    """Names a stored spec may use from before, and the field each became (None: dropped)."""

    cpus: int
    """CPUs each unit of the job's work asks of a Ray cluster (a local job uses one)."""

    def to_json(self) -> dict[str, Any]:
        return {f.name: dump(getattr(self, f.name)) for f in dataclasses.fields(self)}  # type: ignore[arg-type]

    def check_inputs(self, ws: Workspace) -> None:
        """What the job reads from the workspace is there (a model's version, a menu's
        primitives), checked before it is queued or resumed rather than met after its training
        ran; a PrimerError says what is not. The default: nothing to check."""

    @classmethod
    def from_json(cls, raw: Any) -> Self:
        if not isinstance(raw, dict):
            raise PrimerError(f"a {cls.kind} job's spec must be an object, not {type(raw).__name__}")
        spec: Self = load(cls, raw, f"{cls.kind} job", cls.legacy)
        return spec

    def total(self) -> int:
        """The job's steps in all (its progress bar's length)."""
        raise NotImplementedError

    def checkpoints(self) -> dict[str, "PPORun"]:
        """The folders of the job's folder where its PPO runs keep a checkpoint that a resume
        goes on from, each with its run (settings and steps). The default: none."""
        return {}


class JobResult(Protocol):
    """What a finished job reports: a frozen record of its kind, stored in the job's row."""

    def to_json(self) -> dict[str, Any]: ...


@dataclasses.dataclass(frozen=True)
class JobKind:
    """A job kind: its spec's type (whose `kind` is the name in a job's row), its code, and the
    type of what it reports."""

    spec: type[JobSpec]
    run: Callable[[JobContext, Any], JobResult]
    """Runs a job of this kind in the process that owns the workspace; its result for the row."""
    result: type[JobResult]
    """The record `run` returns, read back from a row by `result_of`."""
    makes_primitive: bool = False
    """Its job ends by registering a primitive under the job's name."""

    @property
    def name(self) -> str:
        return self.spec.kind

    def result_of(self, raw: Any) -> JobResult:
        """A finished job's stored result read back into its record (what a job stopped early
        reports too: the fields it had no use for are None)."""
        result: JobResult = load(self.result, raw, f"a {self.name} job's result")
        return result
