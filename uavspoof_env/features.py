"""Learning features: a fixed-size, team-size independent view of one UAV's raw observation
(the observations of the learning interface, :mod:`uavspoof_env.learning`).

The environment's observation is raw SI units with absolute positions and one slot per other
agent; a network learns faster from relative, scaled quantities, and a fixed size lets one policy
fly 3- and 5-UAV missions. All inputs are observation fields (what the UAV has on board).
"""

from __future__ import annotations

import numpy as np

from uavspoof_env.observation import layout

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
    known = f("attacker_known")
    att_rel = (f("attacker") - r_hat) * known
    clearance = (np.linalg.norm(f("attacker") - r_hat, axis=-1, keepdims=True) - f("r_effect")) * known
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
