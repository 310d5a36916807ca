"""Wilson intervals and the exact McNemar test against published and hand-computed values."""

from __future__ import annotations

import math

import pytest

from benchmarks.reporting.statistics import (
    binomial_two_sided_p,
    mcnemar_exact,
    wilson_half_width_bound,
    wilson_interval,
)


# Newcombe (1998), "Two-sided confidence intervals for the single proportion", Table I,
# method 3 (Wilson score interval without continuity correction).
@pytest.mark.parametrize(
    ("k", "n", "low", "high"),
    [(81, 263, 0.2553, 0.3662), (15, 148, 0.0624, 0.1605), (0, 20, 0.0, 0.1611),
     (1, 29, 0.0061, 0.1718)],
)  # fmt: skip
def test_wilson_matches_newcombe_table(k: int, n: int, low: float, high: float) -> None:
    interval = wilson_interval(k, n)
    assert interval.rate == pytest.approx(k / n)
    assert interval.low == pytest.approx(low, abs=6e-5)
    assert interval.high == pytest.approx(high, abs=6e-5)


@pytest.mark.parametrize(("k", "n"), [(0, 1), (3, 7), (50, 100), (97, 100), (100, 100)])
def test_wilson_matches_scipy(k: int, n: int) -> None:
    scipy_stats = pytest.importorskip("scipy.stats")
    ci = scipy_stats.binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    interval = wilson_interval(k, n)
    assert interval.low == pytest.approx(ci.low, abs=1e-12)
    assert interval.high == pytest.approx(ci.high, abs=1e-12)


def test_wilson_edges_and_errors() -> None:
    assert wilson_interval(100, 100).high == 1.0
    assert wilson_interval(100, 100).low == pytest.approx(0.96300, abs=1e-5)
    empty = wilson_interval(0, 0)
    assert math.isnan(empty.rate) and (empty.low, empty.high) == (0.0, 1.0)
    with pytest.raises(ValueError, match="successes=5, trials=3"):
        wilson_interval(5, 3)
    # The widest interval sits at rate 0.5.
    assert wilson_half_width_bound(100) == pytest.approx(
        (wilson_interval(50, 100).high - wilson_interval(50, 100).low) / 2
    )


def test_exact_binomial_hand_computed() -> None:
    # P(X <= 1 | n=10, 1/2) = (1 + 10) / 1024, doubled.
    assert binomial_two_sided_p(1, 10) == pytest.approx(22 / 1024)
    assert binomial_two_sided_p(9, 10) == pytest.approx(22 / 1024)
    assert binomial_two_sided_p(0, 6) == pytest.approx(2 / 64)
    assert binomial_two_sided_p(5, 10) == 1.0  # the doubled tail exceeds 1: capped
    assert binomial_two_sided_p(0, 0) == 1.0


def test_mcnemar_counts_only_discordant_pairs() -> None:
    # 4 both-succeed, 3 both-fail pairs carry no information; 1 vs 9 discordant.
    a = [True] * 4 + [False] * 3 + [True] * 1 + [False] * 9
    b = [True] * 4 + [False] * 3 + [False] * 1 + [True] * 9
    result = mcnemar_exact(a, b)
    assert (result.only_a, result.only_b) == (1, 9)
    assert result.p_value == pytest.approx(22 / 1024)
    identical = mcnemar_exact(a, a)
    assert (identical.only_a, identical.only_b, identical.p_value) == (0, 0, 1.0)
    with pytest.raises(ValueError, match="equal lengths, got 2 and 1"):
        mcnemar_exact([True, False], [True])


def test_mcnemar_matches_scipy_binomtest() -> None:
    scipy_stats = pytest.importorskip("scipy.stats")
    for only_a, only_b in [(0, 6), (3, 12), (20, 31), (7, 7)]:
        a = [True] * only_a + [False] * only_b
        b = [False] * only_a + [True] * only_b
        expected = scipy_stats.binomtest(only_a, only_a + only_b, 0.5).pvalue
        assert mcnemar_exact(a, b).p_value == pytest.approx(expected, rel=1e-12)
