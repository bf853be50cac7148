"""Observation layout: what each UAV has on board, raw SI units.

The table in the README's env card is generated from :data:`FIELDS` (``python -m
uavspoof_env.observation``). ``M = num_agents - 1`` neighbour slots, in agent-index order skipping
the agent itself.
"""

from __future__ import annotations

import functools

import numpy as np

from uavspoof_env.core.consensus import disagreement

TRIU = np.triu_indices(4)  # the P block: upper triangle, row-major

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
    """Assemble the observations of a :class:`~uavspoof_env.world.World`."""
    E, N, dt = world.E, world.N, world.config.dt
    lay = layout(N)
    obs = np.empty((E, N, obs_dim(N)), dtype=np.float32)
    target, target_vel = world.target()
    k = world.k[:, None]
    detected = world.k_a >= 0
    known = world.attacker_known
    obs[..., lay["x_hat"]] = world.x_hat
    obs[..., lay["x_hat_gps"]] = world.x_hat_gps
    obs[..., lay["target"]] = target
    obs[..., lay["target_velocity"]] = target_vel
    obs[..., lay["goal"]] = world.goal
    obs[..., lay["s"]] = world.s[..., None]
    obs[..., lay["z_prev"]] = world.z[..., None]
    obs[..., lay["disagreement"]] = disagreement(world.s, world.adjacency)[..., None]
    obs[..., lay["neighbour_s"]] = world.s[:, world.others] * world.neighbour_mask
    obs[..., lay["neighbour_mask"]] = world.neighbour_mask
    obs[..., lay["d_hat"]] = world.d_hat
    obs[..., lay["S"]] = world.S[..., None]
    obs[..., lay["alarm"]] = world.alarm[..., None]
    obs[..., lay["P"]] = world.P[..., TRIU[0], TRIU[1]]
    obs[..., lay["time_since_detection"]] = np.where(detected, (k - world.k_a) * dt, -1.0)[..., None]
    obs[..., lay["escape_time"]] = np.where(detected, world.k_esc * dt, -1.0)[..., None]
    obs[..., lay["attacker_known"]] = known[..., None]
    obs[..., lay["attacker"]] = np.where(known[..., None], world.attacker[:, None], 0.0)
    obs[..., lay["r_effect"]] = np.where(known, world.r_effect[:, None], 0.0)[..., None]
    obs[..., lay["time"]] = np.broadcast_to(k * dt, (E, N))[..., None]
    return obs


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
