"""The seeded random mission generator, :func:`random_scenario`, and the layouts and flyability
bounds it keeps to: 2 to 1,000 UAVs on cubic Bezier paths flown north, a spoofer on one of them.
The same seed gives the same mission, bit for bit."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from uavspoof_env.config.settings import (
    MAX_SPOOFERS,
    MAX_WAYPOINTS,
    SEED_MAX,
    SPEED_MAX,
    ScenarioConfig,
    check_setting,
    replace_settings,
)
from uavspoof_env.config.validation import check_connected, check_graph, check_int, check_real
from uavspoof_env.core import bezier
from uavspoof_env.core.consensus import adjacency_matrix
from uavspoof_env.core.spoofer import BIAS_LAWS

RANDOM_MAX_AGENTS = 1000  # largest team random_scenario makes (flyability verified up to here)
LINE_MAX_AGENTS = 6  # teams up to this size keep the original start-line layout, bit for bit
LATTICE_SPACING = 60.0  # m between neighbouring starts, across and along (the start line's spacing)
LATTICE_MAX_RANKS = 4  # rows of the lattice: its depth, and so the path length, stays bounded
CORRIDOR_LENGTH = 400.0  # m from the front row's starts to the back row's goals (the paper's 0 -> 400 m)
PEAK_SPEED_FRACTION = 0.8  # peak reference speed rho * max|g'| / dt, as a fraction of v_max
_DEFAULTS = ScenarioConfig()
# the paper preset's rho / k_e = (1/1500) / 5e-5 = 13.3 m: the tracking error at which Eq. (5)
# stops a virtual target (z = 0). The generator keeps every mission at or above it.
STALL_ERROR_MIN = _DEFAULTS.rho / _DEFAULTS.k_e
_PEAK_SAMPLES = np.linspace(0.0, 1.0, 201)
_CROSSING_SAMPLES = np.linspace(0.0, 1.0, 1001)


def _peak_path_speed(ctrl: np.ndarray) -> float:
    """``max_i max_s ||g_i'(s)||`` (m per unit of ``s``) over 201 samples of ``s``, all paths."""
    return float(np.max(np.linalg.norm(bezier.derivative(ctrl[:, None], _PEAK_SAMPLES[None]), axis=-1)))


def _line_layout(n: int):
    """The original layout (n <= LINE_MAX_AGENTS): starts 60 m apart on y = 0, goals 10 m apart on
    y = 400 + 4 n, converging on the middle. Returns starts, goals, the north distance, and no
    corridor (the spoofer sits at s in [0.3, 0.7] of its victim's path)."""
    spacing, length = 60.0, 400.0 + 4.0 * n
    width = spacing * (n - 1)
    starts = np.stack([np.linspace(0.0, width, n), np.zeros(n)], -1)
    goals = np.stack([width / 2 + np.linspace(-5.0 * (n - 1), 5.0 * (n - 1), n), np.full(n, length)], -1)
    return starts, goals, length, None


def _lattice_layout(n: int):
    """Starts on a lattice of ``min(floor(sqrt n), 4)`` rows and ``ceil(n / rows)`` columns, 60 m
    apart both ways, the front row on y = 0 and the others behind it; the goals are the same
    lattice moved ``D = 400 m + depth`` due north, so the back row's goals are on y = 400 and the
    corridor ``0 < y < 400`` holds no start and no goal. UAVs are numbered in snake order (even rows
    left to right, odd rows right to left, a short last row from the side the snake arrives on): UAVs
    ``i`` and ``i + 1`` are always 60 m apart, so the ``ring`` and ``line`` graphs link lattice
    neighbours (the ring's closing edge excepted). Returns starts, goals, ``D``, the corridor."""
    rows = min(math.isqrt(n), LATTICE_MAX_RANKS)
    cols = -(-n // rows)
    row, col = np.divmod(np.arange(n), cols)
    col = np.where(row % 2 == 0, col, cols - 1 - col)
    starts = np.stack([LATTICE_SPACING * col, 0.0 - LATTICE_SPACING * row], -1)
    length = CORRIDOR_LENGTH + LATTICE_SPACING * (rows - 1)
    return starts, starts + np.array([0.0, length]), length, (0.0, CORRIDOR_LENGTH)


def _crossing(ctrl: np.ndarray, y: float) -> float:
    """The ``s`` at which a path whose control points climb monotonically in y reaches ``y``."""
    return float(np.interp(y, bezier.point(ctrl, _CROSSING_SAMPLES)[:, 1], _CROSSING_SAMPLES))


def _laplacian_bound(graph: Any, n: int) -> float:
    """An upper bound on the largest eigenvalue of the graph Laplacian: exact for the named graphs
    (``n`` for complete, ``4 sin^2(pi floor(n/2) / n)`` for the ring, ``2 + 2 cos(pi / n)`` for
    the line), twice the largest degree (Gershgorin) for a given adjacency."""
    if isinstance(graph, str):
        if graph == "complete":
            return float(n)
        if graph == "ring" and n > 2:
            return 4.0 * math.sin(math.pi * (n // 2) / n) ** 2
        if graph in ("ring", "line"):
            return 2.0 + 2.0 * math.cos(math.pi / n)
    return 2.0 * float(adjacency_matrix(graph, n).sum(axis=1).max())  # raises on a bad graph


def _draw_spoofer(rng: np.random.Generator, attacker: np.ndarray, ramp_probability: float) -> dict[str, Any]:
    """A static offset spoofer at ``attacker``: radius ``U(15, 70)`` m, bias ``U(5, 20)`` m in a
    direction ``U(0, 2 pi)``, ramping over ``U(5, 20)`` s in ``ramp_probability`` of draws."""
    r_effect = float(rng.uniform(15.0, 70.0))
    angle = rng.uniform(0, 2 * np.pi)
    bias = rng.uniform(5.0, 20.0) * np.array([np.cos(angle), np.sin(angle)])
    ramp = float(rng.uniform(5.0, 20.0)) if rng.uniform() < ramp_probability else 0.0
    return dict(attacker=tuple(attacker.tolist()), r_effect=r_effect, bias=tuple(bias.tolist()), bias_ramp_time=ramp)


def _draw_threat(
    rng: np.random.Generator, spoofer: dict[str, Any], speed_max: float, laws: tuple[str, ...], legs: int = 0
) -> None:
    """The spoofer's motion (speed ``U(0, speed_max)``, heading ``U(0, 2 pi)``; with ``legs`` a
    route of that many legs, each of ``U(10, 40)`` s at its own speed and heading) and bias law
    (from ``laws``, with its capture point, stealthy margin and, where meaconing may be drawn, its
    delay ``U(0.5, 5)`` s), into ``spoofer``; nothing is drawn for a static offset spoofer, so
    those missions are unchanged by the options."""
    velocity, route = (0.0, 0.0), []
    if speed_max > 0 and legs > 0:
        t, p = 0.0, np.asarray(spoofer["attacker"], dtype=float)
        for _ in range(legs):
            length, speed, heading = rng.uniform(10.0, 40.0), rng.uniform(0.0, speed_max), rng.uniform(0.0, 2 * np.pi)
            t, p = t + length, p + length * speed * np.array([np.cos(heading), np.sin(heading)])
            route.append((float(t), float(p[0]), float(p[1])))
        spoofer["attacker_waypoints"] = tuple(route)
    elif speed_max > 0:
        speed, heading = rng.uniform(0.0, speed_max), rng.uniform(0.0, 2 * np.pi)
        velocity = (float(speed * np.cos(heading)), float(speed * np.sin(heading)))
    law, capture, eps = "offset", _DEFAULTS.capture_point, _DEFAULTS.stealth_margin
    if laws != ("offset",):
        law = laws[int(rng.integers(len(laws)))]
        reach, bearing = rng.uniform(30.0, 80.0), rng.uniform(0.0, 2 * np.pi)
        x_a = spoofer["attacker"]
        capture = (float(x_a[0] + reach * np.cos(bearing)), float(x_a[1] + reach * np.sin(bearing)))
        eps = float(rng.uniform(0.05, 0.5))
        if "meaconing" in laws:
            spoofer["meaconing_delay"] = float(rng.uniform(0.5, 5.0))
    spoofer.update(attacker_velocity=velocity, bias_law=law, capture_point=capture, stealth_margin=eps)


def _setting(settings: dict, name: str) -> float:
    """A scalar setting of the generator's mission (an override, else the default), checked."""
    return check_setting(name, settings.get(name, getattr(_DEFAULTS, name)))


def random_scenario(
    scenario_seed: int = 0,
    num_agents: int = 3,
    graph: Any = "complete",
    ramp_probability: float = 0.3,
    attacker_speed_max: float = 0.0,
    bias_laws: Any = ("offset",),
    num_spoofers: Any = 1,
    route_legs: int = 0,
    **overrides,
) -> ScenarioConfig:
    """A seeded random mission: ``num_agents`` (2 to 1,000) cubic Bezier paths flown north and a
    spoofer on one of them (radius 15-70 m, bias 5-20 m, constant or ramping in
    ``ramp_probability`` of missions), static, or with ``attacker_speed_max > 0`` moving at a
    speed ``U(0, attacker_speed_max)`` m/s in a direction ``U(0, 2 pi)`` (drawn after every other
    choice, so a seed's mission is otherwise the same), with a bias law drawn uniformly from
    ``bias_laws`` (drawn after that, with the capture point 30-80 m from the zone's centre and the
    stealthy margin ``U(0.05, 0.5)``; the default, the offset law alone, draws nothing).
    ``num_spoofers`` (an int, or ``(low, high)`` drawn uniformly) adds further spoofers, drawn
    after everything else (so a seed's first spoofer is the one-spoofer mission's), each placed
    as the first on the path of a UAV drawn anew, with its own radius, bias, ramp, motion and law
    drawn by the same rules; their zones may overlap. ``route_legs > 0`` (with ``attacker_speed_max >
    0``) puts each spoofer on a route of that many straight legs in place of a constant velocity. Such missions get ``max_spoofers = high``,
    so a batch of them shares the zone slots. Any ``ScenarioConfig`` field is an override.

    Every choice keeps the mission flyable by the paper's own criteria:

    - **Up to 6 UAVs** (``LINE_MAX_AGENTS``): the original layout, reproduced bit for bit (the
      training and held-out missions use 3 and 5): starts 60 m apart on a line, goals 10 m apart
      on a shared goal line ``L = 400 + 4 n`` m north. It widens as ``60 (n - 1)`` m, so the paths,
      and ``max |g'|``, grow with the team. Its worst case over the random draws (at a corner of
      the draw box, ``|g'|`` being convex in them) is ``rho / k_e = 13.8 m`` at 6 UAVs, 13.28 m
      at 7 and 11.8 m at 10; at 100 it is about 2.1 m and the virtual targets stall.
    - **From 7 UAVs**: a lattice (:func:`_lattice_layout`), at most 4 rows of 60 m spacing
      (``ceil(n / 4)`` columns at 16 UAVs and more: 15 km wide at 1,000), flown as a formation
      that moves ``D = 400 m + depth`` north (at most 580 m) to the same lattice: every path has
      the same length at any team size, and the peak path speed, ``rho``, the mission's length in
      steps and the number of UAVs that fly through the zone (a few columns times the rows)
      stay bounded. A square lattice was not used: flown 400 m north, its columns share lanes in
      trail, and a zone on a lane covers other UAVs' goals, which they then never reach (3 of 12
      UAVs, tried); with the start and goal lattices apart, its paths grow as ``60 sqrt(n)`` m.
    - **Paths**: ``P1 = start + (U(-60, 60), U(0.2, 0.4) L)``, ``P2 = goal + (U(-60, 60),
      -U(0.2, 0.4) L)``, ``L`` the north distance (``D`` for the lattice); ``y`` climbs
      monotonically along every path.
    - **Spoofer**: centre ``g_v(s) + U(-10, 10)^2`` for a random UAV ``v``. On the line ``s`` is
      ``U(0.3, 0.7)``; on the lattice ``s`` is where ``v``'s path crosses ``y = U(0.3, 0.7) 400 m``,
      inside the corridor between the front row's starts and the back row's goals, so no start
      or goal lies within 40 m of the zone (nor within 20 m of the ``r_effect + 20 m`` circle the
      bi-level policy flies round it). Every UAV whose path crosses the zone is spoofed.
    - ``rho = 0.8 v_max dt / max_i max_s ||g_i'(s)||``: the fastest virtual target moves at 80 % of
      ``v_max``, leaving headroom to catch up after a detour. ``max_steps = int(2 / rho)`` (the
      nominal mission takes ``1 / rho`` steps).
    - ``k_e = min(5e-5, rho / 13.3 m)``: a target stops only once its UAV's tracking error reaches
      ``rho / k_e``, at least the paper preset's 13.3 m. It is 5e-5 (the paper preset's) on the
      line, where ``rho / k_e >= 13.8 m``; on the lattice, whose longer paths (460-580 m) give a
      smaller ``rho``, it is mostly ``rho / 13.3 m`` (about 4.2e-5).
    - ``k_s = min(0.02, 1 / lambda_max)``, ``lambda_max`` the graph Laplacian's largest eigenvalue
      (:func:`_laplacian_bound`): the consensus step ``s_i -= k_s sum_j (s_i - s_j)`` does not
      overshoot in any mode (it diverges once ``k_s lambda_max >= 2``). It is 0.02 except on
      complete graphs of more than 50 UAVs (``1 / n``) and dense given adjacencies.

    A mission that cannot be flown raises ``ValueError`` naming the field: ``num_agents``
    outside [2, 1000]; an override ``rho`` whose fastest target would outrun ``v_max``; an override
    ``k_e`` with ``rho / k_e`` below 13.3 m (the targets stall, as with ``paper_literal``); an
    override ``k_s`` with ``k_s lambda_max >= 2``. ``ScenarioConfig.replace`` still builds any
    of them on purpose. ``v_max``, ``dt`` and ``rho`` overrides are used for ``rho``, ``k_e`` and
    ``max_steps``.

    Cost: O(n) here; ``ScenarioConfig`` then checks that the graph is connected on a dense
    ``n x n`` adjacency.
    """
    why = " (the team sizes whose random missions are verified flyable)"
    num_agents = check_int("num_agents", num_agents, 2, RANDOM_MAX_AGENTS, why)
    scenario_seed = check_int("scenario_seed", scenario_seed, 0, SEED_MAX - 1)
    ramp_probability = check_real("ramp_probability", ramp_probability, 0.0, 1.0)
    attacker_speed_max = check_real("attacker_speed_max", attacker_speed_max, 0.0, SPEED_MAX)
    count = (num_spoofers, num_spoofers) if isinstance(num_spoofers, (int, np.integer)) else tuple(num_spoofers)
    if len(count) != 2 or not all(isinstance(c, (int, np.integer)) and not isinstance(c, bool) for c in count):
        raise ValueError(f"num_spoofers: expected an int or (low, high) ints, got {num_spoofers!r}")
    low, high = (check_int("num_spoofers", c, 1, MAX_SPOOFERS) for c in count)
    route_legs = check_int("route_legs", route_legs, 0, MAX_WAYPOINTS)
    if low > high:
        raise ValueError(f"num_spoofers: low {low} above high {high}")
    laws = (bias_laws,) if isinstance(bias_laws, str) else tuple(bias_laws)
    if not laws or any(law not in BIAS_LAWS for law in laws):
        raise ValueError(f"bias_laws: each must be one of {BIAS_LAWS}, got {bias_laws!r}")
    graph = check_graph(graph, num_agents)
    if not isinstance(graph, str):  # before the bound on its Laplacian, which is 0 without edges
        check_connected(adjacency_matrix(graph, num_agents))
    rng = np.random.default_rng(scenario_seed)
    n = num_agents
    starts, goals, length, corridor = (_line_layout if n <= LINE_MAX_AGENTS else _lattice_layout)(n)
    p1 = starts + np.stack([rng.uniform(-60, 60, n), rng.uniform(0.2, 0.4, n) * length], -1)
    p2 = goals + np.stack([rng.uniform(-60, 60, n), -rng.uniform(0.2, 0.4, n) * length], -1)
    ctrl = np.stack([starts, p1, p2, goals], axis=1)
    victim = rng.integers(n)
    s_att = rng.uniform(0.3, 0.7)
    if corridor is not None:
        s_att = _crossing(ctrl[victim], corridor[0] + s_att * (corridor[1] - corridor[0]))
    offset = rng.uniform(-10.0, 10.0, 2)
    attacker = bezier.point(ctrl[victim], s_att) + offset
    first = _draw_spoofer(rng, attacker, ramp_probability)
    _draw_threat(rng, first, attacker_speed_max, laws, route_legs)
    extra = []
    for _ in range(int(rng.integers(low, high + 1)) - 1 if high > 1 else 0):  # drawn last: one spoofer unchanged
        victim = rng.integers(n)
        s_att = rng.uniform(0.3, 0.7)
        if corridor is not None:
            s_att = _crossing(ctrl[victim], corridor[0] + s_att * (corridor[1] - corridor[0]))
        centre = bezier.point(ctrl[victim], s_att) + rng.uniform(-10.0, 10.0, 2)
        spoofer = _draw_spoofer(rng, centre, ramp_probability)
        _draw_threat(rng, spoofer, attacker_speed_max, laws, route_legs)
        extra.append(spoofer)

    v_max, dt = _setting(overrides, "v_max"), _setting(overrides, "dt")
    peak = _peak_path_speed(ctrl)
    lam = _laplacian_bound(graph, n)
    settings = dict(
        name=f"random-{scenario_seed}",
        control_points=ctrl,
        graph=graph,
        **first,
        rho=float(PEAK_SPEED_FRACTION * v_max * dt / peak),
        k_s=min(_DEFAULTS.k_s, 1.0 / lam),
    )
    if high > 1:
        settings.update(spoofers=tuple(extra), max_spoofers=high)
    settings.update(overrides)
    rho = _setting(settings, "rho")
    settings.setdefault("k_e", min(_DEFAULTS.k_e, rho / STALL_ERROR_MIN))
    settings.setdefault("max_steps", int(2.0 / rho))
    k_e, k_s = _setting(settings, "k_e"), _setting(settings, "k_s")
    if rho * peak / dt > v_max * (1.0 + 1e-9):  # the tolerances absorb rounding
        raise ValueError(
            f"rho: the fastest virtual target would move at rho * max|g'| / dt = {rho * peak / dt:.3g} m/s, "
            f"above v_max = {v_max:g} m/s, and the UAVs could not keep up (the generator's rho gives "
            f"{PEAK_SPEED_FRACTION:.0%} of v_max)"
        )
    if rho / k_e < STALL_ERROR_MIN * (1.0 - 1e-9):
        raise ValueError(
            f"k_e: rho / k_e = {rho / k_e:.3g} m is below the paper preset's {STALL_ERROR_MIN:.1f} m: a virtual "
            "target stops (z = 0) once its UAV's tracking error exceeds rho / k_e, so the mission would stall as "
            "with paper_literal; leave k_e out and the generator picks min(5e-5, rho / 13.3 m)"
        )
    if k_s * lam >= 2.0:
        graph_name = graph if isinstance(graph, str) else "given"
        raise ValueError(
            f"k_s: k_s * lambda_max = {k_s * lam:.3g} >= 2 on the {graph_name} graph of {n} UAVs (lambda_max the "
            "largest eigenvalue of its Laplacian, or a bound): the consensus step s_i -= k_s sum_j (s_i - s_j) "
            "diverges; leave k_s out and the generator picks min(0.02, 1 / lambda_max)"
        )
    return replace_settings(ScenarioConfig(), settings)
