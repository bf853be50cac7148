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
) -> tuple[np.ndarray, np.ndarray]:
    """Reference position and velocity for the PD. Rows where ``active`` is False, or where the
    straight line to the target clears the circle, keep ``(g, g_dot)``."""
    blocked = active & _segment_hits_circle(r_hat, g, center, radius)
    if not blocked.any():
        return g, g_dot
    rel_u, rel_g = r_hat - center, g - center
    th_u = np.arctan2(rel_u[..., 1], rel_u[..., 0])
    th_g = np.arctan2(rel_g[..., 1], rel_g[..., 0])
    dth = (th_g - th_u + np.pi) % (2 * np.pi) - np.pi  # shortest way round
    th = th_u + np.clip(dth, -max_angle, max_angle)
    ref = center + radius[..., None] * np.stack([np.cos(th), np.sin(th)], -1)
    tangent = np.sign(dth)[..., None] * np.stack([-np.sin(th), np.cos(th)], -1)
    speed = np.linalg.norm(g_dot, axis=-1, keepdims=True)
    ref_vel = tangent * speed
    return np.where(blocked[..., None], ref, g), np.where(blocked[..., None], ref_vel, g_dot)
