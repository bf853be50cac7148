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


def in_zone(r: np.ndarray, x_a: np.ndarray, r_effect: np.ndarray) -> np.ndarray:
    """True where the position ``r`` is inside the effective range: ``||r - x^a|| <= r_effect``."""
    diff = r - x_a
    return np.einsum("...i,...i->...", diff, diff) <= r_effect**2


def injected_bias(inside: np.ndarray, steps_inside: np.ndarray, bias: np.ndarray, ramp_steps: np.ndarray | float) -> np.ndarray:
    """Bias ``d_k`` added to the GPS. Zero outside the zone.

    ``steps_inside`` counts steps since entering (1 at the first step inside). ``ramp_steps = 0``
    gives the paper's constant bias; ``ramp_steps > 0`` ramps linearly to ``bias``.
    """
    ramp_steps = np.asarray(ramp_steps, dtype=float)
    frac = np.where(ramp_steps > 0, np.minimum(1.0, steps_inside / np.maximum(ramp_steps, 1.0)), 1.0)
    return np.where(inside[..., None], bias * frac[..., None], 0.0)
