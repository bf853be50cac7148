"""Statistics for comparing policies: bootstrap intervals, paired differences, and the
across-seed aggregates that deep-RL evaluation reports (interquartile mean, probability of
improvement).

Per-episode metrics here are skewed counts (zone steps, estimation-error steps) and rates, so
intervals come from the bootstrap rather than Student t. Comparisons are *paired*: every policy
flies the same missions with the same seeds, and the difference is taken mission by mission.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from scipy import stats

CONFIDENCE = 0.95
N_RESAMPLES = 2000


def _finite(values: Sequence[float] | np.ndarray) -> np.ndarray:
    x = np.asarray(values, dtype=float).ravel()
    return x[np.isfinite(x)]


def bootstrap_interval(
    values: Sequence[float] | np.ndarray,
    statistic: Callable[..., float] = np.mean,
    confidence: float = CONFIDENCE,
    seed: int = 0,
    n_resamples: int = N_RESAMPLES,
) -> dict:
    """``{"mean", "low", "high", "n"}``: the statistic of the finite ``values`` and its
    percentile bootstrap interval (``scipy.stats.bootstrap``). ``statistic`` takes an ``axis``
    keyword, as ``np.mean`` and ``np.median`` do (the resamples are evaluated in one call).

    A sample whose values are all equal has a degenerate interval (``low = high``), which the
    percentile method gives without resampling noise; fewer than two values give ``nan`` bounds.
    """
    x = _finite(values)
    if x.size == 0:
        return {"mean": float("nan"), "low": float("nan"), "high": float("nan"), "n": 0}
    centre = float(statistic(x))
    if x.size < 2 or np.all(x == x[0]):
        bound = centre if x.size >= 2 else float("nan")
        return {"mean": centre, "low": bound, "high": bound, "n": int(x.size)}
    res = stats.bootstrap(
        (x,),
        lambda s, axis=-1: statistic(s, axis=axis),
        confidence_level=confidence,
        n_resamples=n_resamples,
        method="percentile",
        rng=np.random.default_rng(seed),
    )
    ci = res.confidence_interval
    return {"mean": centre, "low": float(ci.low), "high": float(ci.high), "n": int(x.size)}


def paired_difference(
    candidate: Sequence[float] | np.ndarray,
    reference: Sequence[float] | np.ndarray,
    confidence: float = CONFIDENCE,
    seed: int = 0,
) -> dict:
    """Mean of ``candidate - reference`` over missions flown by both (pairs with a non-finite
    member are dropped), with its bootstrap interval, and the two-sided sign-flip permutation
    p-value of a zero mean difference (``scipy.stats.permutation_test``)."""
    a, b = np.asarray(candidate, dtype=float).ravel(), np.asarray(reference, dtype=float).ravel()
    if a.shape != b.shape:
        raise ValueError(
            f"paired_difference: candidate and reference must have one value per mission, got {a.shape} and {b.shape}"
        )
    keep = np.isfinite(a) & np.isfinite(b)
    d = a[keep] - b[keep]
    out = bootstrap_interval(d, confidence=confidence, seed=seed)
    if d.size >= 2 and np.any(d != 0):
        perm = stats.permutation_test(
            (d,),
            lambda s, axis=-1: np.mean(s, axis=axis),
            permutation_type="samples",
            n_resamples=N_RESAMPLES,
            alternative="two-sided",
            rng=np.random.default_rng(seed),
        )
        out["p_value"] = float(perm.pvalue)
    else:
        out["p_value"] = 1.0 if d.size else float("nan")
    return out


def discordance_from_variance(indicator: Sequence[float] | np.ndarray) -> float:
    """The discordant fraction ``psi`` a paired comparison with a policy of the same success rate
    would have if its outcomes were independent of these, from the per-mission 0/1 ``indicator``
    (``bilevel``'s headline successes on a suite): ``psi = 2 s^2``, ``s^2`` the indicator's sample
    variance (``ddof = 1``, so ``2 p (1 - p) n / (n - 1)`` for a rate ``p`` over ``n`` missions):
    ``Var(X - Y) = Var(X) + Var(Y)`` with ``Cov(X, Y) = 0`` (the assumption stated at
    :func:`minimal_detectable_difference`)."""
    x = _finite(indicator)
    if x.size < 2:
        raise ValueError(f"indicator: needs two or more finite values, got {x.size}")
    if np.any((x != 0) & (x != 1)):
        raise ValueError("indicator: must hold 0/1 values (a success indicator per mission)")
    return float(2.0 * np.var(x, ddof=1))


def paired_binary_power(n: int, delta: float, discordance: float, alpha: float = 0.05) -> float:
    """Power of the two-sided paired test of a zero mean difference of 0/1 outcomes (McNemar's test;
    the sign-flip permutation test of :func:`paired_difference` is its exact conditional form) over
    ``n`` pairs, at level ``alpha``, when the true mean difference is ``delta = p10 - p01`` and the
    discordant fraction is ``discordance = psi = p10 + p01`` (``p10``: the candidate passes and the
    reference fails). Per pair ``d in {-1, 0, 1}`` has mean ``delta`` and variance ``psi - delta^2``;
    under the null its variance is ``psi``, so with the normal approximation (Connor 1987, the
    equation of :func:`minimal_detectable_difference`)::

        power = Phi((sqrt(n) |delta| - z_{1-alpha/2} sqrt(psi)) / sqrt(psi - delta^2))
              + Phi((-sqrt(n) |delta| - z_{1-alpha/2} sqrt(psi)) / sqrt(psi - delta^2))
    """
    if not 0 < discordance <= 1 or not abs(delta) <= discordance:
        raise ValueError(
            f"need 0 < discordance <= 1 and |delta| <= discordance, got delta={delta!r}, discordance={discordance!r}"
        )
    z = stats.norm.ppf(1 - alpha / 2)
    spread = np.sqrt(max(discordance - delta**2, 1e-300))
    shift = np.sqrt(n) * abs(delta)
    return float(
        stats.norm.cdf((shift - z * np.sqrt(discordance)) / spread) + stats.norm.cdf((-shift - z * np.sqrt(discordance)) / spread)
    )


def minimal_detectable_difference(n: int, discordance: float, alpha: float = 0.05, power: float = 0.8) -> float:
    """The smallest paired difference of a 0/1 outcome (candidate minus reference, mission by
    mission) that ``n`` missions detect with probability ``power`` in a two-sided test at level
    ``alpha``, given the discordant fraction ``psi = discordance`` (the share of missions where the
    two disagree). Connor's sample size for McNemar's test (R. J. Connor, "Sample size for testing
    differences in proportions for the paired-sample design", Biometrics 43(1), 207-211, 1987),
    ``n = (z_{1-alpha/2} sqrt(psi) + z_{1-beta} sqrt(psi - delta^2))^2 / delta^2``, solved for
    ``delta`` (``1 - beta = power``; the root of the quadratic it squares to)::

        delta* = sqrt(psi) (z_a sqrt(n) + z_b sqrt(n + z_b^2 - z_a^2)) / (n + z_b^2),
        z_a = z_{1-alpha/2}, z_b = z_{1-beta}

    which for large ``n`` is ``(z_a + z_b) sqrt(psi / n)`` (2.80 ``sqrt(psi / n)`` at 80 % power
    and ``alpha = 0.05``). It ignores the far tail of the two-sided test (at ``delta*`` it adds
    well under 0.001 of power) and uses the normal approximation, good once the expected number of
    discordant pairs ``n psi`` is a few tens; ``tests/test_suites.py`` checks ``delta*`` against a
    seeded simulation of the paired test.

    **The assumption about the discordant pairs.** ``psi`` is not known before a candidate flies;
    :func:`discordance_from_variance` takes it from the reference's own variance, ``psi = 2 p (1 -
    p)`` for its success rate ``p``: the candidate succeeds at about the reference's rate and
    independently of it, mission by mission. A candidate positively correlated with the reference
    (a residual over ``bilevel``, which flies ``bilevel``'s flight wherever it does not correct)
    disagrees on fewer missions, ``psi < 2 p (1 - p)``, and has a smaller ``delta*``: for such a
    candidate the figure is conservative. It does not hold for a candidate that fails where the
    reference succeeds and the other way round (negative correlation).

    ``nan`` where ``delta* > psi``: a difference cannot exceed the discordant fraction, so none
    that ``n`` missions detect at that power exists."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n: must be a whole number >= 1, got {n!r}")
    if not 0 < discordance <= 1:
        raise ValueError(f"discordance: must lie in (0, 1], got {discordance!r}")
    if not 0 < alpha < 1 or not 0 < power < 1:
        raise ValueError(f"alpha and power: must lie in (0, 1), got {alpha!r} and {power!r}")
    za, zb = stats.norm.ppf(1 - alpha / 2), stats.norm.ppf(power)
    root = n + zb**2 - za**2
    if root < 0:
        raise ValueError(f"n: {n} missions are too few for the normal approximation at alpha={alpha:g}")
    delta = float(np.sqrt(discordance) * (za * np.sqrt(n) + zb * np.sqrt(root)) / (n + zb**2))
    return delta if delta <= discordance else float("nan")  # above psi: no difference so large exists


def exact_paired_binary_power(n: int, delta: float, discordance: float, alpha: float = 0.05) -> float:
    """Power of the exact form of :func:`paired_binary_power`'s test: given the ``m`` discordant
    pairs of ``n`` (``m ~ Binomial(n, psi)``), the count ``n10`` of those where the candidate passes
    is ``Binomial(m, q)``, ``q = (psi + delta) / (2 psi)``, and the two-sided binomial test of ``q =
    1/2`` (McNemar's exact test, p-value ``min(1, 2 F(min(n10, m - n10)))``, ``F`` the
    ``Binomial(m, 1/2)`` CDF) rejects where ``min(n10, m - n10) <= c_m``, ``c_m`` the largest ``c``
    with ``F(c) < alpha / 2``. So::

        power = sum_m Binomial(m; n, psi) [P(n10 <= c_m) + P(n10 >= m - c_m)]

    For 0/+-1 differences this is the sign-flip permutation test of :func:`paired_difference` with
    every sign flip enumerated (a flip of a 0 changes nothing; the flips of the ``m`` nonzero ones
    are the ``Binomial(m, 1/2)`` null); that test draws 2,000 of them, which moves its p-value
    by Monte Carlo error only."""
    if not 0 < discordance <= 1 or not abs(delta) <= discordance:
        raise ValueError(
            f"need 0 < discordance <= 1 and |delta| <= discordance, got delta={delta!r}, discordance={discordance!r}"
        )
    m = np.arange(n + 1)
    c = stats.binom.ppf(alpha / 2, m, 0.5) - 1  # the largest c with F(c) < alpha / 2 (-1: none)
    c = np.where(stats.binom.cdf(c + 1, m, 0.5) < alpha / 2, c + 1, c)  # ppf's rounding at an exact alpha / 2
    q = (discordance + delta) / (2 * discordance)
    reject = np.where(c >= 0, stats.binom.cdf(c, m, q) + stats.binom.sf(m - c - 1, m, q), 0.0)
    return float(np.sum(stats.binom.pmf(m, n, discordance) * reject))


def exact_minimal_detectable_difference(n: int, discordance: float, alpha: float = 0.05, power: float = 0.8) -> float:
    """The ``delta`` at which :func:`exact_paired_binary_power` reaches ``power`` (bisection,
    ``scipy.optimize.brentq``, on ``0 < delta <= psi``): :func:`minimal_detectable_difference` for
    the exact test, a little larger, since a discrete test rejects at a level at most ``alpha``;
    ``nan`` if even ``delta = psi`` falls short."""
    from scipy.optimize import brentq

    def gap(d: float) -> float:
        return exact_paired_binary_power(n, d, discordance, alpha) - power

    if gap(discordance) < 0:
        return float("nan")
    return float(brentq(gap, 1e-9, discordance, xtol=1e-6))


def iqm(scores: Sequence[float] | np.ndarray) -> float:
    """Interquartile mean: the mean of the middle 50 % of the scores (``trim_mean(x, 0.25)``),
    robust to a bad or a lucky training seed."""
    x = _finite(scores)
    return float(stats.trim_mean(x, 0.25)) if x.size else float("nan")


def probability_of_improvement(x: Sequence[float] | np.ndarray, y: Sequence[float] | np.ndarray) -> float:
    """``P(X > Y) + P(X = Y) / 2`` for one score ``X`` of algorithm x and ``Y`` of algorithm y
    drawn at random (training seeds), the Mann-Whitney ``U / (n m)``; higher scores better."""
    a, b = _finite(x), _finite(y)
    if a.size == 0 or b.size == 0:
        return float("nan")
    greater = (a[:, None] > b[None, :]).sum()
    ties = (a[:, None] == b[None, :]).sum()
    return float((greater + 0.5 * ties) / (a.size * b.size))
