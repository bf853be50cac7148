r"""GPS spoofer: location ``x^a``, effective radius ``r_effect``, injected bias ``d_k``.

Sec. "In the presence of GPS spoofing attack": ``d_k = [10, 10]`` while the UAV is within
``r_effect`` of the attacker at ``x^a = [200, 200]``. Besides the paper's constant bias, a ramping
bias ``d_k = d * min(1, t_in / T_ramp)`` (``t_in`` the time since the UAV entered the zone) models
the stealthy attacker that a chi-square detector is slow to see.

======  ============  ========  ====
symbol  code          shape     unit
======  ============  ========  ====
x^a     ``x_a``       (..., 2)  m
r       ``r_effect``  (...)     m
d_k     ``d``         (..., 2)  m
======  ============  ========  ====
"""

from __future__ import annotations

import numpy as np

from uavspoof_env.core.model import norm2


def in_zone(r: np.ndarray, x_a: np.ndarray, r_effect: np.ndarray, axis: int = -1) -> np.ndarray:
    """True where the position ``r`` (coordinates along ``axis``, 0 or -1) is inside the effective
    range: ``||r - x^a|| <= r_effect``."""
    return norm2(r - x_a, axis) <= r_effect**2


def injected_bias(
    inside: np.ndarray, steps_inside: np.ndarray, bias: np.ndarray, ramp_steps: np.ndarray | float, axis: int = -1
) -> np.ndarray:
    """Bias ``d_k`` added to the GPS (coordinates along ``axis``). Zero outside the zone.

    ``steps_inside`` counts steps since entering (1 at the first step inside). ``ramp_steps = 0``
    gives the paper's constant bias; ``ramp_steps > 0`` ramps linearly to ``bias``.
    """
    ramp_steps = np.asarray(ramp_steps, dtype=float)
    frac = np.where(ramp_steps > 0, np.minimum(1.0, steps_inside / np.maximum(ramp_steps, 1.0)), 1.0)
    inside, frac = np.expand_dims(inside, axis), np.expand_dims(frac, axis)
    return np.where(inside, bias * frac, 0.0)
