"""Observation layout: what each UAV has on board, raw SI units.

The table in the README's env card is generated from :data:`FIELDS` (``python -m
uavspoof_env.observation``). ``M = num_agents - 1`` neighbour slots, in agent-index order skipping
the agent itself.
"""

from __future__ import annotations

import functools

import numpy as np

# (name, size, description); size "M" = num_agents - 1
FIELDS: tuple[tuple[str, int | str, str], ...] = (
    ("x_hat", 4, "on-board estimate [r^x, r^y, v^x, v^y] (m, m/s), never the true state"),
    ("x_hat_gps", 4, "estimate that always fuses GPS (the paper's Est. 1): what a GPS-trusting UAV believes"),
    ("target", 2, "virtual target g_i(s_i) (m)"),
    ("target_velocity", 2, "g_i'(s_i) z_{i,k-1} / dt (m/s)"),
    ("goal", 2, "end of the path g_i(1) (m)"),
    ("s", 1, "own coordination state s_i"),
    ("z_prev", 1, "last coordination input z_{i,k-1}"),
    ("disagreement", 1, "sum_{j in N(i)} (s_i - s_j)"),
    ("neighbour_s", "M", "s_j of the other agents; 0 where j is not a neighbour"),
    ("neighbour_mask", "M", "1 where j is a neighbour of i on the communication graph"),
    ("d_hat", 2, "attack estimate d_hat_k (m), eq est d_k"),
    ("S", 1, "CUSUM detector state S_k, eq e003.1"),
    ("alarm", 1, "1 while S_k > chi2_df(alpha) / (1 - delta), eq e003.2"),
    ("P", 10, "upper triangle of P_k, row-major (P00, P01, P02, P03, P11, ..., P33)"),
    ("time_since_detection", 1, "(k - k^a) dt of the latest detection (s); -1 before any"),
    ("escape_time", 1, "k^esc dt of the latest detection (s); -1 before any"),
    ("attacker_known", 1, "1 once an attack was detected inside the zone (SPEC decision 8)"),
    ("attacker", 2, "attacker location x^a (m); 0 until known"),
    ("r_effect", 1, "effective radius (m); 0 until known"),
    ("time", 1, "mission time k dt (s)"),
)


@functools.lru_cache(maxsize=64)
def layout(num_agents: int) -> dict[str, slice]:
    """Slices of each field in the observation vector."""
    out, start = {}, 0
    for name, size, _ in FIELDS:
        n = num_agents - 1 if size == "M" else size
        out[name] = slice(start, start + n)
        start += n
    return out


def obs_dim(num_agents: int) -> int:
    return layout(num_agents)["time"].stop


def build(world) -> np.ndarray:
    """Observations of a :class:`~uavspoof_env.world.World`, ``(E, N, obs_dim)`` float32.

    Written field by field into a field-major ``(obs_dim, E, N)`` buffer (each field is then a
    contiguous copy of the world's component-first arrays) and returned as its transposed view:
    index it like any ``(E, N, obs_dim)`` array; ``numpy.ascontiguousarray`` gives C order.
    """
    E, N, dt = world.E, world.N, world.config.dt
    lay = layout(N)
    buf = np.empty((obs_dim(N), E, N), dtype=np.float32)
    target, target_vel = world.target()
    buf[0:2] = world.r_hat
    buf[2:4] = world.v_hat
    buf[4:6] = world.r_gps
    buf[6:8] = world.v_gps
    buf[8:10] = target
    buf[10:12] = target_vel
    buf[12:14] = world.goal
    buf[14] = world.s
    buf[15] = world.z
    buf[16] = world.disagreement
    i, M = lay["neighbour_s"].start, N - 1
    for m in range(M):  # slot m of agent i holds agent others[i, m]
        buf[i + m] = world.s[:, world.others[:, m]]
        buf[i + M + m] = world.neighbour_mask[:, m]
    if M and not world.neighbour_mask.all():
        buf[i : i + M] *= world.neighbour_mask.T[:, None]
    i = lay["d_hat"].start
    buf[i : i + 2] = world.d_hat
    buf[i + 2] = world.S
    buf[i + 3] = world.alarm
    # P: upper triangle of the 4x4 [r^x, r^y, v^x, v^y] covariance, from the per-axis entries
    a, b, c = world.Pa, world.Pb, world.Pc  # (n_ax, E, N): index -1 is the y axis (or the shared one)
    i = lay["P"].start
    buf[i + 0], buf[i + 2], buf[i + 4], buf[i + 6], buf[i + 7], buf[i + 9] = a[0], b[0], a[-1], b[-1], c[0], c[-1]
    buf[i + 1] = buf[i + 3] = buf[i + 5] = buf[i + 8] = 0.0  # no coupling between the axes
    i = lay["time_since_detection"].start
    detected = world.k_a >= 0
    if detected.any():
        buf[i] = np.where(detected, (world.k[:, None] - world.k_a) * dt, -1.0)
        buf[i + 1] = np.where(detected, world.k_esc * dt, -1.0)
    else:
        buf[i : i + 2] = -1.0
    known = world.attacker_known
    if known.any():
        buf[i + 2] = known
        buf[i + 3 : i + 5] = np.where(known, world._x_a, 0.0)
        buf[i + 5] = np.where(known, world._r_effect, 0.0)
    else:
        buf[i + 2 : i + 6] = 0.0
    buf[i + 6] = (world.k * dt)[:, None]
    return buf.transpose(1, 2, 0)


def markdown_table(num_agents: int = 3) -> str:
    lay = layout(num_agents)
    rows = ["| index | field | meaning |", "|---|---|---|"]
    for name, _, desc in FIELDS:
        sl = lay[name]
        idx = f"{sl.start}" if sl.stop - sl.start == 1 else f"{sl.start}-{sl.stop - 1}"
        rows.append(f"| {idx} | `{name}` | {desc} |")
    return "\n".join(rows)


if __name__ == "__main__":
    print(markdown_table())
