r"""Locating a spoofer from received signal strength (the paper's remark: Friis' equation, at
least three measurements), pooled across the UAVs that hear it.

A UAV at distance ``d`` from the transmitter receives, in dB, the log-distance path loss

    P = P_0 - 10 n log10(d / d_0) + v,    v ~ N(0, sigma_sh^2)  (shadowing),

with ``P_0`` the power at ``d_0 = 1`` m and ``n`` the path-loss exponent (2 in free space, as
Friis' equation). Inverted, one reading gives a range ``d_hat = 10^((P_0 - P) / (10 n))``, which is
log-normal about ``d``: ``ln d_hat = ln d - v ln(10) / (10 n)``, so ``d_hat^2`` has the mean
``d^2 exp(2 s^2)`` with ``s = sigma_sh ln(10) / (10 n)``, corrected below.

A range from a known point ``p`` is linear in ``theta = (x, y, x^2 + y^2)``:
``||p - x||^2 = d^2``  <=>  ``-2 p' x + (x^2 + y^2) = d^2 - ||p||^2``. With the unbiased
``d2_i = d_hat_i^2 exp(-2 s^2)`` (``E d2_i = d_i^2``, ``Var d2_i = d_i^4 (exp(4 s^2) - 1)``), the
readings of every UAV at every step add to running sums,

    F = sum_i a_i a_i',   g = sum_i a_i b_i,   M = sum_i V_i a_i a_i',
    a_i = (-2 p_x, -2 p_y, 1),   b_i = d2_i - ||p_i||^2,   V_i = d2_i^2 (1 - exp(-4 s^2))

(``V_i`` an unbiased estimate of ``Var d2_i``), and the least-squares ``theta_hat = F^-1 g`` is
unbiased, with the covariance ``F^-1 M F^-1`` (the sandwich form, for readings whose variance
grows with the range; its first 2 x 2 block is the location's). Weighting by the readings
themselves would bias it towards the near ones. Three readings from points not on a line
determine it; noise-free readings give the location exactly.

======  ===============  =====
symbol  code             unit
======  ===============  =====
P       ``power``        dB
P_0     ``p0``           dB
n       ``exponent``     -
sigma   ``shadowing``    dB
F, g    ``F``, ``g``     -
======  ===============  =====
"""

from __future__ import annotations

import numpy as np

LN10 = float(np.log(10.0))


def received_power(d: np.ndarray, p0: float, exponent: float, shadowing: np.ndarray | float = 0.0) -> np.ndarray:
    """``P = P_0 - 10 n log10(d) + v`` (dB) at distances ``d`` (m, floored at 1 m); ``shadowing`` the
    noise ``v`` already drawn (dB)."""
    return p0 - 10.0 * exponent * np.log10(np.maximum(d, 1.0)) + shadowing


def log_sd(shadowing_db: float, exponent: float) -> float:
    """``s = sigma_sh ln(10) / (10 n)``: the standard deviation of ``ln d_hat``."""
    return shadowing_db * LN10 / (10.0 * exponent)


def range_squared(power: np.ndarray, p0: float, exponent: float, shadowing_db: float) -> np.ndarray:
    """An unbiased ``d^2`` from readings ``power``: ``d_hat^2 exp(-2 s^2)``."""
    d_hat = 10.0 ** ((p0 - power) / (10.0 * exponent))
    return d_hat**2 * np.exp(-2.0 * log_sd(shadowing_db, exponent) ** 2)


def sums(points: np.ndarray, d2: np.ndarray, shadowing_db: float, exponent: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(F (..., 3, 3), g (..., 3), M (..., 3, 3))`` of readings ``d2 (..., m)`` taken at
    ``points (..., m, 2)`` (module docstring), summed over the reading axis; readings with ``d2``
    NaN are left out."""
    use = np.isfinite(d2)
    a = np.concatenate([-2.0 * points, np.ones((*points.shape[:-1], 1))], axis=-1)  # (..., m, 3)
    a = np.where(use[..., None], a, 0.0)
    d2 = np.where(use, d2, 0.0)
    b = d2 - np.sum(np.where(use[..., None], points, 0.0) ** 2, axis=-1)
    v = d2**2 * -np.expm1(-4.0 * log_sd(shadowing_db, exponent) ** 2)
    F = np.einsum("...mi,...mj->...ij", a, a)
    g = np.einsum("...mi,...m->...i", a, b)
    M = np.einsum("...m,...mi,...mj->...ij", v, a, a)
    return F, g, M


def estimate(F: np.ndarray, g: np.ndarray, M: np.ndarray, cond_max: float = 1e12) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(x_hat (..., 2), Sigma (..., 2, 2), ok (...))`` from the sums; ``ok`` is False (and the
    estimate NaN) where ``F`` is singular or too ill-conditioned (fewer than three readings from
    points off one line)."""
    F = np.asarray(F, dtype=float)
    out_x = np.full((*F.shape[:-2], 2), np.nan)
    out_S = np.full((*F.shape[:-2], 2, 2), np.nan)
    ok = np.zeros(F.shape[:-2], dtype=bool)
    for idx in np.ndindex(*F.shape[:-2]):
        Fi = F[idx]
        diag = np.diag(Fi)
        if not np.all(np.isfinite(Fi)) or np.any(diag <= 0.0):
            continue
        scale = 1.0 / np.sqrt(diag)  # the columns' scales differ (metres against 1): compare them alike
        if np.linalg.cond(Fi * scale[:, None] * scale[None, :]) > cond_max:
            continue
        inv = np.linalg.inv(Fi)
        theta = inv @ g[idx]
        out_x[idx], out_S[idx], ok[idx] = theta[:2], (inv @ M[idx] @ inv)[:2, :2], True
    return out_x, out_S, ok


def widened_radius(r_effect: np.ndarray, Sigma: np.ndarray, k: float = 2.0) -> np.ndarray:
    """``r_effect + k sqrt(lambda_max(Sigma))``: the zone a UAV must treat as the spoofer's when it
    knows the centre only to within the covariance ``Sigma (..., 2, 2)``."""
    lam = np.linalg.eigvalsh(0.5 * (Sigma + np.swapaxes(Sigma, -1, -2)))[..., -1]
    return r_effect + k * np.sqrt(np.maximum(lam, 0.0))
