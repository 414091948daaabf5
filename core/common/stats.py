"""Intervals for every reported rate and mean (95%)."""

import math
from collections.abc import Sequence

Z95 = 1.959963984540054


def wilson(successes: int, n: int) -> tuple[float, float]:
    """95% Wilson score interval of a proportion."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1 + Z95**2 / n
    centre = (p + Z95**2 / (2 * n)) / denom
    half = Z95 * math.sqrt(p * (1 - p) / n + Z95**2 / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def mean_ci(values: Sequence[float], within: tuple[float, float] | None = None) -> tuple[float, float, float]:
    """Mean and its 95% normal-approximation interval, cut to `within` where the values cannot
    leave it (a mean of probabilities is never below 0)."""
    n = len(values)
    if n == 0:
        return (float("nan"), float("nan"), float("nan"))
    m = sum(values) / n
    if n == 1:
        return (m, m, m)
    sd = math.sqrt(sum((v - m) ** 2 for v in values) / (n - 1))
    half = Z95 * sd / math.sqrt(n)
    if within is not None:
        return (m, max(within[0], m - half), min(within[1], m + half))
    return (m, m - half, m + half)


def success_title(name: object) -> str:
    """How a report's success rate is titled, by its `name`: "success", or the env kit's word
    ("landing success")."""
    name = name or "success"
    return "success" if name == "success" else f"{name} success"
