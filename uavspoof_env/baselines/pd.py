r"""Robust controller: PD tracking of the virtual target (footnote, Sec. Simulation).

.. math::

    u = k_p\,(g_i(s_i) - \hat r) + k_d\,(\dot g_i - \hat v), \qquad \|u\| \le u_{max}

``k_i = 0.315`` in the paper is the derivative gain (damping ratio 0.704; docs/decisions.md#pd-gains).
``\dot g_i = g_i'(s_i) z_i / dt`` uses the actual progress, not ``rho`` (a UAV fed ``rho`` settles
about 20 m from a waiting target).
"""

from __future__ import annotations

import numpy as np

from uavspoof_env.core.model import clip_norm

K_P = 0.05
K_D = 0.315


def pd_law(g, g_dot, r_hat, v_hat, k_p: float = K_P, k_d: float = K_D, u_max: float = 2.0) -> np.ndarray:
    """``u = k_p (g - r_hat) + k_d (g_dot - v_hat)``, saturated to ``||u|| <= u_max``."""
    return clip_norm(k_p * (g - r_hat) + k_d * (g_dot - v_hat), u_max)
