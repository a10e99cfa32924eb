"""Mean and standard error over training seeds, and orderings checked against the error bars.

For the per-seed figures x_1 .. x_n of a row (each the mean over its tasks of one seed's SR or
Score, every task weighing the same as in the paper's tables):

    mean = (1/n) sum_i x_i
    SE   = s / sqrt(n),  s^2 = (1/(n-1)) sum_i (x_i - mean)^2      (sample SD, Bessel-corrected)

SE needs n >= 2 (None otherwise). The sums are exact (``fractions.Fraction`` over the binary
floats), so the only rounding is the final square root. A signed sum of rows (a gap such as
few-shot minus from-scratch) has mean sum_k c_k mean_k and SE sqrt(sum_k c_k^2 SE_k^2), treating
the rows' seeds as independent runs.

An ordering ``A > B`` *holds* beyond the error bars when the intervals mean +- SE do not overlap
with A above (A.mean - A.se > B.mean + B.se), is *reversed* when they do not overlap with B above,
and *overlaps* otherwise. ``A >= B`` within noise holds unless it is reversed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Literal

Outcome = Literal["holds", "reversed", "overlaps", "too few seeds"]


@dataclass(frozen=True)
class Estimate:
    mean: float
    se: float | None  # None: fewer than 2 seeds
    n: int  # seeds

    def interval(self) -> tuple[float, float] | None:
        return None if self.se is None else (self.mean - self.se, self.mean + self.se)


ZERO = Estimate(0.0, 0.0, 0)  # an exact constant (the empty sum)


def estimate(values: Sequence[float]) -> Estimate:
    """Mean and SE (module docstring) of per-seed values."""
    if not values:
        raise ValueError("no values")
    exact = [Fraction(v) for v in values]
    n = len(exact)
    mean = sum(exact, Fraction(0)) / n
    if n < 2:
        return Estimate(float(mean), None, n)
    variance = sum(((x - mean) ** 2 for x in exact), Fraction(0)) / (n - 1)
    return Estimate(float(mean), math.sqrt(variance / n), n)


def combine(terms: Sequence[tuple[int, Estimate]]) -> Estimate:
    """sum_k c_k X_k of independent estimates (module docstring)."""
    if not terms:
        return ZERO
    mean = sum((Fraction(c) * Fraction(e.mean) for c, e in terms), Fraction(0))
    n = min(e.n for _, e in terms)
    if any(e.se is None for _, e in terms):
        return Estimate(float(mean), None, n)
    variance = sum((Fraction(c * c) * Fraction(e.se) ** 2 for c, e in terms if e.se is not None), Fraction(0))
    return Estimate(float(mean), math.sqrt(variance), n)


def compare(higher: Estimate, lower: Estimate, kind: Literal["greater", "at_least"] = "greater") -> Outcome:
    """Whether ``higher > lower`` (or ``>=`` within noise) holds beyond the error bars."""
    hi, lo = higher.interval(), lower.interval()
    if hi is None or lo is None:
        return "too few seeds"
    if lo[0] > hi[1]:
        return "reversed"
    if kind == "at_least" or hi[0] > lo[1]:
        return "holds"
    return "overlaps"


def fisher_greater(a: int, n1: int, b: int, n2: int) -> float:
    """One-sided Fisher exact test on pooled rollouts: the chance, with the rows' successes
    exchangeable (the hypergeometric law given the total ``a + b``), that the first row gets ``a``
    or more of them. Small: the first row's rate is higher beyond chance. Exact in integers."""
    if not (0 <= a <= n1 and 0 <= b <= n2):
        raise ValueError(f"successes out of range: {a}/{n1}, {b}/{n2}")
    total, n = a + b, n1 + n2
    tail = sum(math.comb(total, x) * math.comb(n - total, n1 - x) for x in range(a, min(total, n1) + 1))
    return float(Fraction(tail, math.comb(n, n1)))
