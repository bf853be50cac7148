r"""GPS spoofer: location ``x^a``, effective radius ``r_effect``, injected bias ``d_k``.

Sec. "In the presence of GPS spoofing attack": ``d_k = [10, 10]`` while the UAV is within
``r_effect`` of the attacker at ``x^a = [200, 200]``. Besides the paper's constant bias, a ramping
bias ``d_k = d * min(1, t_in / T_ramp)`` (``t_in`` the time since the UAV entered the zone) models
the stealthy attacker that a chi-square detector is slow to see.

Three bias laws go beyond the paper (``bias_law``; docs/decisions.md#bias-laws):

- **capture**: every UAV in the zone is reported, at full strength, at one fake point ``p``:
  ``d_k = (p - r_k) min(1, t_in / T_ramp)``, so each UAV gets its own bias (one transmitter cannot
  keep a group's spacing);
- **stealthy** (zero-alarm): the reading is put at the monitor's own prediction plus the largest
  step towards the offset law's reading that keeps the CUSUM at or below ``(1 - eps) h``
  (:func:`stealthy_reading`). The threat model: the attacker knows the monitor's state (its prior
  estimate, ``P^d_k`` and ``S_{k-1}``) and the UAV's true position, the worst case of
  zero-alarm attacks on chi-square detectors;
- **meaconing** (a replayed signal): the reading is the UAV's own true position ``tau`` ago,
  ``d_k = (r_{k - tau} - r_k) min(1, t_in / T_ramp)``: the capture law's formula with ``p =
  r_{k - tau}`` (:func:`capture_bias`), the position before the episode's start taken as ``r_0``.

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

BIAS_LAWS = ("offset", "capture", "stealthy", "meaconing")  # their codes 0-3 in the kernel's zones table
LAW_OFFSET, LAW_CAPTURE, LAW_STEALTHY, LAW_MEACONING = range(len(BIAS_LAWS))  # the codes, by name


@register_jitable
def in_zone(x, y, x_a, y_a, r_effect):
    """True where the position ``(x, y)`` is inside the effective range: ``||r - x^a|| <= r_effect``."""
    dx, dy = x - x_a, y - y_a
    return dx * dx + dy * dy <= r_effect * r_effect


@register_jitable
def route_point(row, start, waypoints, n, t):
    """The centre at time ``t`` of a zone on a route: straight lines from ``x^a`` (``row[start:
    start + 2]``, at t = 0) through the ``n`` waypoints ``(t_w, x_w, y_w)`` stored from
    ``row[waypoints]``, held at the last one (t_w rising, the first above 0)."""
    t0, x0, y0 = 0.0, row[start], row[start + 1]
    for w in range(n):
        t1, x1, y1 = row[waypoints + 3 * w], row[waypoints + 3 * w + 1], row[waypoints + 3 * w + 2]
        if t <= t1:
            f = (t - t0) / (t1 - t0)
            return x0 + f * (x1 - x0), y0 + f * (y1 - y0)
        t0, x0, y0 = t1, x1, y1
    return x0, y0


@register_jitable
def bias_fraction(steps_inside: float, ramp_steps: float) -> float:
    """Fraction of the bias ``d`` injected after ``steps_inside`` steps in the zone (1 at the first
    step inside): ``d_k = d * min(1, t_in / T_ramp)``; ``ramp_steps = 0`` gives the paper's constant
    bias. Zero bias outside the zone is the caller's ``in_zone`` test."""
    if ramp_steps > 0:
        return min(1.0, steps_inside / max(ramp_steps, 1.0))
    return 1.0


@register_jitable
def capture_bias(x, y, p_x, p_y, frac):
    """The capture law's bias ``d_k = (p - r_k) frac``: the reading pulled from the true position
    ``(x, y)`` towards the fake point ``p`` by the bias fraction ``frac``."""
    return (p_x - x) * frac, (p_y - y) * frac


@register_jitable
def stealthy_reading(r_prior_x, r_prior_y, t_x, t_y, P_d_x, P_d_y, budget):
    """The zero-alarm reading: ``y = r^- + lambda (t - r^-)`` with ``lambda = min(1, sqrt(budget /
    q))``, ``q = (t - r^-)' (P^d)^-1 (t - r^-)``, so that the statistic of Eq. (10) on it is
    ``lambda^2 q <= budget``; ``t`` the reading the attacker aims at, ``r^-`` the monitor's prior
    position and ``budget = (1 - eps) h - delta S_{k-1}`` (Eq. (11)). A hair inside the budget
    (``1 - 1e-9``) keeps rounding from reaching it."""
    e_x, e_y = t_x - r_prior_x, t_y - r_prior_y
    q = e_x * e_x / P_d_x + e_y * e_y / P_d_y
    lam = 1.0
    if q > budget:
        lam = (max(budget, 0.0) * (1.0 - 1e-9) / q) ** 0.5
    return r_prior_x + lam * e_x, r_prior_y + lam * e_y
