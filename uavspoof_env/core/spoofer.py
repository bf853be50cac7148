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

from numba.extending import register_jitable


@register_jitable
def in_zone(x, y, x_a, y_a, r_effect):
    """True where the position ``(x, y)`` is inside the effective range: ``||r - x^a|| <= r_effect``."""
    dx, dy = x - x_a, y - y_a
    return dx * dx + dy * dy <= r_effect * r_effect


@register_jitable
def bias_fraction(steps_inside: float, ramp_steps: float) -> float:
    """Fraction of the bias ``d`` injected after ``steps_inside`` steps in the zone (1 at the first
    step inside): ``d_k = d * min(1, t_in / T_ramp)``; ``ramp_steps = 0`` gives the paper's constant
    bias. Zero bias outside the zone is the caller's ``in_zone`` test."""
    if ramp_steps > 0:
        return min(1.0, steps_inside / max(ramp_steps, 1.0))
    return 1.0
