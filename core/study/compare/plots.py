"""The comparison's plots as PNG: success against PPO steps (median line and min-max band over
seeds, from each run's validation rounds) and success against the feedback a person gave."""

import math
from pathlib import Path
from statistics import median
from typing import Any

from .spec import METHOD_NAMES, METHODS, Row, feedback_items

COLOURS = {m.name: m.colour for m in METHODS}
"""Each method's colour, by its name."""


def round_ticks(top: float, most: int = 5) -> list[float]:
    """Ticks from 0 to past `top` at a round step (1, 2 or 5 times a power of ten), at most
    `most` + 1 of them, so an axis reads 0, 1,000,000, 2,000,000 rather than 212,992, 1,316,864."""
    if top <= 0:
        return [0.0]
    raw = top / most
    power = 10 ** math.floor(math.log10(raw))
    step = next(k * power for k in (1, 2, 5, 10) if k * power >= raw)
    n = math.ceil(top / step - 1e-9)
    return [k * step for k in range(n + 1)]


def count_text(value: float) -> str:
    """A count as the comparison's table writes it: 1,015,808."""
    return f"{value:,.0f}"


def curve_band(rows: list[Row]) -> tuple[list[int], list[float], list[float], list[float]]:
    """Over seeds, at each round: median steps, median, min and max validation success."""
    curves = [r.curve for r in rows if r.curve]
    n = min((len(c) for c in curves), default=0)
    xs = [int(median(c[k][0] for c in curves)) for k in range(n)]
    at = [[c[k][1] for c in curves] for k in range(n)]
    return xs, [median(v) for v in at], [min(v) for v in at], [max(v) for v in at]


def plot_all(root: Path, rows: list[Row]) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for method in METHOD_NAMES:
        mine = [r for r in rows if r.method == method]
        if not mine:
            continue
        xs, mid, lo, hi = curve_band(mine)
        if xs:
            ax.plot(
                xs,
                [100 * v for v in mid],
                marker="o",
                color=COLOURS[method],
                label=f"{method} (n={len(mine)})",
            )
            ax.fill_between(
                xs, [100 * v for v in lo], [100 * v for v in hi], color=COLOURS[method], alpha=0.2
            )
        else:  # no PPO rounds: its final success as a level
            ax.axhline(
                100 * median(r.success for r in mine),
                color=COLOURS[method],
                linestyle="--",
                label=f"{method} (no rounds, final)",
            )
    paths.append(
        _finish(
            fig,
            ax,
            "PPO steps (primitives included)",
            "validation success (%)",
            "Success against PPO steps: median and min-max over seeds",
            root / "success-vs-ppo-steps.png",
        )
    )

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for method in METHOD_NAMES:
        mine = [r for r in rows if r.method == method]
        if not mine:
            continue
        x = [feedback_items(r) for r in mine]
        y = [100 * r.success for r in mine]
        ax.scatter(x, y, color=COLOURS[method], alpha=0.5)
        ym = median(y)
        ax.errorbar(
            [median(x)],
            [ym],
            yerr=[[ym - min(y)], [max(y) - ym]],
            color=COLOURS[method],
            marker="D",
            capsize=4,
            label=method,
        )
    paths.append(
        _finish(
            fig,
            ax,
            "feedback items a person gave (labels, choices, judged pairs, decisions, episodes watched)",
            "success on unseen seeds (%)",
            "Success against feedback: each seed, and median with range",
            root / "success-vs-feedback.png",
        )
    )
    return paths


def _finish(fig: Any, ax: Any, xlabel: str, ylabel: str, title: str, path: Path) -> Path:
    """Axes, legend and grid as both plots have them; the figure saved to `path` and closed."""
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter

    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_ylim(-3, 103)
    ax.set_yticks([0, 25, 50, 75, 100])
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:.0f}%"))
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: count_text(v)))
    ax.set_title(title)
    # Below the axes, so it never covers a curve.
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=3, frameon=False)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
