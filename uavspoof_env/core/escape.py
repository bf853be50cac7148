r"""Escape time ``k^esc`` (Definition 1; Algorithm 1 of Yoon et al. 2019, reconstructed).

.. math::

    k^{esc} = \arg\min_{k \ge k^a} k - k^a \quad \text{s.t.}\quad
    \zeta^\top P_k^{-1} \zeta < \chi^2_{df}(\alpha)

From ``P_{k^a}`` (the covariance at detection) the covariance is propagated with ``K^G = 0``
(``eq P_update``, ``eq:K_law``) and the first step count that fails the tolerance test is returned.
``zeta`` is not given in the paper: the default tests a position tolerance ``zeta = [10, 10]`` m on
the position block of ``P`` with ``df = 2`` (SPEC decision 4); ``test="full"`` uses all of ``P``
with a 4-vector ``zeta`` and ``df = 4``.

:func:`escape_time` is the definition, for any system, by propagating ``P``. The simulation uses
:func:`axis_escape_time`: for the double integrator the GPS-denied recursion sums in closed form
(:func:`axis_denied_covariance`), so a batch of detections is answered in a few array operations.
"""

from __future__ import annotations

import functools

import numpy as np

from uavspoof_env.core.detector import chi2_value
from uavspoof_env.core.estimator import gain, update_covariance
from uavspoof_env.core.linalg import quad_inv

ESCAPE_TESTS = ("position", "full")


def tolerance_statistic(P: np.ndarray, zeta: np.ndarray, test: str = "position") -> np.ndarray:
    """``zeta' P^-1 zeta`` on the block of ``P`` that ``test`` selects."""
    return quad_inv(np.asarray(zeta, dtype=float), P[..., :2, :2] if test == "position" else P)


def escape_time(
    P_a: np.ndarray,
    zeta: np.ndarray,
    alpha: float,
    A: np.ndarray,
    C: np.ndarray,
    D: np.ndarray,
    Sigma_w: np.ndarray,
    Sigma_y: np.ndarray,
    test: str = "position",
    max_steps: int = 100_000,
) -> np.ndarray:
    """Escape time in steps for each covariance in the batch ``P_a`` (shape ``(..., 4, 4)``).

    Returns an integer array of the batch shape; ``max_steps`` where the test never fails within
    ``max_steps`` (a covariance that does not grow, e.g. with ``Sigma_w = 0``).
    """
    if test not in ESCAPE_TESTS:
        raise ValueError(f"escape test must be one of {ESCAPE_TESTS}, got {test!r}")
    zeta = np.asarray(zeta, dtype=float)
    df = 2 if test == "position" else 4
    threshold = chi2_value(alpha, df)
    P = np.array(P_a, dtype=float, copy=True)
    batch = P.shape[:-2]
    k_esc = np.full(batch, -1, dtype=np.int64)
    denied = np.zeros(batch, dtype=bool)
    for k in range(max_steps + 1):
        done = (k_esc < 0) & (tolerance_statistic(P, zeta, test) < threshold)
        k_esc[done] = k
        if np.all(k_esc >= 0):
            return k_esc
        K = gain(P, denied, A, C, D, Sigma_w, Sigma_y)
        P = update_covariance(P, K, A, C, D, Sigma_w, Sigma_y)
    k_esc[k_esc < 0] = max_steps
    return k_esc


def axis_denied_covariance(a0, b0, c0, j, dt: float, q_r, q_c):
    """Per-axis entries of ``P_{k^a + j}`` after ``j`` GPS-denied steps, in closed form.

    With ``K^G = 0`` the per-axis recursion of ``eq P_update`` (:mod:`uavspoof_env.core.estimator`)
    is linear: ``c^+ = c + q_c``, ``b^+ = b + dt c``, ``a^+ = a + 2 dt b + dt^2 c + q_r`` with
    ``q_c = (1-kappa)^2 q_v + kappa^2 sigma_I``. Summing it:

    .. math::

        c_j &= c_0 + j q_c \\
        b_j &= b_0 + dt\\,j\\,c_0 + dt\\,q_c\\,j(j-1)/2 \\
        a_j &= a_0 + j(2 dt\\,b_0 + q_r) + dt^2 j^2 c_0 + dt^2 q_c\\,j(j-1)(2j-1)/6
    """
    c = c0 + j * q_c
    b = b0 + dt * (j * c0 + q_c * (j * (j - 1.0)) / 2.0)
    a = a0 + j * (2.0 * dt * b0 + q_r) + dt * dt * (j * j * c0 + q_c * _cubic(j))
    return a, b, c


def _cubic(j):
    """``sum_{t<j} t^2 = j(j-1)(2j-1)/6``."""
    return (j * (j - 1.0) * (2.0 * j - 1.0)) / 6.0


def axis_escape_time(
    a0, b0, c0, zeta, alpha: float, dt: float, q_r, q_c, test: str = "position", max_steps: int = 100_000
) -> np.ndarray:
    """Escape times (steps) from per-axis covariance entries at detection, each ``(n_ax, n)``
    (``n_ax`` 1 or 2; ``q_r``, ``q_c`` shaped ``(n_ax, 1)``), vectorised over the ``n`` detections.
    The same test as :func:`escape_time` on the covariance of :func:`axis_denied_covariance`."""
    if test not in ESCAPE_TESTS:
        raise ValueError(f"escape test must be one of {ESCAPE_TESTS}, got {test!r}")
    zeta = np.asarray(zeta, dtype=float)
    threshold = chi2_value(alpha, 2 if test == "position" else 4)
    a0, b0, c0 = (np.asarray(x, dtype=float)[..., None] for x in (a0, b0, c0))  # (n_ax, n, 1)
    q_r, q_c = (np.asarray(x, dtype=float)[..., None] for x in (q_r, q_c))
    zr2 = (zeta[:2] ** 2)[:, None, None]
    n = a0.shape[1]
    out = np.full(n, max_steps, dtype=np.int64)
    todo = np.arange(n)
    start, chunk = 0, 256
    while todo.size and start <= max_steps:
        stop = min(start + chunk, max_steps + 1)
        if test == "position":  # only a_j is needed: a0 + j (2 dt b0 + q_r) + dt^2 (j^2 c0 + q_c sum_{t<j} t^2)
            j, j2, j3 = _powers(start, stop)
            a = a0 + (2.0 * dt * b0 + q_r) * j + (dt * dt * c0) * j2 + (dt * dt * q_c) * j3
            stat = zr2 / a
        else:  # [zeta_r, zeta_v]' [[a, b], [b, c]]^-1 [zeta_r, zeta_v] per axis
            zr, zv = zeta[:2, None, None], zeta[2:, None, None]
            a, b, c = axis_denied_covariance(a0, b0, c0, np.arange(start, stop, dtype=float), dt, q_r, q_c)
            stat = (c * zr * zr - 2.0 * b * zr * zv + a * zv * zv) / (a * c - b * b)
        ok = stat[0] + stat[1] < threshold  # sum over the two axes (zeta broadcasts a shared entry)
        found = ok.any(axis=1)
        out[todo[found]] = start + ok[found].argmax(axis=1)
        keep = ~found
        todo, a0, b0, c0 = todo[keep], a0[:, keep], b0[:, keep], c0[:, keep]
        start, chunk = stop, 2 * chunk
    return out


@functools.lru_cache(maxsize=32)
def _powers(start: int, stop: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``j``, ``j^2`` and ``sum_{t<j} t^2`` for ``j`` in ``[start, stop)``."""
    j = np.arange(start, stop, dtype=float)
    return j, j * j, _cubic(j)
