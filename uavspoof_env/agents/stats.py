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
