"""Interval estimates for a Monte-Carlo run: Wilson intervals of status fractions and
order-statistic intervals of quantiles.

A sample's status comes from two runs, at the step ``h`` and at the check step
(:mod:`.mc_samples`): it is ``diverged`` only when both diverged; a sample that
diverged at one step only is ``not_converged`` (numerically unresolved) and counted in
``status_changes_with_step``.  Quantiles of a metric are taken over every sample, a
diverged one counting as ``+inf`` (worse than any bounded run), so a percentile is
infinite exactly when more than its share of samples diverged.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["STATUSES", "Z95", "classify", "quantile_ci", "status_fractions", "wilson"]

#: z of a two-sided 95 % normal interval.
Z95 = 1.959963984540054
STATUSES = ("ok", "not_converged", "diverged")


def classify(diverged_main: bool, diverged_check: bool, change: float, rtol: float) -> str:
    """A sample's status from its runs at the step and at the check step.

    ``diverged`` only when it diverged at both steps; diverged at one step only is
    ``not_converged``; bounded at both: ``ok`` when ``change`` (the relative change of
    IAE/ITAE between the two) is at most ``rtol``.
    """
    if diverged_main and diverged_check:
        return "diverged"
    if diverged_main or diverged_check:
        return "not_converged"
    return "ok" if change <= rtol else "not_converged"


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a proportion ``k / n`` (95 % by default)."""
    if n <= 0:
        return (math.nan, math.nan)
    p = k / n
    den = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z / den * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return (max(0.0, centre - half), min(1.0, centre + half))


def quantile_ci(x, p: float, level: float = 0.95) -> dict:
    """The ``p`` quantile of ``x`` and a distribution-free interval from order statistics.

    With ``K ~ Binomial(n, p)`` the number of samples below the true quantile, the
    interval is ``[x_(l), x_(u)]`` (1-based order statistics) with ``l`` the
    ``(1 - level) / 2`` quantile of ``K`` and ``u`` the ``(1 + level) / 2`` quantile
    plus one; its exact coverage ``P(l <= K < u)`` is returned too.  A bound beyond
    the sample (``l < 1`` or ``u > n``) is ``-inf`` / ``+inf``.  ``x`` may hold ``+inf``
    (diverged samples); the point estimate is the ``inverted_cdf`` sample quantile.
    """
    from scipy.stats import binom

    x = np.sort(np.asarray(x, dtype=float))
    n = x.size
    if n == 0:
        return {"value": math.nan, "ci95": [math.nan, math.nan], "coverage": math.nan, "n": 0}
    value = float(np.quantile(x, p, method="inverted_cdf"))
    a = (1 - level) / 2
    lo = int(binom.ppf(a, n, p))
    hi = int(binom.ppf(1 - a, n, p)) + 1
    cover = float(binom.cdf(hi - 1, n, p) - (binom.cdf(lo - 1, n, p) if lo >= 1 else 0.0))
    lo_v = float(x[lo - 1]) if lo >= 1 else -math.inf
    hi_v = float(x[hi - 1]) if hi <= n else math.inf
    return {"value": value, "ci95": [lo_v, hi_v], "coverage": cover, "n": int(n)}


def status_fractions(statuses) -> dict:
    """``{status: {"k", "fraction", "wilson95"}}`` for each of :data:`STATUSES`."""
    s = list(statuses)
    n = len(s)
    out = {}
    for name in STATUSES:
        k = sum(1 for v in s if v == name)
        out[name] = {"k": k, "fraction": k / n if n else math.nan, "wilson95": list(wilson(k, n))}
    return out
