"""What a backend is: the `Backend` protocol and the options it declares (`BackendOption`).

The registry of backends is `core.jobs.backends`; this module sits below every backend, so a
backend's own module needs nothing but it.
"""

import contextlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Protocol

from core.common.errors import Bound, PrimerError
from core.common.text import quoted
from core.jobs.work import Executor

OPTION_BOUND = Bound(0, 4096, "no cluster Primer starts has more")
OptionValue = str | int
Options = Mapping[str, OptionValue]
"""A backend's own options by their short names, every one present (defaults filled in)."""


@dataclass(frozen=True)
class BackendOption:
    """One setting of a backend: a text without spaces, or a whole number from 0, by its default."""

    name: str
    default: OptionValue
    about: str
    flag: str = ""
    """The flag by which a command that starts jobs sets it for them ("--address"); empty: none."""
    form: Callable[[str], None] | None = None
    """A text option's own check of its form (a PrimerError saying what it must look like)."""

    @property
    def bound(self) -> Bound | None:
        """A whole-number option's range, which its flags check too."""
        return OPTION_BOUND if isinstance(self.default, int) else None

    def check(self, value: object, key: str) -> OptionValue:
        if isinstance(self.default, int):
            return OPTION_BOUND.check(key, value)
        if isinstance(value, str) and len(value) > 1000:
            raise PrimerError(f"{key} is {len(value):,} characters long; at most 1,000")
        if not isinstance(value, str) or not all(c.isprintable() and not c.isspace() for c in value):
            raise PrimerError(
                f"{key} must be a text without spaces or control characters, not {quoted(str(value), 80)}"
            )
        if self.form is not None:
            self.form(value)
        return value


class Backend(Protocol):
    name: str
    about: str
    """What `--backend NAME` means, in a few words."""
    options: tuple[BackendOption, ...]

    def executor(self, options: Options) -> Executor:
        """What runs a job's units of work, in the job's process."""
        ...

    def cluster(self, options: Options) -> contextlib.AbstractContextManager[Options]:
        """Around a command that starts many jobs: what they share while it runs. It yields the
        options the jobs started inside it run with instead (none: as they are)."""
        ...

    def seeds_at_once(self, seeds: int) -> int:
        """How many seeds of a comparison run side by side unless told."""
        ...

    def describe(self, options: Options) -> str:
        """Where the work runs, in words ("locally", "on Ray (a local cluster)")."""
        ...
