"""Success-rate statistics: Wilson score intervals and the exact (binomial) McNemar test.

Both are computed from counts with the standard library only, so the numbers in a report
do not depend on which SciPy is installed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

Z_95 = 1.959963984540054  # two-sided 95 % normal quantile


@dataclass(frozen=True)
class Interval:
    """A success rate with its confidence interval, all in [0, 1]."""

    rate: float
    low: float
    high: float
    successes: int
    trials: int


def wilson_interval(successes: int, trials: int, z: float = Z_95) -> Interval:
    """Wilson score interval for ``successes`` out of ``trials`` (default 95 %).

    Unlike the normal (Wald) interval it stays inside [0, 1] and is not degenerate at 0 or
    ``trials`` successes, which matters for oracle-like rates near 1. With no trials the
    interval is the whole [0, 1] and the rate is NaN.
    """
    if trials < 0 or not 0 <= successes <= max(trials, 0):
        raise ValueError(
            f"need 0 <= successes <= trials, got successes={successes}, trials={trials}"
        )
    if trials == 0:
        return Interval(math.nan, 0.0, 1.0, 0, 0)
    p = successes / trials
    z2n = z * z / trials
    centre = (p + z2n / 2) / (1 + z2n)
    half = z * math.sqrt(p * (1 - p) / trials + z2n / (4 * trials)) / (1 + z2n)
    # Clamp only float round-off: the exact bounds are 0 at k = 0 and 1 at k = n.
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == trials else min(1.0, centre + half)
    return Interval(p, low, high, successes, trials)


@dataclass(frozen=True)
class McNemarResult:
    """Paired comparison of two policies on the same episodes.

    ``only_a`` counts episodes that A solved and B did not, ``only_b`` the reverse;
    episodes both solved or both failed carry no information about the difference.
    """

    only_a: int
    only_b: int
    p_value: float


def binomial_two_sided_p(k: int, n: int) -> float:
    """Exact two-sided p-value of ``k`` successes in ``n`` fair coin flips (doubled tail)."""
    if n == 0:
        return 1.0
    tail_k = min(k, n - k)
    tail = sum(math.comb(n, i) for i in range(tail_k + 1)) / 2**n
    return min(1.0, 2.0 * tail)


def mcnemar_exact(a: Sequence[bool], b: Sequence[bool]) -> McNemarResult:
    """Exact McNemar test on paired outcomes ``a[i]``, ``b[i]`` of the same episode ``i``."""
    if len(a) != len(b):
        raise ValueError(f"paired outcomes need equal lengths, got {len(a)} and {len(b)}")
    only_a = sum(1 for x, y in zip(a, b, strict=True) if x and not y)
    only_b = sum(1 for x, y in zip(a, b, strict=True) if y and not x)
    return McNemarResult(only_a, only_b, binomial_two_sided_p(only_a, only_a + only_b))


def wilson_half_width_bound(trials: int, z: float = Z_95) -> float:
    """Largest half-width a Wilson interval can have with ``trials`` trials (at rate 0.5)."""
    if trials <= 0:
        return 0.5
    return z * math.sqrt(0.25 / trials + z * z / (4 * trials * trials)) / (1 + z * z / trials)


def format_p_value(p: float) -> str:
    """Two significant digits below 0.001, else three decimals."""
    return f"{p:.2g}" if p < 0.001 else f"{p:.3f}"
