r"""Escape time ``k^esc`` (Definition 1; Algorithm 1 of Yoon et al. 2019, reconstructed).

.. math::

    k^{esc} = \arg\min_{k \ge k^a} k - k^a \quad \text{s.t.}\quad
    \zeta^\top P_k^{-1} \zeta < \chi^2_{df}(\alpha)

From ``P_{k^a}`` (the covariance at detection) the covariance is propagated with ``K^G = 0``
(Eq. (7), the K_k law (below Eq. (7))) and the first step count that fails the tolerance test is returned.
``zeta`` is not given in the paper: the default tests a position tolerance ``zeta = [10, 10]`` m on
the position block of ``P`` with ``df = 2`` (docs/decisions.md#escape-time); ``test="full"`` uses all of ``P``
with a 4-vector ``zeta`` and ``df = 4``.

:func:`escape_time` is the definition, for any system, by propagating ``P``. The simulation uses
:func:`axis_escape_time` (compiled into the step kernel): for the double integrator the
GPS-denied recursion sums in closed form (:func:`axis_denied_covariance`), so each candidate step
count costs a few flops and no covariance is propagated.
"""

from __future__ import annotations

import numpy as np
from numba.extending import register_jitable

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


@register_jitable
def axis_denied_covariance(a0, b0, c0, j, dt: float, q_r, q_c):
    """Per-axis entries of ``P_{k^a + j}`` after ``j`` GPS-denied steps, in closed form.

    With ``K^G = 0`` the per-axis recursion of Eq. (7) (:mod:`uavspoof_env.core.estimator`)
    is linear: ``c^+ = c + q_c``, ``b^+ = b + dt c``, ``a^+ = a + 2 dt b + dt^2 c + q_r`` with
    ``q_c = (1-kappa)^2 q_v + kappa^2 sigma_I``. Summing it:

    .. math::

        c_j &= c_0 + j q_c \\
        b_j &= b_0 + dt\\,j\\,c_0 + dt\\,q_c\\,j(j-1)/2 \\
        a_j &= a_0 + j(2 dt\\,b_0 + q_r) + dt^2 j^2 c_0 + dt^2 q_c\\,j(j-1)(2j-1)/6
    """
    c = c0 + j * q_c
    b = b0 + dt * (j * c0 + q_c * (j * (j - 1.0)) / 2.0)
    a = a0 + (2.0 * dt * b0 + q_r) * j + (dt * dt * c0) * (j * j) + (dt * dt * q_c) * ((j * (j - 1.0) * (2.0 * j - 1.0)) / 6.0)
    return a, b, c


@register_jitable
def tolerance_statistic_axes(a, b, c, zeta, full: bool):
    """``zeta' P^-1 zeta`` summed over the two axes, ``a, b, c`` each ``(2,)`` (x, y): the position
    test ``sum zeta_r^2 / a``, or the full test on each axis's 2x2 block ``[[a, b], [b, c]]``."""
    total = 0.0
    for ax in range(2):
        z_r = zeta[ax]
        if full:
            z_v = zeta[2 + ax]
            total += (c[ax] * z_r * z_r - 2.0 * b[ax] * z_r * z_v + a[ax] * z_v * z_v) / (a[ax] * c[ax] - b[ax] * b[ax])
        else:
            total += z_r * z_r / a[ax]
    return total


@register_jitable
def axis_escape_time(a0, b0, c0, zeta, threshold: float, full: bool, dt: float, q_r, q_c, max_steps: int = 100_000) -> int:
    """Escape time in steps from the per-axis covariance entries at detection (``a0, b0, c0``,
    ``q_r``, ``q_c`` each ``(2,)`` for the x and y axes): the first ``j`` at which
    ``zeta' P_{k^a + j}^-1 zeta < chi^2_df(alpha)`` (``threshold``), with ``P`` from
    :func:`axis_denied_covariance`; ``max_steps`` when the test never fails. The same test as
    :func:`escape_time` (``full``: the 4-state test)."""
    a, b, c = np.empty(2), np.empty(2), np.empty(2)
    for j in range(max_steps + 1):
        for ax in range(2):
            a[ax], b[ax], c[ax] = axis_denied_covariance(a0[ax], b0[ax], c0[ax], float(j), dt, q_r[ax], q_c[ax])
        if tolerance_statistic_axes(a, b, c, zeta, full) < threshold:
            return j
    return max_steps
