import pytest

from core.common.stats import mean_ci, wilson


def test_a_mean_of_probabilities_has_its_interval_inside_0_and_1() -> None:
    few = [0.0, 0.0, 0.0, 0.85]  # one good episode among poor ones: the normal interval crosses 0
    m, lo, hi = mean_ci(few)
    assert lo < 0 < m
    m2, lo2, hi2 = mean_ci(few, within=(0.0, 1.0))
    assert (m2, hi2) == (m, hi) and lo2 == 0.0
    assert mean_ci([1.0, 1.0, 0.9], within=(0.0, 1.0))[2] == 1.0
    assert mean_ci([0.5]) == (0.5, 0.5, 0.5)


def test_wilson_stays_inside_0_and_1() -> None:
    assert wilson(0, 10)[0] == pytest.approx(0.0, abs=1e-12) and wilson(10, 10)[1] == pytest.approx(1.0)
    assert wilson(0, 10)[0] >= 0.0 and wilson(10, 10)[1] <= 1.0
    lo, hi = wilson(5, 10)
    assert lo == pytest.approx(1 - hi)
