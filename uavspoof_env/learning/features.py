"""Learning features: a fixed-size, team-size independent view of one UAV's raw observation
(the observations of the learning interface, :mod:`uavspoof_env.learning`).

The environment's observation is raw SI units with absolute positions and one slot per other
agent; a network learns faster from relative, scaled quantities, and a fixed size lets one policy
fly 3- and 5-UAV missions. All inputs are observation fields (what the UAV has on board). With
several zone slots the zone features describe the known zone nearest the UAV (by the distance
to its edge), so the size stays fixed whatever the number of spoofers.
"""

from __future__ import annotations

import numpy as np

from uavspoof_env.sim.observation import layout

NAMES = (
    "target_rel_x",
    "target_rel_y",  # (g - r_hat) / 50 m
    "target_vel_rel_x",
    "target_vel_rel_y",  # (g_dot - v_hat) / 5 m/s
    "v_hat_x",
    "v_hat_y",  # v_hat / 5 m/s
    "goal_rel_x",
    "goal_rel_y",  # (g(1) - r_hat) / 400 m
    "s",
    "disagreement",  # s, 10 * sum_j (s_i - s_j)
    "alarm",
    "log_S",  # alarm, log(1 + S) / 5
    "log_P_pos",  # log(1 + tr P_pos) / 5
    "attacker_known",
    "attacker_rel_x",
    "attacker_rel_y",  # (x^a - r_hat) / 100 m (0 until known)
    "zone_clearance",  # (||x^a - r_hat|| - r_effect) / 50 m (0 until known)
    "time_to_deadline",  # (k_esc - (k - k_a)) dt / 20 s while the alarm is up, else 0
)
DIM = len(NAMES)


def features(obs: np.ndarray, num_agents: int, num_neighbours: int | None = None) -> np.ndarray:
    """Map observations ``(..., obs_dim)`` to features ``(..., DIM)`` (float32); ``num_neighbours``
    is the observation's neighbour slots (the graph's maximum degree; default ``num_agents - 1``)."""
    L = layout(num_agents, num_neighbours)
    f = lambda name: obs[..., L[name]]  # noqa: E731
    r_hat, v_hat = f("x_hat")[..., :2], f("x_hat")[..., 2:]
    known, x_a, r_effect = _nearest_zone(obs, L, r_hat)
    att_rel = (x_a - r_hat) * known
    clearance = (np.linalg.norm(x_a - r_hat, axis=-1, keepdims=True) - r_effect) * known
    P = f("P")
    alarm = f("alarm")
    deadline = (f("escape_time") - f("time_since_detection")) * alarm
    out = np.concatenate(
        [
            (f("target") - r_hat) / 50.0,
            (f("target_velocity") - v_hat) / 5.0,
            v_hat / 5.0,
            (f("goal") - r_hat) / 400.0,
            f("s"),
            10.0 * f("disagreement"),
            alarm,
            np.log1p(np.maximum(f("S"), 0.0)) / 5.0,
            np.log1p(np.maximum(P[..., :1] + P[..., 4:5], 0.0)) / 5.0,
            known,
            att_rel / 100.0,
            clearance / 50.0,
            deadline / 20.0,
        ],
        axis=-1,
    )
    return np.clip(out, -10.0, 10.0).astype(np.float32)


def _nearest_zone(obs: np.ndarray, L: dict, r_hat: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(known, x^a, r_effect)`` (``(..., 1)``, ``(..., 2)``, ``(..., 1)``) of the first zone slot,
    or with several slots (the columns after ``L["zones"].start``) of the known zone nearest
    ``r_hat`` (the first slot where none is known)."""
    first = obs[..., L["attacker_known"]], obs[..., L["attacker"]], obs[..., L["r_effect"]]
    extra = obs[..., L["zones"].start :]
    if extra.shape[-1] == 0:
        return first
    slots = np.concatenate([np.concatenate(first, axis=-1)[..., None, :], extra.reshape(*extra.shape[:-1], -1, 4)], axis=-2)
    gap = np.linalg.norm(slots[..., 1:3] - r_hat[..., None, :], axis=-1) - slots[..., 3]
    j = np.argmin(np.where(slots[..., 0] > 0.5, gap, np.inf), axis=-1)[..., None, None]
    best = np.take_along_axis(slots, j, axis=-2)[..., 0, :]
    return best[..., :1], best[..., 1:3], best[..., 3:]
