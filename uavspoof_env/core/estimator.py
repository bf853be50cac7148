r"""Resilient state estimator: gain the K_k law (below Eq. (7)), estimate Eq. (6), covariance Eq. (7).

.. math::

    \hat x_k &= A\hat x_{k-1} + Bu_{k-1} + K_k^G\,(y_k^G - C^G(A\hat x_{k-1}+Bu_{k-1}))
               + K_k^I\,(y_k^I - C^I(A\hat x_{k-1}+Bu_{k-1}-\hat x_{k-1})) \\
    P_k &= (A - K_kCA + K_kDC)P_{k-1}(A - K_kCA + K_kDC)^\top
           + (I-K_kC)\Sigma_w(I-K_kC)^\top + K_k\Sigma_yK_k^\top \\
    K_k &= (AP_{k-1}(CA-DC)^\top + \Sigma_wC^\top)
           \left((CA-DC)P_{k-1}(CA-DC)^\top + C\Sigma_wC^\top + \Sigma_y\right)^{-1}

Eq. (7) is the exact error covariance for *any* gain (a Joseph form), so it stays symmetric
positive definite for GPS-denied steps too; we symmetrise after each update against round-off.

GPS-denied mode (``K^G = 0``, after an alarm) is the same formula restricted to the IMU rows:
zeroing the GPS rows of ``C`` and ``CA - DC`` makes the innovation covariance block-diagonal, so
the GPS columns of ``K`` vanish and the IMU columns are the optimal ``K^I`` given ``K^G = 0``.

=========  ============  ============  =====================================
symbol     code          shape         meaning
=========  ============  ============  =====================================
\hat x_k   ``x_hat``     (..., 4)      estimate
P_k        ``P``         (..., 4, 4)   error covariance of ``x_k - x_hat_k``
K_k        ``K``         (..., 4, 4)   ``[K^G, K^I]``
\Sigma_w   ``Sigma_w``   4x4           process noise
\Sigma_y   ``Sigma_y``   4x4           blockdiag(Sigma_G, Sigma_I)
=========  ============  ============  =====================================

**Per-axis closed form (what the simulation runs).** For the paper's double integrator (``C = I``,
``M = CA - DC = [[I, dt I], [0, 0]]``) with diagonal ``Sigma_w``, ``Sigma_y`` and ``P0``, the x and
y axes never couple: ``P`` stays ``blockdiag`` over the axes with one symmetric 2x2 block
``[[a, b], [b, c]]`` (position variance, position-velocity covariance, velocity variance) per axis.
Writing ``alpha = a + 2 dt b + dt^2 c`` and ``beta = b + dt c`` (the entries of ``A P A'``), the
innovation covariance is diagonal and the K_k law (below Eq. (7)) reduces to

.. math::

    k_r = \frac{\gamma(\alpha + q_r)}{\gamma(\alpha + q_r) + \sigma_G}, \quad
    k_v = \frac{\gamma\beta}{\gamma(\alpha + q_r) + \sigma_G}, \quad
    \kappa = \frac{q_v}{q_v + \sigma_I}

(``K^G = [k_r, k_v]'`` and ``K^I = [0, \kappa]'`` per axis, ``gamma = 1`` where GPS is fused, 0 where
denied; ``q_r, q_v`` the diagonal of ``Sigma_w``) and Eq. (7) to

.. math::

    a^+ &= (1-k_r)^2(\alpha + q_r) + k_r^2\sigma_G \\
    b^+ &= (1-k_r)(\beta - k_v(\alpha + q_r)) + k_r k_v \sigma_G \\
    c^+ &= c - 2k_v\beta + k_v^2(\alpha + q_r + \sigma_G) + (1-\kappa)^2 q_v + \kappa^2\sigma_I

(expand ``F = A - KM``, ``G = I - K``; still the Joseph form, valid for any gain). The estimate is
``r^+ = r^- + k_r (y^G - r^-)``, ``v^+ = v^- + k_v (y^G - r^-) + kappa (y^I - dt u)``. These
``axis_*`` functions work on scalars (the compiled step, :mod:`uavspoof_env.sim.kernel`) or elementwise
on arrays; the 4x4 matrix functions below are the general form they are tested against and what
the offline tools use.
"""

from __future__ import annotations

import numpy as np
from numba.extending import register_jitable

from uavspoof_env.core.linalg import cmul, inv_spd, lcmul, sandwich


@register_jitable
def axis_prior(a, b, c, dt: float):
    """``alpha, beta``: the position variance and position-velocity covariance of ``A P A'``."""
    beta = b + dt * c
    return a + dt * (b + beta), beta


@register_jitable
def axis_gain(alpha, beta, gamma, q_r, sigma_G):
    """GPS column ``(k_r, k_v)`` of ``K_k`` (the K_k law (below Eq. (7))) per axis; ``gamma`` 1 (fused) or 0 (denied)."""
    m = gamma * (alpha + q_r)
    inv = 1.0 / (m + sigma_G)
    return m * inv, gamma * beta * inv


@register_jitable
def axis_imu_gain(q_v, sigma_I):
    """``kappa``, the IMU entry of ``K_k``: constant, since the IMU rows of ``M`` vanish (docs/decisions.md#gain-and-d)."""
    return q_v / (q_v + sigma_I)


@register_jitable
def axis_velocity_noise(kappa, q_v, sigma_I):
    """``q_c = (1-kappa)^2 q_v + kappa^2 sigma_I``: what the IMU-propagated velocity adds to its own
    variance each step, the GPS-independent part of ``c^+`` in Eq. (7) (and all of it while GPS is denied)."""
    return (1.0 - kappa) ** 2 * q_v + kappa**2 * sigma_I


@register_jitable
def axis_update_covariance(alpha, beta, c, k_r, k_v, kappa, q_r, q_v, sigma_G, sigma_I):
    """``(a, b, c)`` of ``P_k`` per axis (Eq. (7), Joseph form, any gain)."""
    m = alpha + q_r
    e = 1.0 - k_r
    kg = k_r * sigma_G
    a_new = e * e * m + k_r * kg
    b_new = e * (beta - k_v * m) + k_v * kg
    c_new = c + k_v * (k_v * (m + sigma_G) - 2.0 * beta) + axis_velocity_noise(kappa, q_v, sigma_I)
    return a_new, b_new, c_new


@register_jitable
def axis_predict(r_hat, v_hat, u, dt: float):
    """Prior ``A x_hat_{k-1} + B u_{k-1}`` per axis: ``(r^-, v^-)``."""
    return r_hat + dt * v_hat, v_hat + dt * u


@register_jitable
def axis_update_estimate(r_prior, v_prior, innov_G, innov_I, k_r, k_v, kappa):
    """``x_hat_k`` of Eq. (6) per axis from the prior and the innovations
    ``y^G - r^-`` (the attack estimate ``d_hat``) and ``y^I - dt u``."""
    return r_prior + k_r * innov_G, v_prior + k_v * innov_G + kappa * innov_I


@register_jitable
def covariance_from_axes(abc):
    """The 4x4 ``P`` (state order ``[r^x, r^y, v^x, v^y]``) of each row of per-axis entries
    ``abc = [a_x, a_y, b_x, b_y, c_x, c_y]``, shape ``(n, 6)`` -> ``(n, 4, 4)``: ``blockdiag`` over
    the axes of ``[[a, b], [b, c]]`` (position ax, velocity ax + 2; the axes never couple).
    :func:`uavspoof_env.sim.kernel.covariance_matrices` is the compiled call."""
    P = np.zeros((abc.shape[0], 4, 4))
    for j in range(abc.shape[0]):
        for ax in range(2):
            P[j, ax, ax] = abc[j, ax]
            P[j, ax + 2, ax + 2] = abc[j, 4 + ax]
            P[j, ax, ax + 2] = P[j, ax + 2, ax] = abc[j, 2 + ax]
    return P


def measurement_mask(gps_used: np.ndarray) -> np.ndarray:
    """Row weights ``(..., 4)`` of the stacked measurement: GPS rows 1 where GPS is fused."""
    gps = np.asarray(gps_used, dtype=float)[..., None]
    return np.concatenate([np.broadcast_to(gps, gps.shape[:-1] + (2,)), np.ones(gps.shape[:-1] + (2,))], -1)


def gain(
    P: np.ndarray,
    gps_used: np.ndarray,
    A: np.ndarray,
    C: np.ndarray,
    D: np.ndarray,
    Sigma_w: np.ndarray,
    Sigma_y: np.ndarray,
) -> np.ndarray:
    """Optimal gain ``K_k`` of the K_k law (below Eq. (7)) (minimiser of ``tr(P_k)``); ``K^G = 0`` where GPS is denied."""
    M = C @ A - D @ C
    w = measurement_mask(gps_used)  # W = diag(w): M_W = W M, C_W = W C
    ww = w[..., :, None] * w[..., None, :]
    S = (sandwich(M, P) + C @ Sigma_w @ C.T) * ww + Sigma_y  # M_W P M_W' + C_W Sw C_W' + Sigma_y
    N = (cmul(lcmul(A, P), M.T) + Sigma_w @ C.T) * w[..., None, :]  # A P M_W' + Sw C_W'
    return N @ inv_spd(S)  # K = N S^-1


def predict(x_hat: np.ndarray, u: np.ndarray, A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Prior ``A x_hat_{k-1} + B u_{k-1}``."""
    return cmul(x_hat, A.T) + cmul(u, B.T)


def update_estimate(
    x_hat_prev: np.ndarray,
    u_prev: np.ndarray,
    y_G: np.ndarray,
    y_I: np.ndarray,
    K: np.ndarray,
    A: np.ndarray,
    B: np.ndarray,
    C_G: np.ndarray,
    C_I: np.ndarray,
) -> np.ndarray:
    """Estimate ``x_hat_k`` of Eq. (6)."""
    x_prior = predict(x_hat_prev, u_prev, A, B)
    innov_G = y_G - cmul(x_prior, C_G.T)  # y^G - C^G (A x_hat + B u)
    innov_I = y_I - cmul(x_prior - x_hat_prev, C_I.T)  # y^I - C^I (A x_hat + B u - x_hat)
    innov = np.concatenate([innov_G, innov_I], axis=-1)
    return x_prior + (K @ innov[..., None])[..., 0]


def update_covariance(
    P_prev: np.ndarray,
    K: np.ndarray,
    A: np.ndarray,
    C: np.ndarray,
    D: np.ndarray,
    Sigma_w: np.ndarray,
    Sigma_y: np.ndarray,
) -> np.ndarray:
    """Covariance ``P_k`` of Eq. (7), symmetrised."""
    F = A - cmul(K, C @ A - D @ C)  # A - K C A + K D C
    G = np.eye(A.shape[0]) - cmul(K, C)  # I - K C
    P = F @ P_prev @ F.mT + cmul(G, Sigma_w) @ G.mT + cmul(K, Sigma_y) @ K.mT
    return 0.5 * (P + P.mT)


def steady_state_covariance(
    A,
    C,
    D,
    Sigma_w,
    Sigma_y,
    gps_used: bool = True,
    P0: np.ndarray | None = None,
    tol: float = 1e-12,
    max_iter: int = 100_000,
) -> np.ndarray:
    """Fixed point of Eq. (7) with the gain the K_k law (below Eq. (7)) (GPS+IMU mode is bounded)."""
    P = np.eye(A.shape[0]) if P0 is None else np.array(P0, dtype=float)
    for _ in range(max_iter):
        K = gain(P, np.asarray(gps_used), A, C, D, Sigma_w, Sigma_y)
        P_next = update_covariance(P, K, A, C, D, Sigma_w, Sigma_y)
        if np.max(np.abs(P_next - P)) < tol:
            return P_next
        P = P_next
    raise RuntimeError("steady_state_covariance: no fixed point (GPS-denied covariance is unbounded)")
