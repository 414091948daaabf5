"""The one exception type that means "the user asked for something we cannot do".

The CLI turns it into a one-line message and exit code 2; anything else is a bug
and keeps its traceback.
"""

from dataclasses import dataclass


class PrimerError(Exception):
    """Bad input or an unusable workspace, explained in words a user can act on."""


@dataclass(frozen=True)
class Bound:
    """The whole numbers a setting takes, and why it stops there."""

    lo: int
    hi: int
    why: str = ""

    def check(self, name: str, value: object) -> int:
        """`value`, or a PrimerError naming the range and its reason."""
        if isinstance(value, bool) or not isinstance(value, int) or not self.lo <= value <= self.hi:
            because = f" ({self.why})" if self.why else ""
            raise PrimerError(f"{name} must be from {self.lo:,} to {self.hi:,}{because}, not {value!r}")
        return value
