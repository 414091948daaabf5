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


def check_support_of(support_of: Any) -> None:
    if support_of is not None and support_of not in SUPPORT_OF:
        raise PrimerError(
            f"a goal's support must be one of {', '.join(SUPPORT_OF)} or unset,"
            f" not {shown(repr(support_of), 80)}"
        )


def check_gamma(gamma: Any) -> None:
    """A discount in (0, 1], or None for PPO's default."""
    if gamma is not None:
        check_setting("goal", "gamma", gamma, *GAMMA_RANGE)


def parse_gamma(text: str) -> float:
    """A discount written as `text` (a flag's or a field's value), checked."""
    t = text.strip()
    try:  # float() takes "nan", "1_0" and digits of other scripts: only plain decimals here
        value = float(t) if t.isascii() and re.fullmatch(r"[0-9.eE+-]+", t) else None
    except ValueError:
        value = None
    if value is None:
        raise PrimerError(f"gamma must be a number in (0, 1], like 0.99, not {shown(repr(text), 80)}")
    check_gamma(value)
    return value
