r"""The task on top of the dynamics: when the monitor fuses GPS, what the UAV learns of the
attacker, arrival, the costs, the reward and the end of an episode.

Per UAV ``i`` and step ``k`` (``k`` counts from 1 after a reset):

- GPS trust (:func:`gps_trusted`): ``gamma_k = 1`` (GPS fused) unless the alarm is up; once the
  zone is known, ``gamma_k = 1`` exactly while ``||r_hat_{k-1} - x^a|| > r_effect + margin``;
- attacker knowledge (:func:`attacker_known`): known from the first step with the alarm up inside
  the zone;
- arrival (:func:`arrived`): ``s_i = 1`` and ``||r_i - g_i(1)|| <= arrival_radius``;
- costs (:func:`costs`): ``cost_zone = 1`` while inside a known zone after the escape deadline,
  ``k > k^a + k^esc``; ``cost_estimation = 1`` while ``|r - r_hat| > zeta`` on an axis;
- reward (:func:`reward_own`, :func:`reward`):

  .. math::

      r_{i,k} = \frac{w_p}{\rho}\min(s_{i,k} - s_{i,k-1}, \rho) - w_t\|g_i(s_{i,k}) - r_{i,k}\|
                - w_c\Big|\sum_{j\in\mathcal N(i)}(s_{i,k} - s_{j,k})\Big| - w_e'\|u_{i,k}\|^2
                \ (+\ w_a \text{ at the step the last UAV arrives})

  (``w_e' = w_e / u_max^2``, ``u`` the applied acceleration);
- episode end (:func:`episode_end`): terminated once every UAV has arrived, truncated at the step
  limit unless terminated.

Scalars (or tuples of scalars: a 2-vector ``(x, y)``, a zone ``(x^a_x, x^a_y, radius)``) in and
out, like :mod:`uavspoof_env.sim.stages`: ``register_jitable`` functions the compiled step
(:mod:`uavspoof_env.sim.kernel`) runs, plain Python when called from Python.
"""

from __future__ import annotations

import numpy as np
from numba.extending import register_jitable


@register_jitable
def gps_trusted(alarm, attacker_known, deny_known, in_known_deny_zone):
    """Whether the estimator fuses GPS this step (``gamma_k = 1``): while the alarm is down; with
    ``deny_known`` (``deny_gps_in_known_zone``) and a zone known, instead exactly while the
    estimate ``r_hat`` (``x_hat_{k-1}``) is outside every known zone's ``(x^a, r_effect + margin)``
    (``in_known_deny_zone``: :func:`uavspoof_env.core.spoofer.in_zone` of the known zones;
    docs/decisions.md#gps-trust-in-a-known-zone)."""
    if deny_known and attacker_known:
        return not in_known_deny_zone
    return not alarm


@register_jitable
def attacker_known(known, alarm, inside):
    """The attacker's location and radius become known on a detection inside the zone, and stay
    known (docs/decisions.md#attacker-knowledge): ``known or (alarm and inside)``."""
    return known or (alarm and inside)


@register_jitable
def tracking_error(target, r):
    """``||g_i(s_i) - r||`` of the target ``(x, y)`` and a position ``r`` (the true one here; the
    on-board estimate in Eq. (5))."""
    return np.sqrt((target[0] - r[0]) ** 2 + (target[1] - r[1]) ** 2)


@register_jitable
def arrived(s, r, goal, arrival_r2):
    """Arrival: ``s_i = 1`` (the target is at the goal) and ``||r - g_i(1)||^2 <= arrival_r2`` (the
    arrival radius squared)."""
    if s >= 1.0:
        dx, dy = r[0] - goal[0], r[1] - goal[1]
        return dx * dx + dy * dy <= arrival_r2
    return False


@register_jitable
def costs(r, r_hat, zeta, inside, attacker_known, k, k_a, k_esc):
    """``(cost_zone, cost_estimation)``, each 0 or 1: ``cost_zone`` while the UAV is inside a zone
    it knows past the escape deadline of its latest detection, ``k > k^a + k^esc`` (``k_a < 0``:
    no detection yet); ``cost_estimation`` while the estimate is off by more than ``zeta`` on an
    axis, ``|r - r_hat| > zeta``."""
    err = abs(r[0] - r_hat[0]) > zeta[0] or abs(r[1] - r_hat[1]) > zeta[1]
    late = inside and attacker_known and k_a >= 0 and k > k_a + k_esc
    return (1.0 if late else 0.0), (1.0 if err else 0.0)


@register_jitable
def reward_own(ds, rho, w_progress, w_track, tracking_error):
    """The terms of the reward that need only the UAV itself: progress ``w_progress min(ds, rho)``
    (``ds = s_{i,k} - s_{i,k-1}``, ``w_progress = w_p / rho``: at most ``w_p`` a step) minus
    tracking ``w_t ||g_i(s_i) - r_i||``."""
    return w_progress * min(ds, rho) - w_track * tracking_error


@register_jitable
def reward(own, disagreement, u, w_coord, w_effort):
    """The step's reward from :func:`reward_own`, once every UAV's new ``s`` is known: minus
    ``w_c |sum_j (s_i - s_j)|`` and the effort ``w_effort ||u||^2`` (``w_effort = w_e / u_max^2``,
    ``u`` the applied acceleration). The arrival bonus comes on top (:func:`episode_end`)."""
    return own - w_coord * abs(disagreement) - w_effort * (u[0] * u[0] + u[1] * u[1])


@register_jitable
def episode_end(any_arrival, all_arrived, was_terminated, k, max_steps):
    """``(finished, terminated, truncated)`` of a world at step ``k``: ``terminated`` when every
    UAV has arrived (looked at on a step with an arrival, ``any_arrival``; else unchanged),
    ``finished`` when that happened this step (every UAV then gets the arrival bonus ``w_a``), and
    ``truncated`` at ``k >= max_steps`` unless terminated."""
    terminated = all_arrived if any_arrival else was_terminated
    finished = any_arrival and all_arrived and not was_terminated
    return finished, terminated, k >= max_steps and not terminated
