"""The settings a goal keeps for how its discriminator and primitive are trained, checked.

`core.store.goals` stores them with each goal and `core.store.presets` reads them from preset
files; both check them here.
"""

import re
from typing import Any

from core.common.errors import PrimerError
from core.common.numbers import check_setting
from core.common.text import shown

SUPPORT_OF = ("labels", "positives")
"""Whose range a goal's discriminator trusts (`core.learn.support`): every frame labelled for it,
or only those labelled yes."""
GAMMA_RANGE = (1e-6, 1.0)
"""A discount: 1 counts every later step as much as this one, 1e-6 as good as none (PPO's own
bound)."""


def check_support_of(support_of: Any) -> None:
    if support_of is not None and support_of not in SUPPORT_OF:
        raise PrimerError(
            f"a goal's support must be one of {', '.join(SUPPORT_OF)} or unset,"
            f" not {shown(repr(support_of), 80)}"
        )


def check_gamma(gamma: Any, kind: str = "goal") -> None:
    """A discount from 1e-6 to 1 (`GAMMA_RANGE`), or None for PPO's default; `kind` names whose
    setting it is in the refusal ("goal", "PPO")."""
    if gamma is not None:
        check_setting(kind, "gamma", gamma, *GAMMA_RANGE, why="a discount: 1 counts every later step fully")


def parse_gamma(text: str, kind: str = "goal") -> float:
    """A discount written as `text` (a flag's or a field's value), checked."""
    t = text.strip()
    try:  # float() takes "nan", "1_0" and digits of other scripts: only plain decimals here
        value = float(t) if t.isascii() and re.fullmatch(r"[0-9.eE+-]+", t) else None
    except ValueError:
        value = None
    if value is None:
        raise PrimerError(
            f"{kind} setting gamma must be a number from {GAMMA_RANGE[0]:g} to {GAMMA_RANGE[1]:g}"
            " (a discount), like 0.99,"
            f" not {shown(repr(text), 80)}"
        )
    check_gamma(value, kind)
    return value
