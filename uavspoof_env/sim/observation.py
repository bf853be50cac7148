"""Observation layout: what each UAV has on board, raw SI units.

The observation table of the environment card (docs/environment.md) is generated from
:data:`FIELDS` when the documentation is built (``uavspoof observation-table`` prints it). ``M`` neighbour slots: the maximum degree of the communication graph
(``num_agents - 1`` on the complete graph, the paper's, where slot ``m`` is the ``m``-th other
agent in index order). Slot ``m`` of agent ``i`` holds its ``m``-th neighbour in index order, and
the mask marks the slots in use, so observations are ``O(N * degree)``. ``K`` zone slots (the
config's ``zone_slots``: one per spoofer, or ``max_spoofers``): the first spoofer's zone is in
``attacker_known``, ``attacker`` and ``r_effect``, and each further slot holds ``(known, x^a_x,
x^a_y, r_effect)`` in ``zones``, zeros until its zone is known; the known flag is the slot's mask
(a UAV cannot know how many spoofers there are before it meets them). With one spoofer, the
paper's case, ``zones`` is empty. The compiled step writes
them (:func:`uavspoof_env.sim.kernel.write_observations`), at the offsets :func:`field_offset` gives,
with the values derived here (:func:`target_velocity`, :func:`detection_times`,
:func:`attacker_seen`: ``register_jitable`` functions of scalars, compiled into the writer).
"""

from __future__ import annotations

import functools

from numba.extending import register_jitable

from uavspoof_env.core import bezier

# (name, size, description); size "M" = number of neighbour slots (the graph's maximum degree),
# "Z" = 4 values per zone slot after the first (the last field, so no other field moves with it)
FIELDS: tuple[tuple[str, int | str, str], ...] = (
    ("x_hat", 4, "on-board estimate [r^x, r^y, v^x, v^y] (m, m/s), never the true state"),
    ("x_hat_gps", 4, "estimate that always fuses GPS (the paper's Est. 1): what a GPS-trusting UAV believes"),
    ("target", 2, "virtual target g_i(s_i) (m)"),
    ("target_velocity", 2, "g_i'(s_i) z_{i,k-1} / dt (m/s); 0 once s_i = 1 (the target stops at the goal)"),
    ("goal", 2, "end of the path g_i(1) (m)"),
    ("s", 1, "own coordination state s_i"),
    ("z_prev", 1, "last coordination input z_{i,k-1}"),
    ("disagreement", 1, "sum_{j in N(i)} (s_i - s_j)"),
    ("neighbour_s", "M", "s_j of the neighbours j of i, in index order; 0 in unused slots"),
    ("neighbour_mask", "M", "1 where the slot holds a neighbour on the communication graph"),
    ("d_hat", 2, "attack estimate d_hat_k (m), Eq. (9)"),
    ("S", 1, "CUSUM detector state S_k, Eq. (11)"),
    ("alarm", 1, "1 while S_k > chi2_df(alpha) / (1 - delta), Eq. (12)"),
    ("P", 10, "upper triangle of P_k, row-major (P00, P01, P02, P03, P11, ..., P33)"),
    ("time_since_detection", 1, "(k - k^a) dt of the latest detection (s); -1 before any"),
    ("escape_time", 1, "k^esc dt of the latest detection (s); -1 before any"),
    ("attacker_known", 1, "1 once an attack was detected inside the zone (docs/decisions.md#attacker-knowledge)"),
    ("attacker", 2, "attacker location x^a (m); 0 until known"),
    ("r_effect", 1, "effective radius (m); 0 until known"),
    ("time", 1, "mission time k dt (s)"),
    ("zones", "Z", "each further zone slot: known, x^a (m), r_effect (m), zeros until known; none with one spoofer"),
)


# with ranging on (``ranging=True``), after every field above (so no other field moves with them);
# written by the world after each step, not by the kernel. "M" as above
RANGING_FIELDS: tuple[tuple[str, int | str, str], ...] = (
    ("gps", 2, "own GPS position reading y^G_k = r_k + d_k + v^G_k (m), Eq. (1b): what the UAV broadcasts"),
    ("neighbour_range", "M", "measured range to each neighbour slot's UAV (m); 0 where no measurement"),
    ("neighbour_gps", "2M", "each neighbour slot's broadcast GPS reading, x then y per slot (m); 0 where none"),
    ("range_mask", "M", "1 where the slot's range and broadcast arrived this control period"),
)

# with the team monitor on (``team_monitor=True``, which needs ranging), after the ranging fields
TEAM_FIELDS: tuple[tuple[str, int | str, str], ...] = (
    ("team_S", 1, "the team monitor's CUSUM of the UAV's link statistic (docs/decisions.md#team-monitor-threshold)"),
    ("team_alarm", 1, "1 on a step where that CUSUM crossed its threshold (it then restarts at 0)"),
    (
        "team_verdict",
        1,
        "what the links say of the UAV: 0 clear, 1 spoofed, 2 ambiguous (docs/decisions.md#isolation-by-ranging)",
    ),
)


@functools.lru_cache(maxsize=64)
def layout(
    num_agents: int, num_neighbours: int | None = None, zone_slots: int = 1, ranging: bool = False, team: bool = False
) -> dict[str, slice]:
    """Slices of each field in the observation vector; ``num_neighbours`` is the number of
    neighbour slots (default ``num_agents - 1``, the complete graph; else
    the config's ``max_degree``; :func:`config_layout`), ``zone_slots`` the number of zone slots,
    ``ranging`` whether the ranging fields follow, ``team`` the team monitor's after them."""
    M = num_agents - 1 if num_neighbours is None else num_neighbours
    sizes = {"M": M, "2M": 2 * M, "Z": 4 * (zone_slots - 1)}
    out, start = {}, 0
    for name, size, _ in FIELDS + (RANGING_FIELDS if ranging else ()) + (TEAM_FIELDS if team else ()):
        n = size if isinstance(size, int) else sizes[size]
        out[name] = slice(start, start + n)
        start += n
    return out


def field_offset(name: str) -> tuple[int, int]:
    """Where the field ``name`` starts, as ``(fixed, blocks)``: at index ``fixed + blocks * M``
    with ``M`` neighbour slots, ``blocks`` the number of ``M``-sized fields before it (so the fields
    after the neighbour slots shift by ``2 M``). :func:`layout` for a given ``M``."""
    fixed = blocks = 0
    for field, size, _ in FIELDS:
        if field == name:
            return fixed, blocks
        if size == "M":
            blocks += 1
        elif isinstance(size, int):  # ("Z", the zone slots, is the last field: nothing comes after it)
            fixed += size
    raise KeyError(f"{name!r}: not an observation field; the fields are {[f[0] for f in FIELDS]}")


def obs_dim(
    num_agents: int, num_neighbours: int | None = None, zone_slots: int = 1, ranging: bool = False, team: bool = False
) -> int:
    return max(s.stop for s in layout(num_agents, num_neighbours, zone_slots, ranging, team).values())


def config_layout(config) -> dict[str, slice]:
    """:func:`layout` of a :class:`~uavspoof_env.config.ScenarioConfig`."""
    return layout(config.num_agents, config.max_degree, config.zone_slots, config.ranging, config.team_monitor)


def markdown_table(num_agents: int = 3, ranging: bool = False) -> str:
    """The fields of ``num_agents`` UAVs on the complete graph as a Markdown table (index, name,
    meaning); with ``ranging``, the ranging and the team monitor's fields after them."""
    lay = layout(num_agents, ranging=ranging, team=ranging)
    rows = ["| index | field | meaning |", "|---|---|---|"]
    for name, _, desc in FIELDS + ((RANGING_FIELDS + TEAM_FIELDS) if ranging else ()):
        sl = lay[name]
        idx = f"{sl.start}" if sl.stop - sl.start == 1 else f"{sl.start}-{sl.stop - 1}"
        rows.append(f"| {idx} | `{name}` | {desc} |")
    return "\n".join(rows)


@register_jitable
def target_velocity(coef_x, coef_y, s, z_prev, dt):
    """``g_i'(s_i) z_{i,k-1} / dt`` per axis (the power-basis coefficients ``(c_0, .., c_3)`` of the
    path per axis), the velocity of the virtual target that a PD follows (docs/decisions.md#pd-gains);
    0 once ``s_i = 1``: the target stops at the goal there (``s`` is clipped), and a PD that follows
    ``g_i'(1) z / dt`` overshoots the goal (docs/decisions.md#target-velocity-at-the-goal)."""
    vel = z_prev / dt if s < 1.0 else 0.0
    return bezier.horner_derivative(coef_x, s) * vel, bezier.horner_derivative(coef_y, s) * vel


@register_jitable
def detection_times(k, k_a, k_esc, dt):
    """``((k - k^a) dt, k^esc dt)`` of the latest detection (s), ``(-1, -1)`` before any (``k_a < 0``)."""
    if k_a >= 0:
        return (k - k_a) * dt, k_esc * dt
    return -1.0, -1.0


@register_jitable
def attacker_seen(known, x_a, y_a, r_effect):
    """``(attacker_known, x^a_x, x^a_y, r_effect)`` as observed: the zone once known
    (docs/decisions.md#attacker-knowledge), zeros until then."""
    if known:
        return 1.0, x_a, y_a, r_effect
    return 0.0, 0.0, 0.0, 0.0
