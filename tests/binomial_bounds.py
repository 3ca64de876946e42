"""Binomial bounds for the statistical tests: counts that honest estimators pass by design.

A test that counts successes (intervals covering the truth, modes found) over n independent
seeds holds a Binomial(n, p) count. Pinning the count measured on some seeds fails on other
seeds by chance; a floor derived from the binomial distribution fails an honest estimator with
a stated probability only, and a bad one (intervals too narrow) with near certainty.
"""

from __future__ import annotations

from scipy import stats


def coverage_floor(n: int, coverage: float = 0.95, false_failure: float = 1e-3) -> int:
    """The smallest count k with P(X < k) <= ``false_failure`` for X ~ Binomial(n, coverage).

    Parameters
    ----------
    n : int
        Independent trials (seeds, or seeds x angles pooled).
    coverage : float
        The success probability of an honest estimator (0.95 for a 95 % interval).
    false_failure : float
        Probability that an honest estimator's count falls below the floor (per check; a test
        with m checks fails an honest estimator with probability at most m times this).

    Examples
    --------
    >>> coverage_floor(20), coverage_floor(140), coverage_floor(24)
    (15, 124, 19)
    """
    # ppf(q) is the smallest k with cdf(k) >= q: cdf(k - 1) < q, so P(X < k) <= q
    return int(stats.binom.ppf(false_failure, n, coverage))


def count_ceiling(n: int, rate: float, false_failure: float = 1e-3) -> int:
    """The largest count k with P(X > k) <= ``false_failure`` for X ~ Binomial(n, rate).

    For rare events (a raw peak more than a bin off): ``rate`` an upper estimate of the
    honest rate, ``n`` the trials.

    Examples
    --------
    >>> count_ceiling(840, 1 / 840), count_ceiling(20, 0.02)
    (5, 3)
    """
    return int(stats.binom.isf(false_failure, n, rate))
