"""One seed of a comparison: its methods in order, primer first, each row stored once finished."""

from pathlib import Path

from .methods import RUNNERS, Progress, Unit
from .spec import NEEDS_PRIMER, CompareConfig, Row, load_row, save_row


def run_order(methods: tuple[str, ...]) -> list[str]:
    """primer first when anything needs it (then it runs even if not asked for), the rest as asked."""
    rest = [m for m in methods if m != "primer"]
    need = "primer" in methods or any(m in NEEDS_PRIMER for m in rest)
    return (["primer"] if need else []) + rest


def run_seed(root: Path, cfg: CompareConfig, seed: int, progress: Progress) -> list[Row]:
    """Every method on one seed, primer first; rows stored as each finishes."""
    from core.study.casestudy import find_study

    study = find_study(cfg.study)
    rows: list[Row] = []
    primer: Row | None = None
    for method in run_order(cfg.methods):
        row = load_row(root, method, seed)
        if row is None:
            unit = Unit(
                root, seed, cfg.casestudy, study, progress, primer, cfg.dagger_rounds, cfg.expert_depth
            )
            row = RUNNERS[method](unit)
            save_row(root, row)
        if method == "primer":
            primer = row
        rows.append(row)
    return rows
