r"""Chi-square CUSUM attack detector: Eq. (9), Eq. (10), Eq. (11), Eq. (12).

.. math::

    \hat d_k &= y_k^G - C^G(A\hat x_{k-1} + Bu_{k-1}) \\
    P_k^d &= C^G(AP_{k-1}A^\top + \Sigma_w)(C^G)^\top + \Sigma_G \\
    S_k &= \delta S_{k-1} + \hat d_k^\top (P_k^d)^{-1}\hat d_k, \quad S_0 = 0 \\
    \text{alarm}_k &= S_k > \chi^2_{df}(\alpha) / (1-\delta)

``x_hat_{k-1}`` is the estimate that has **not** fused spoofed GPS
(docs/decisions.md#detector-innovation): while the alarm is up the estimator runs with ``K^G = 0``,
so the innovation keeps measuring the bias instead of being absorbed by a GPS-fusing filter.

=========  =============  ===========  =====
symbol     code           shape        unit
=========  =============  ===========  =====
\hat d_k   ``d_hat``      (..., 2)     m
P^d_k      ``P_d``        (..., 2, 2)  m^2
S_k        ``S``          (...)        -
\delta     ``delta``      scalar       -
\alpha     ``alpha``      scalar       -
=========  =============  ===========  =====

Per axis (see :mod:`uavspoof_env.core.estimator`), ``P^d_k`` is diagonal with entries
``alpha + q_r + sigma_G`` and the statistic is ``sum_axes d_hat^2 / P^d``.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numba.extending import register_jitable

from uavspoof_env.core.linalg import cmul, quad_inv, sandwich


@functools.lru_cache(maxsize=256)
def chi2_value(alpha: float, df: int) -> float:
    """``chi^2_df(alpha)``: upper-``alpha`` quantile of the chi-square law (the paper's table value).

    With ``df = 2`` (the position test, the detector's) the law is exponential with mean 2, so the
    quantile is ``-2 ln(alpha)`` and no scipy is imported; otherwise ``scipy.special.chdtri``, the
    function ``scipy.stats.chi2.isf`` calls (importing ``scipy.stats`` would slow down every new
    process's first env)."""
    if df == 2:
        return -2.0 * math.log(alpha)
    from scipy import special

    return float(special.chdtri(df, alpha))


def cusum_threshold(alpha: float, delta: float, df: int = 2) -> float:
    """``sum_i delta^i chi^2_df(alpha) = chi^2_df(alpha) / (1 - delta)`` (Eq. (12))."""
    return chi2_value(alpha, df) / (1.0 - delta)


def attack_estimate(y_G: np.ndarray, x_prior: np.ndarray, C_G: np.ndarray) -> np.ndarray:
    """``d_hat_k = y^G_k - C^G (A x_hat_{k-1} + B u_{k-1})`` (Eq. (9)); ``x_prior`` is the bracket."""
    return y_G - cmul(x_prior, C_G.T)


def attack_covariance(P_prev: np.ndarray, A: np.ndarray, C_G: np.ndarray, Sigma_w, Sigma_G) -> np.ndarray:
    """``P^d_k = C^G (A P_{k-1} A' + Sigma_w) C^G' + Sigma_G``."""
    CA = C_G @ A
    return sandwich(CA, P_prev) + (C_G @ Sigma_w @ C_G.T + Sigma_G)


@register_jitable
def axis_attack_estimate(y_G: np.ndarray, r_prior: np.ndarray) -> np.ndarray:
    """``d_hat_k = y^G_k - r^-`` (Eq. (9)), with ``r^-`` the position of ``A x_hat_{k-1} + B u_{k-1}``."""
    return y_G - r_prior


@register_jitable
def axis_attack_covariance(alpha, q_r, sigma_G):
    """Diagonal of ``P^d_k`` per axis: ``[A P A']_rr + q_r + sigma_G``."""
    return alpha + (q_r + sigma_G)


@register_jitable
def axis_chi2_statistic(d_x, d_y, P_d_x, P_d_y):
    """``d_hat' (P^d)^-1 d_hat`` (Eq. (10)) for the diagonal ``P^d`` of the per-axis form."""
    return d_x * d_x / P_d_x + d_y * d_y / P_d_y


def chi2_statistic(d_hat: np.ndarray, P_d: np.ndarray) -> np.ndarray:
    """Normalised attack estimate ``d_hat' (P^d)^-1 d_hat`` (Eq. (10))."""
    return quad_inv(d_hat, P_d)


@register_jitable
def cusum_update(S_prev: np.ndarray, statistic: np.ndarray, delta: float) -> np.ndarray:
    """``S_k = delta S_{k-1} + statistic`` (Eq. (11))."""
    return delta * S_prev + statistic
