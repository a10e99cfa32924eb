"""Mean +- SE over seeds and the orderings against the error bars: exact values."""

from __future__ import annotations

import math

import pytest

from motiontrans.findings.stats import ZERO, Estimate, combine, compare, estimate, fisher_greater


def test_mean_and_standard_error_are_exact() -> None:
    e = estimate([0.25, 0.5, 0.75])
    # s^2 = (0.0625 + 0 + 0.0625) / 2 = 1/16; SE = sqrt(s^2 / 3) = sqrt(1/48)
    assert (e.mean, e.se, e.n) == (0.5, math.sqrt(1 / 48), 3)
    assert estimate([0.1, 0.1, 0.1]) == Estimate(0.1, 0.0, 3)
    assert estimate([0.3]) == Estimate(0.3, None, 1)
    with pytest.raises(ValueError):
        estimate([])


def test_a_signed_sum_adds_the_variances() -> None:
    a, b = Estimate(0.5, 0.3, 3), Estimate(0.25, 0.4, 3)
    assert combine([(1, a), (-1, b)]) == Estimate(0.25, 0.5, 3)  # sqrt(0.09 + 0.16)
    assert combine([]) == ZERO
    assert combine([(1, a), (1, Estimate(0.1, None, 1))]).se is None


def test_orderings_against_the_error_bars() -> None:
    hi, lo = Estimate(0.5, 0.1, 3), Estimate(0.2, 0.1, 3)
    assert compare(hi, lo) == "holds"
    assert compare(lo, hi) == "reversed"
    assert compare(Estimate(0.35, 0.1, 3), lo) == "overlaps"
    assert compare(Estimate(0.35, 0.1, 3), lo, "at_least") == "holds"
    assert compare(lo, hi, "at_least") == "reversed"
    assert compare(Estimate(0.1, 0.0, 3), ZERO) == "holds" and compare(ZERO, ZERO) == "overlaps"
    assert compare(Estimate(0.5, None, 1), lo) == "too few seeds"


def test_the_pooled_fisher_tail_is_exact() -> None:
    # 2 of 150 against 0 of 150: both successes in the first row, C(298,148) / C(300,150)
    assert fisher_greater(2, 150, 0, 150) == (150 * 149) / (300 * 299)
    assert fisher_greater(5, 5, 0, 5) == 1 / 252  # all five in the first row of ten
    assert fisher_greater(0, 10, 0, 10) == 1.0 and fisher_greater(0, 10, 3, 10) == 1.0
    with pytest.raises(ValueError, match="out of range"):
        fisher_greater(6, 5, 0, 5)
