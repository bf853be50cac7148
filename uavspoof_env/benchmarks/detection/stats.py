"""The offline detector and the statistics of the detection benchmark: functions of arrays alone
(time on axis 0, one column per zone pass), so the tests can check each against a hand case."""

from __future__ import annotations

import math

import numpy as np

CONFIDENCE = 0.95


def per_step_statistic(S: np.ndarray, delta: float) -> np.ndarray:
    """The chi-square statistic of Eq. (10) recovered from the CUSUM states of Eq. (11):
    ``statistic_k = S_k - delta S_{k-1}`` with ``S_0 = 0`` (time on axis 0), so recording ``S_k``
    alone gives both detectors on the same data."""
    S = np.asarray(S, dtype=float)
    out = S.copy()
    out[1:] -= delta * S[:-1]
    return out


def cusum(statistic: np.ndarray, delta: float) -> np.ndarray:
    """``S_k = delta S_{k-1} + statistic_k``, ``S_0 = 0`` (Eq. (11)), along axis 0."""
    statistic = np.asarray(statistic, dtype=float)
    S = np.empty_like(statistic)
    prev = np.zeros(statistic.shape[1:])
    for k in range(len(statistic)):
        prev = delta * prev + statistic[k]
        S[k] = prev
    return S


def detection_delays(alarm: np.ndarray, inside: np.ndarray) -> np.ndarray:
    """Steps from each pass's first step inside the zone to its first alarm inside the zone, at or
    after entry; -1 for a pass never alarmed inside. ``alarm`` and ``inside`` are ``(T, P)``: time
    by pass, every pass inside at least once."""
    alarm, inside = np.asarray(alarm, dtype=bool), np.asarray(inside, dtype=bool)
    if alarm.shape != inside.shape or alarm.ndim != 2:
        raise ValueError(f"alarm and inside: expected two (T, P) arrays of one shape, got {alarm.shape} and {inside.shape}")
    if not inside.any(axis=0).all():
        raise ValueError("inside: every pass (column) must be inside the zone at least once")
    enter = np.argmax(inside, axis=0)
    hit = alarm & inside & (np.arange(len(alarm))[:, None] >= enter)
    return np.where(hit.any(axis=0), np.argmax(hit, axis=0) - enter, -1)


def window_max(score: np.ndarray, inside: np.ndarray, window: int) -> np.ndarray:
    """Per pass, the largest ``score`` at a step inside the zone within ``window`` steps of entry
    (entry included): the pass is detected within the window at threshold ``h`` exactly when this
    exceeds ``h``. ``(T, P)`` arrays as :func:`detection_delays`."""
    score, inside = np.asarray(score, dtype=float), np.asarray(inside, dtype=bool)
    if not inside.any(axis=0).all():
        raise ValueError("inside: every pass (column) must be inside the zone at least once")
    t = np.arange(len(score))[:, None]
    enter = np.argmax(inside, axis=0)
    keep = inside & (t >= enter) & (t < enter + window)
    return np.where(keep, score, -np.inf).max(axis=0)


def roc_curve(negatives: np.ndarray, positives: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The exact ROC of "alarm when score > h" over every distinct score: ``(fpr, tpr, h)`` from
    ``(0, 0)`` at ``h = +inf`` to ``(1, 1)`` at ``h = -inf``, false-alarm rate rising."""
    neg, pos = np.sort(np.ravel(negatives)), np.sort(np.ravel(positives))
    if neg.size == 0 or pos.size == 0:
        raise ValueError("negatives and positives: need at least one score each")
    h = np.unique(np.concatenate([neg, pos]))[::-1]
    fpr = (neg.size - np.searchsorted(neg, h, side="right")) / neg.size
    tpr = (pos.size - np.searchsorted(pos, h, side="right")) / pos.size
    return np.r_[0.0, fpr, 1.0], np.r_[0.0, tpr, 1.0], np.r_[np.inf, h, -np.inf]


def auc(fpr: np.ndarray, tpr: np.ndarray) -> float:
    """Area under the ROC by the trapezoid rule (1 for a perfect detector, 0.5 for chance)."""
    from scipy.integrate import trapezoid

    return float(trapezoid(tpr, fpr))


def rate_matched_threshold(negatives: np.ndarray, rate: float) -> float:
    """The threshold ``h`` at which ``mean(negatives > h)`` is the largest rate not above ``rate``
    (one of the negatives, so that a second detector can be set to the first's false-alarm rate)."""
    neg = np.sort(np.ravel(negatives))
    m = int(math.floor(rate * neg.size + 1e-9))  # exceedances allowed
    return -math.inf if m >= neg.size else float(neg[neg.size - 1 - m])


def cusum_exceedance(h: float, delta: float, terms: int = 40) -> float:
    r"""``P(S > h)`` for the stationary CUSUM ``S = sum_i delta^i X_i`` of i.i.d. ``X_i ~ chi^2_2``
    (exponential, mean 2): a sum of independent exponentials of rates ``lambda_i = 1 / (2
    delta^i)``, so ``P(S > h) = sum_i c_i exp(-lambda_i h)`` with ``c_i = prod_{j != i} 1 / (1 -
    delta^(j - i))``. At the threshold of Eq. (12) the leading term is ``alpha^(1 / (1 - delta)) /
    prod_{j >= 1} (1 - delta^j)``: below ``alpha``, the price of the CUSUM's memory."""
    if h <= 0:
        return 1.0
    total = 0.0
    for i in range(terms):
        c = 1.0
        for j in range(terms):
            if j != i:
                c /= 1.0 - delta ** (j - i)
        total += c * math.exp(-h / (2.0 * delta**i))
    return float(min(1.0, max(0.0, total)))


def wilson(k: int, n: int, level: float = CONFIDENCE) -> tuple[float, float]:
    """Wilson score interval of a proportion ``k / n``."""
    from scipy.stats import binomtest

    if n == 0:
        return (math.nan, math.nan)
    ci = binomtest(int(k), int(n)).proportion_ci(confidence_level=level, method="wilson")
    return float(ci.low), float(ci.high)


def bootstrap_ratio(counts: np.ndarray, steps: np.ndarray, seed: int = 0, level: float = CONFIDENCE) -> tuple[float, float]:
    """Percentile bootstrap interval of ``sum(counts) / sum(steps)`` resampling episodes (pairs),
    which keeps the correlation of the steps within an episode that the Wilson interval ignores."""
    from scipy.stats import bootstrap

    counts, steps = np.asarray(counts, dtype=float), np.asarray(steps, dtype=float)
    if counts.size < 2 or counts.sum() == 0:  # nothing to resample: the Wilson interval
        return wilson(int(counts.sum()), int(steps.sum()), level)

    def ratio(c, s, axis=-1):
        return c.sum(axis=axis) / s.sum(axis=axis)

    res = bootstrap(
        (counts, steps),
        ratio,
        paired=True,
        vectorized=True,
        confidence_level=level,
        method="percentile",
        rng=np.random.default_rng(seed),
    )
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def delay_summary(delays: np.ndarray, dt: float) -> dict:
    """Passes, the share never detected inside the zone, and the median and quartiles (s) of the
    detected passes' delays."""
    delays = np.asarray(delays)
    det = delays[delays >= 0] * dt
    n = int(delays.size)
    q = np.quantile(det, [0.25, 0.5, 0.75]) if det.size else [None] * 3
    return {
        "passes": n,
        "detected": int(det.size),
        "never_detected_share": (n - int(det.size)) / n if n else None,
        "q1_s": _num(q[0]),
        "median_s": _num(q[1]),
        "q3_s": _num(q[2]),
        "max_s": float(det.max()) if det.size else None,
    }


def _num(v) -> float | None:
    return None if v is None else float(v)


def first_stay(inside: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each pass's first stay in the zone, from its entry to the step before it first leaves:
    ``(mask, exit)``, ``mask`` ``(T, P)`` true on the stay's steps and ``exit`` the index of the
    first step outside after it (``T`` for a pass still inside at the end). A stealthy attacker's
    guarantee holds on the first stay: an alarm carried in from outside can reveal a re-entry."""
    inside = np.asarray(inside, dtype=bool)
    if not inside.any(axis=0).all():
        raise ValueError("inside: every pass (column) must be inside the zone at least once")
    t = np.arange(len(inside))[:, None]
    enter = np.argmax(inside, axis=0)
    left = ~inside & (t > enter)
    exit_ = np.where(left.any(axis=0), np.argmax(left, axis=0), len(inside))
    return (t >= enter) & (t < exit_), exit_


def quartiles(values) -> dict:
    """``q1``, ``median``, ``q3`` of the finite values (None for none)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if not v.size:
        return {"q1": None, "median": None, "q3": None}
    q = np.quantile(v, [0.25, 0.5, 0.75])
    return {"q1": float(q[0]), "median": float(q[1]), "q3": float(q[2])}


def paired_difference(treated, reference, seed: int = 0, level: float = CONFIDENCE) -> dict:
    """The paired differences ``treated - reference`` (one pair a seed; pairs with a missing side
    left out): their number, median with a percentile bootstrap interval over the pairs, and mean."""
    from scipy.stats import bootstrap

    a = np.asarray([np.nan if v is None else v for v in treated], dtype=float)
    b = np.asarray([np.nan if v is None else v for v in reference], dtype=float)
    d = (a - b)[np.isfinite(a) & np.isfinite(b)]
    out: dict = {"pairs": int(d.size), "median": None, "median_ci": [None, None], "mean": None}
    if not d.size:
        return out
    out["median"], out["mean"] = float(np.median(d)), float(d.mean())
    if d.size < 2 or np.all(d == d[0]):  # nothing to resample
        out["median_ci"] = [float(d[0]), float(d[0])] if np.all(d == d[0]) else [None, None]
        return out
    res = bootstrap((d,), np.median, confidence_level=level, method="percentile", rng=np.random.default_rng(seed))
    out["median_ci"] = [float(res.confidence_interval.low), float(res.confidence_interval.high)]
    return out
