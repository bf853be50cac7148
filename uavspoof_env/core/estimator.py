r"""Resilient state estimator: gain ``eq:K_law``, estimate ``eq x estim``, covariance ``eq P_update``.

.. math::

    \hat x_k &= A\hat x_{k-1} + Bu_{k-1} + K_k^G\,(y_k^G - C^G(A\hat x_{k-1}+Bu_{k-1}))
               + K_k^I\,(y_k^I - C^I(A\hat x_{k-1}+Bu_{k-1}-\hat x_{k-1})) \\
    P_k &= (A - K_kCA + K_kDC)P_{k-1}(A - K_kCA + K_kDC)^\top
           + (I-K_kC)\Sigma_w(I-K_kC)^\top + K_k\Sigma_yK_k^\top \\
    K_k &= (AP_{k-1}(CA-DC)^\top + \Sigma_wC^\top)
           \left((CA-DC)P_{k-1}(CA-DC)^\top + C\Sigma_wC^\top + \Sigma_y\right)^{-1}

``eq P_update`` is the exact error covariance for *any* gain (a Joseph form), so it stays symmetric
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
"""

from __future__ import annotations

import numpy as np

from uavspoof_env.core.linalg import cmul, inv_spd, lcmul, sandwich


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
    """Optimal gain ``K_k`` of ``eq:K_law`` (minimiser of ``tr(P_k)``); ``K^G = 0`` where GPS is denied."""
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
    """Estimate ``x_hat_k`` of ``eq x estim``."""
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
    """Covariance ``P_k`` of ``eq P_update``, symmetrised."""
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
    """Fixed point of ``eq P_update`` with the gain ``eq:K_law`` (GPS+IMU mode is bounded)."""
    P = np.eye(A.shape[0]) if P0 is None else np.array(P0, dtype=float)
    for _ in range(max_iter):
        K = gain(P, np.asarray(gps_used), A, C, D, Sigma_w, Sigma_y)
        P_next = update_covariance(P, K, A, C, D, Sigma_w, Sigma_y)
        if np.max(np.abs(P_next - P)) < tol:
            return P_next
        P = P_next
    raise RuntimeError("steady_state_covariance: no fixed point (GPS-denied covariance is unbounded)")
