"""Zone avoidance for the robust controller after an escape (paper's remark; docs/decisions.md#after-the-escape).

Once the attacker's zone is known, the PD does not track a virtual target that lies inside the
zone (or behind it) directly: its reference walks around the circle of radius ``r_effect + margin``
from the UAV's side, at most ``max_angle`` (10 deg) ahead, so the chord to the reference stays
outside. The bi-level policy circles at ``r_effect + 20`` m, outside the radius where the monitor
denies GPS (``r_effect + known_zone_margin``), or the estimate would drift while it circles.
"""

from __future__ import annotations

import numpy as np


def _segment_hits_circle(p: np.ndarray, q: np.ndarray, c: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Whether the segment ``p -> q`` passes within ``R`` of ``c`` (rows)."""
    d = q - p
    t = np.clip(np.einsum("...i,...i->...", c - p, d) / np.maximum(np.einsum("...i,...i->...", d, d), 1e-12), 0, 1)
    closest = p + t[..., None] * d
    return np.linalg.norm(closest - c, axis=-1) < R


def avoid_reference(
    r_hat: np.ndarray,
    g: np.ndarray,
    g_dot: np.ndarray,
    center: np.ndarray,
    radius: np.ndarray,
    active: np.ndarray,
    max_angle: float = np.deg2rad(10.0),
    turn: np.ndarray | None = None,
    hysteresis: float = np.deg2rad(20.0),
) -> tuple[np.ndarray, np.ndarray]:
    """Reference position and velocity for the PD. Rows where ``active`` is False, or where the
    straight line to the target clears the circle, keep ``(g, g_dot)``. Each blocked row walks
    the shortest way round; with ``turn`` (``(N,)`` of -1, 0, +1, updated in place) it keeps the
    side it took until its line clears or the other side is shorter by ``2 hysteresis``, so a
    target straight across the circle, where the shortest side flips from step to step, does not
    hold the UAV where it is."""
    blocked = active & _segment_hits_circle(r_hat, g, center, radius)
    if turn is not None:
        turn[~blocked] = 0
    if not blocked.any():
        return g, g_dot
    rel_u, rel_g = r_hat - center, g - center
    th_u = np.arctan2(rel_u[..., 1], rel_u[..., 0])
    th_g = np.arctan2(rel_g[..., 1], rel_g[..., 0])
    dth = (th_g - th_u + np.pi) % (2 * np.pi) - np.pi  # shortest way round
    if turn is not None:
        side = np.where(dth >= 0, 1, -1)
        switch = blocked & ((turn == 0) | (np.abs(dth) < np.pi - hysteresis))
        turn[switch] = side[switch]
        other = blocked & (side != turn)  # kept the side that is now the longer way round
        dth = np.where(other, dth + turn * 2 * np.pi, dth)
    th = th_u + np.clip(dth, -max_angle, max_angle)
    ref = center + radius[..., None] * np.stack([np.cos(th), np.sin(th)], -1)
    tangent = np.sign(dth)[..., None] * np.stack([-np.sin(th), np.cos(th)], -1)
    speed = np.linalg.norm(g_dot, axis=-1, keepdims=True)
    ref_vel = tangent * speed
    return np.where(blocked[..., None], ref, g), np.where(blocked[..., None], ref_vel, g_dot)


def keep_out(
    x_hat: np.ndarray,
    u: np.ndarray,
    centres: np.ndarray,
    radii: np.ndarray,
    active: np.ndarray,
    dt: float,
    u_max: float,
    brake: float = 0.5,
) -> np.ndarray:
    """A braking barrier for the robust controller: the acceleration ``u (N, 2)`` corrected so that
    no UAV closes on a circle ``(centres (N, K, 2), radii (N, K))`` where ``active (N, K)`` faster
    than it could stop at ``brake * u_max`` before reaching it, and none moves inwards once on or
    inside it. With the estimate ``x_hat (N, 4)`` at gap ``h = D - radius``, the radial speed after
    the step must be ``v_r >= -sqrt(2 brake u_max max(h, 0))``; where it is not, the missing radial
    acceleration is added along the outward normal and the sum clipped to ``u_max`` (so the bound
    holds while the clip leaves it room). A UAV moving away from or along every circle is left alone."""
    d = x_hat[:, None, :2] - centres
    D = np.maximum(np.linalg.norm(d, axis=2), 1e-9)
    n = d / D[..., None]
    h = D - radii
    v_r = np.einsum("nkj,nkj->nk", x_hat[:, None, 2:] + u[:, None, :] * dt, n)
    need = -np.sqrt(2.0 * brake * u_max * np.maximum(h, 0.0))
    short = np.where(active & (v_r < need), (need - v_r) / dt, 0.0)
    if not short.any():
        return u
    u = u + np.einsum("nk,nkj->nj", short, n)
    norm = np.linalg.norm(u, axis=1, keepdims=True)
    return np.where(norm > u_max, u * (u_max / np.maximum(norm, 1e-12)), u)
