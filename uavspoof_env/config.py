"""Scenario settings: one frozen, validated dataclass; the paper presets; a seeded random generator.

A bad setting raises when the settings are made, naming the field and the value: ``TypeError``
when it is not of the field's kind (a string, ``None`` or a bool where a number goes, strings in an
array), ``ValueError`` when it is of the right kind but not allowed (out of bounds, not finite, not
an integer, the wrong shape). An unknown keyword raises ``TypeError``. Numbers may be Python or
numpy scalars; they are stored as Python ``float``/``int``/``bool``. Every number has a bound
(:data:`BOUNDS` and the constants below it), generous for any real mission and tight enough that
every quantity the world computes stays finite, float32 observations included, for
:data:`MAX_STEPS` steps (README, "Scenarios and settings"). Presets:

- ``paper``: the calibrated default that closes the loop (README, "Numbers that differ from the
  paper", lists every change and why).
- ``paper_literal``: exactly the printed numbers. With them the virtual targets stall
  (``rho / k_e = 0.167 m`` is below the estimate noise), see the README.
- ``random``: :func:`random_scenario` with ``scenario_seed`` and ``num_agents``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import numbers
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from uavspoof_env.core import bezier
from uavspoof_env.core.consensus import GRAPHS, adjacency_matrix, is_connected
from uavspoof_env.core.escape import ESCAPE_TESTS

PAPER_CONTROL_POINTS = (  # Table 1
    ((0.0, 0.0), (100.0, 100.0), (10.0, 300.0), (190.0, 400.0)),
    ((200.0, 0.0), (100.0, 100.0), (250.0, 200.0), (200.0, 400.0)),
    ((400.0, 0.0), (450.0, 150.0), (300.0, 300.0), (210.0, 400.0)),
)
COORDINATION_MODES = ("policy", "env")
# what World.set_mission loads per env; every other setting is compiled for all of a world's envs
MISSION_FIELDS = (
    "name",
    "control_points",
    "attacker",
    "r_effect",
    "known_zone_margin",
    "bias",
    "bias_ramp_time",
    "rho",
    "max_steps",
)

# --- bounds ------------------------------------------------------------------------------------------
# Why these suffice (README, "Scenarios and settings"): over MAX_STEPS steps of dt <= 10 s the
# GPS-denied covariance grows to at most dt^2 (q_v + sigma_I) k^3 ~ 1e32, the CUSUM to at most
# k |2 d|^2 / sigma_G ~ 1e35 and positions to ~1e16 m, all below float32's 3.4e38.
LENGTH_MAX = 1e7  # m: |coordinates| (paths, attacker), |bias| per axis, radii, zeta (Earth's radius: 6.4e6)
VARIANCE_MIN, VARIANCE_MAX = 1e-12, 1e6  # per-step variances on the diagonals (std 1 um to 1 km)
MAX_STEPS = 10**8  # steps per episode (116 days at dt = 0.1 s)
MAX_AGENTS = 10_000  # UAVs per mission: the dense n x n adjacency then takes 800 MB
REWARD_WEIGHT_MAX = 1e6
MAX_BATCH_UAVS = 10**7  # n_worlds * num_agents in a vector env (about 1.7 KB of memory a UAV)
SEED_MAX = 2**64  # scenario seeds in [0, SEED_MAX)
# scalar settings: (low, high, ends, unit); ends "[]" both included, "(]" the low end excluded
BOUNDS: dict[str, tuple[float, float, str, str]] = {
    "dt": (1e-4, 10.0, "[]", "s"),
    "v_max": (1e-6, 1e3, "[]", "m/s"),
    "u_max": (1e-6, 1e3, "[]", "m/s^2"),  # from below: the effort term divides by u_max^2
    "r_effect": (0.0, LENGTH_MAX, "[]", "m"),
    "known_zone_margin": (0.0, LENGTH_MAX, "[]", "m"),
    "arrival_radius": (0.0, LENGTH_MAX, "(]", "m"),
    "bias_ramp_time": (0.0, MAX_STEPS * 10.0, "[]", "s"),
    "alpha": (0.0, 1.0, "()", ""),
    "delta": (0.0, 1.0, "()", ""),
    "rho": (1e-7, 1.0, "[]", "per step"),  # s lives in [0, 1]; the progress reward divides by rho
    "k_e": (0.0, 1.0, "(]", "1/m"),
    "k_s": (0.0, 1.0, "(]", ""),  # k_s lambda_max < 2 needs k_s < 1 on any connected graph of 2+ UAVs
    "z_max": (1e-9, 1.0, "[]", "per step"),  # from below: policies divide z by it
}


def _show(value: Any, limit: int = 80) -> str:
    """``repr`` of a bad value for an error message, cut short (a 1,000-UAV array is long)."""
    r = repr(value)
    return r if len(r) <= limit else r[: limit - 3] + "..."


def is_number(v: Any) -> bool:
    """A real Python or numpy number; bools (``True``, ``np.True_``) and ``np.timedelta64`` (an
    integer to numpy) are not numbers here."""
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_, np.timedelta64))


def check_real(name: str, v: Any, low: float, high: float, ends: str = "[]", unit: str = "") -> float:
    """``v`` as a float, checked against ``low``/``high`` (``ends`` as in :data:`BOUNDS`).
    Compared before conversion, so a huge int is refused, never an ``OverflowError``."""
    if not is_number(v):
        raise TypeError(f"{name}: expected a real number, got {_show(v)}")
    x = v.item() if isinstance(v, np.generic) else v  # exact; numpy would cast the bounds to float16
    above = x > low if ends[0] == "(" else x >= low
    below = x < high if ends[1] == ")" else x <= high
    if not (above and below):  # NaN fails both
        unit = f" {unit}" if unit else ""
        raise ValueError(f"{name}: must be a number in {ends[0]}{low:g}, {high:g}{ends[1]}{unit}, got {_show(v)}")
    return float(x)


def check_setting(name: str, v: Any) -> float:
    """A scalar setting checked against its :data:`BOUNDS`."""
    return check_real(name, v, *BOUNDS[name])


def check_int(name: str, v: Any, low: int, high: int, why: str = "") -> int:
    """``v`` as an int in ``[low, high]`` (``why`` explains the bounds); a non-integral number is
    a ``ValueError``."""
    if not is_number(v):
        raise TypeError(f"{name}: expected an int, got {_show(v)}")
    if not isinstance(v, numbers.Integral):
        raise ValueError(f"{name}: must be an int, got {_show(v)}")
    if not low <= v <= high:
        raise ValueError(f"{name}: must be an int in [{low}, {high:,}]{why}, got {_show(v)}")
    return int(v)


def check_bool(name: str, v: Any) -> bool:
    if not isinstance(v, (bool, np.bool_)):
        raise TypeError(f"{name}: expected a bool, got {_show(v)}")
    return bool(v)


def check_choice(name: str, v: Any, options: tuple[str, ...]) -> str:
    if not isinstance(v, str):
        raise TypeError(f"{name}: expected one of {options}, got {_show(v)}")
    if v not in options:
        raise ValueError(f"{name}: must be one of {options}, got {v!r}")
    return str(v)


def check_real_array(name: str, value: Any, bound: float | None = None) -> np.ndarray:
    """``value`` as a float array: real numbers only (no strings, bools, objects or complex), finite,
    each within ``[-bound, bound]`` when given."""
    try:
        a = np.asarray(value)
    except (ValueError, TypeError) as err:  # ragged nesting
        raise ValueError(f"{name}: expected an array of numbers, got {_show(value)} ({err})") from None
    if a.dtype.kind not in "iuf":
        raise TypeError(f"{name}: expected real numbers, got {_show(value)}")
    a = a.astype(float)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: must be finite, got {_show(value)}")
    if bound is not None and a.size and np.abs(a).max() > bound:
        raise ValueError(f"{name}: every entry must be within +-{bound:g}, got {_show(value)}")
    return a


def check_n_worlds(n_worlds: Any, num_agents: int) -> int:
    """``n_worlds`` of a vector env of ``num_agents``-UAV missions: an int, at most
    :data:`MAX_BATCH_UAVS` UAVs in all (a clear error, not numpy's ``MemoryError``)."""
    high = max(1, MAX_BATCH_UAVS // num_agents)
    return check_int("n_worlds", n_worlds, 1, high, f" ({MAX_BATCH_UAVS:,} UAVs in all at most, {num_agents} a world)")


def _covariance(value: Any, n: int, name: str, low: float) -> tuple:
    """A covariance given as a diagonal (n,) or a diagonal (n, n) matrix, as nested tuples; each
    variance in ``[low, VARIANCE_MAX]``."""
    a = check_real_array(name, value)
    if a.shape == (n,):
        a = np.diag(a)
    if a.shape != (n, n):
        raise ValueError(f"{name}: expected a diagonal of length {n} or an {n}x{n} matrix, got shape {a.shape}")
    if np.count_nonzero(a - np.diag(np.diag(a))):
        # the on-board filter runs per axis in closed form (core.estimator): no coupling
        raise ValueError(f"{name}: must be diagonal (the filter runs per axis), got {a.tolist()}")
    var = np.diag(a)
    if var.min() < low or var.max() > VARIANCE_MAX:
        kind = "positive definite" if low > 0 else "positive semi-definite"
        raise ValueError(f"{name}: must be {kind}, its variances in [{low:g}, {VARIANCE_MAX:g}], got {var.tolist()}")
    return tuple(map(tuple, a.tolist()))


def _graph(graph: Any, n: int) -> Any:
    """A graph name, or an ``n x n`` adjacency of numbers or bools (strings are refused)."""
    if isinstance(graph, str):
        if graph not in GRAPHS:
            raise ValueError(f"graph: must be one of {GRAPHS} or an adjacency matrix, got {graph!r}")
        return graph
    try:
        a = np.asarray(graph)
    except (ValueError, TypeError):
        a = np.asarray(None)
    if a.dtype.kind not in "biuf":
        raise TypeError(f"graph: expected one of {GRAPHS} or a 0/1 adjacency matrix of numbers ({n}x{n}), got {_show(graph)}")
    return a


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the reward (env card, "Reward"), each in ``[0, REWARD_WEIGHT_MAX]``."""

    track: float = 0.01  # per metre of true tracking error ||g_i(s_i) - r_i||
    coord: float = 10.0  # per unit of |sum_j a_ij (s_i - s_j)|
    progress: float = 1.0  # per unit of min(s_{k+1} - s_k, rho) / rho: actual progress, capped at the reference rate
    effort: float = 0.01  # per unit of (||u_i|| / u_max)^2
    arrival: float = 10.0  # once, to every agent, when the last UAV arrives

    def __post_init__(self):
        for f in dataclasses.fields(self):
            name = f"reward.{f.name}"
            object.__setattr__(self, f.name, check_real(name, getattr(self, f.name), 0.0, REWARD_WEIGHT_MAX))


@dataclass(frozen=True)
class ScenarioConfig:
    """Everything that defines a mission. Units SI; steps of ``dt`` seconds."""

    name: str = "custom"
    control_points: tuple = PAPER_CONTROL_POINTS  # (N, 4, 2): Bezier P^(0..3) per UAV
    dt: float = 0.1
    v_max: float = 5.0
    u_max: float = 2.0
    Sigma_w: Any = (1e-4, 1e-4, 2.5e-3, 2.5e-3)  # process noise: a diagonal (or a diagonal 4x4 matrix)
    Sigma_G: Any = (1.0, 1.0)  # GPS noise
    Sigma_I: Any = (0.01, 0.01)  # IMU noise
    P0: Any = (1.0, 1.0, 0.1, 0.1)  # initial estimate covariance
    graph: Any = "complete"  # "complete" | "ring" | "line" | NxN adjacency
    attacker: tuple = (200.0, 200.0)  # x^a
    r_effect: float = 30.0
    bias: tuple = (10.0, 10.0)  # d
    bias_ramp_time: float = 0.0  # s; 0 = the paper's constant bias, > 0 = linear ramp to `bias`
    alpha: float = 0.01
    delta: float = 0.15
    zeta: tuple = (10.0, 10.0)  # tolerable error; length 2 (position test) or 4 (full test)
    escape_test: str = "position"
    rho: float = 1.0 / 1500.0
    k_e: float = 5e-5
    k_s: float = 0.02
    z_max: float | None = None  # top of the coordination action; None = 3 rho
    deny_gps_in_known_zone: bool = True  # monitor: no GPS fusion while x_hat is in the known zone
    known_zone_margin: float = 10.0  # m added to r_effect for that test (the ESC's margin)
    coordination: str = "policy"  # "policy": actions carry z_i; "env": the env applies Eq. (5)
    arrival_radius: float = 5.0
    max_steps: int = 3000
    reward: RewardWeights = field(default_factory=RewardWeights)

    def __post_init__(self):
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731  (frozen)
        if not isinstance(self.name, str):
            raise TypeError(f"name: expected a str, got {_show(self.name)}")
        ctrl = check_real_array("control_points", self.control_points, LENGTH_MAX)
        if ctrl.ndim != 3 or ctrl.shape[1:] != (4, 2) or not 1 <= ctrl.shape[0] <= MAX_AGENTS:
            raise ValueError(f"control_points: expected shape (N, 4, 2) with N in [1, {MAX_AGENTS:,}], got {ctrl.shape}")
        set_("control_points", tuple(tuple(map(tuple, c)) for c in ctrl.tolist()))
        for name in BOUNDS:
            if name != "z_max":
                set_(name, check_setting(name, getattr(self, name)))
        if self.z_max is not None:
            set_("z_max", check_setting("z_max", self.z_max))
        set_("max_steps", check_int("max_steps", self.max_steps, 1, MAX_STEPS))
        set_("deny_gps_in_known_zone", check_bool("deny_gps_in_known_zone", self.deny_gps_in_known_zone))
        set_("escape_test", check_choice("escape_test", self.escape_test, ESCAPE_TESTS))
        set_("coordination", check_choice("coordination", self.coordination, COORDINATION_MODES))
        for name in ("attacker", "bias"):
            a = check_real_array(name, getattr(self, name), LENGTH_MAX)
            if a.shape != (2,):
                raise ValueError(f"{name}: expected 2 numbers, got {_show(getattr(self, name))}")
            set_(name, tuple(a.tolist()))
        zeta = check_real_array("zeta", self.zeta, LENGTH_MAX)
        want = 2 if self.escape_test == "position" else 4
        if zeta.shape != (want,) or not np.all(zeta > 0):
            raise ValueError(
                f"zeta: expected {want} positive numbers for escape_test={self.escape_test!r}, got {_show(self.zeta)}"
            )
        set_("zeta", tuple(zeta.tolist()))
        for name, n, low in (
            ("Sigma_w", 4, 0.0),
            ("Sigma_G", 2, VARIANCE_MIN),
            ("Sigma_I", 2, VARIANCE_MIN),
            ("P0", 4, VARIANCE_MIN),
        ):
            set_(name, _covariance(getattr(self, name), n, name, low))
        set_("graph", _graph(self.graph, self.num_agents))
        adj = self.adjacency
        if self.num_agents > 1 and not is_connected(adj):
            raise ValueError("graph: the communication graph must be connected")
        if not isinstance(self.graph, str):
            set_("graph", tuple(map(tuple, adj.astype(int).tolist())))
        if isinstance(self.reward, dict):
            valid = [f.name for f in dataclasses.fields(RewardWeights)]
            unknown = sorted(set(self.reward) - set(valid), key=str)
            if unknown:
                raise TypeError(f"reward got an unexpected keyword argument {unknown[0]!r}; valid reward weights: {valid}")
            set_("reward", RewardWeights(**self.reward))
        elif not isinstance(self.reward, RewardWeights):
            raise TypeError(f"reward: expected RewardWeights or a dict of weights, got {_show(self.reward)}")

    # derived quantities -------------------------------------------------------------------------
    @property
    def num_agents(self) -> int:
        return len(self.control_points)

    @property
    def z_top(self) -> float:
        return 3.0 * self.rho if self.z_max is None else float(self.z_max)

    @property
    def Sigma_y(self) -> np.ndarray:
        """``blockdiag(Sigma_G, Sigma_I)``, the stacked measurement noise of Eq. (7)."""
        z = np.zeros((2, 2))
        return np.block([[self.array("Sigma_G"), z], [z, self.array("Sigma_I")]])

    @functools.cached_property
    def adjacency(self) -> np.ndarray:
        """The communication graph as a dense 0/1 matrix (read-only; computed once per config)."""
        a = adjacency_matrix(self.graph if isinstance(self.graph, str) else np.asarray(self.graph), self.num_agents)
        a.flags.writeable = False
        return a

    @functools.cached_property
    def max_degree(self) -> int:
        """Neighbour slots of the observation: the graph's maximum degree (``N - 1`` when complete)."""
        return int(self.adjacency.sum(axis=1).max(initial=0))

    def array(self, name: str) -> np.ndarray:
        """A field as a float array (covariances as full matrices)."""
        return np.asarray(getattr(self, name), dtype=float)

    def replace(self, **overrides) -> "ScenarioConfig":
        return _replace(self, overrides)

    def world_differences(self, world: "ScenarioConfig") -> list[str]:
        """This mission's settings that a :class:`~uavspoof_env.world.World` built from ``world``
        compiles for all its envs and that differ from ``world``'s, as ``"field: value (world's
        value)"``: every field but :data:`MISSION_FIELDS` and those its coordination mode does not
        use (``k_e``, ``k_s`` in ``"policy"``, ``z_max`` in ``"env"``); graphs compare as adjacency."""
        unused = ("z_max",) if world.coordination == "env" else ("k_e", "k_s")
        out = []
        for f in dataclasses.fields(self):
            mine, theirs = getattr(self, f.name), getattr(world, f.name)
            if f.name in MISSION_FIELDS or f.name in unused or mine == theirs:
                continue
            if f.name == "graph" and np.array_equal(self.adjacency, world.adjacency):
                continue
            out.append(f"{f.name}: {_show(mine, 60)} ({_show(theirs, 60)})")
        return out


def _replace(cfg: ScenarioConfig, overrides: dict) -> ScenarioConfig:
    names = {f.name for f in dataclasses.fields(ScenarioConfig)}
    unknown = sorted(set(overrides) - names)
    if unknown:
        # Python's own wording, which clients such as TorchRL's GymEnv recognise (they retry without it)
        raise TypeError(f"ScenarioConfig got an unexpected keyword argument {unknown[0]!r}; valid settings: {sorted(names)}")
    return dataclasses.replace(cfg, **overrides)


PRESETS: dict[str, dict[str, Any]] = {
    # Calibrated so the loop closes; every change from the printed values is in the README.
    "paper": dict(name="paper"),
    # The printed numbers (Sec. Simulation): Sigma_w = 0.1 I, rho = 1/1200, k_e = 0.005.
    "paper_literal": dict(
        name="paper_literal",
        Sigma_w=(0.1, 0.1, 0.1, 0.1),
        rho=1.0 / 1200.0,
        k_e=0.005,
        k_s=0.005,
        deny_gps_in_known_zone=False,  # the paper's monitor: GPS fused whenever the alarm is down
    ),
}


# --- the random generator ---------------------------------------------------------------------------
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


def _setting(settings: dict, name: str) -> float:
    """A scalar setting of the generator's mission (an override, else the default), checked."""
    return check_setting(name, settings.get(name, getattr(_DEFAULTS, name)))


def random_scenario(
    scenario_seed: int = 0,
    num_agents: int = 3,
    graph: Any = "complete",
    ramp_probability: float = 0.3,
    **overrides,
) -> ScenarioConfig:
    """A seeded random mission: ``num_agents`` (2 to 1,000) cubic Bezier paths flown north and a
    spoofer on one of them (radius 15-70 m, bias 5-20 m, constant or ramping in
    ``ramp_probability`` of missions). Any ``ScenarioConfig`` field is an override.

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
    graph = _graph(graph, num_agents)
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
    r_effect = float(rng.uniform(15.0, 70.0))
    angle = rng.uniform(0, 2 * np.pi)
    bias = rng.uniform(5.0, 20.0) * np.array([np.cos(angle), np.sin(angle)])
    ramp = float(rng.uniform(5.0, 20.0)) if rng.uniform() < ramp_probability else 0.0

    v_max, dt = _setting(overrides, "v_max"), _setting(overrides, "dt")
    peak = _peak_path_speed(ctrl)
    lam = _laplacian_bound(graph, n)
    settings = dict(
        name=f"random-{scenario_seed}",
        control_points=ctrl,
        graph=graph,
        attacker=tuple(attacker),
        r_effect=r_effect,
        bias=tuple(bias),
        bias_ramp_time=ramp,
        rho=float(PEAK_SPEED_FRACTION * v_max * dt / peak),
        k_s=min(_DEFAULTS.k_s, 1.0 / lam),
    )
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
    return _replace(ScenarioConfig(), settings)


def load_toml(path: str | Path, _chain: tuple[Path, ...] = ()) -> ScenarioConfig:
    """A scenario file (UTF-8, a byte-order mark allowed): ``base`` then any settings, a
    ``[reward]`` table too. ``base`` is a preset name (default ``"paper"``) or another ``.toml``
    file, a relative path read from this file's directory (not the working directory). A bad
    setting's error starts with the file that holds it; a chain of bases that comes back to a file
    raises ``ValueError`` showing the chain."""
    path = Path(path)
    here = path.resolve()
    if here in _chain:
        raise ValueError(f"base: the chain of base files loops: {' -> '.join(map(str, (*_chain, here)))}")
    try:
        data = tomllib.loads(path.read_bytes().decode("utf-8-sig"))
    except UnicodeDecodeError as err:
        raise ValueError(f"{path}: not UTF-8 text: {err}") from None
    except tomllib.TOMLDecodeError as err:
        raise ValueError(f"{path}: invalid TOML: {err}") from None
    base = data.pop("base", "paper")
    if not isinstance(base, str):
        raise TypeError(f"{path}: base: expected a preset name or a .toml path, got {_show(base)}")
    if base.endswith(".toml"):
        base_file = path.parent / base
        if not base_file.is_file():
            raise ValueError(
                f"{path}: base: no file {str(base_file.resolve())!r} (a relative base is read from the file's directory)"
            )
        base = load_toml(base_file, (*_chain, here))  # its errors name that file
    try:
        return make_scenario(base, **data)
    except (ValueError, TypeError) as err:
        raise (TypeError if isinstance(err, TypeError) else ValueError)(f"{path}: {err}") from err


def make_scenario(scenario: str | Path | ScenarioConfig = "paper", **overrides) -> ScenarioConfig:
    """Resolve a preset name, a ``.toml`` path or a config, then apply keyword overrides.

    ``num_agents`` and ``scenario_seed`` go to the random generator; for the fixed presets
    ``num_agents`` must match their number of paths.
    """
    if isinstance(scenario, ScenarioConfig):
        cfg = scenario
    elif not isinstance(scenario, (str, Path)):
        raise TypeError(f"scenario: expected a preset name, a .toml path or a ScenarioConfig, got {_show(scenario)}")
    elif str(scenario).endswith(".toml"):
        cfg = load_toml(scenario)
    elif scenario == "random":
        keys = ("scenario_seed", "num_agents", "ramp_probability")
        gen = {k: overrides.pop(k) for k in keys if k in overrides}
        if "graph" in overrides:
            gen["graph"] = overrides.pop("graph")
        return random_scenario(**gen, **overrides)
    elif scenario in PRESETS:
        cfg = ScenarioConfig(**PRESETS[scenario])
    else:
        raise ValueError(f"scenario: unknown scenario {scenario!r}; presets {sorted(PRESETS) + ['random']} or a .toml file")
    n = overrides.pop("num_agents", None)
    if n is not None and check_int("num_agents", n, 1, MAX_AGENTS) != cfg.num_agents:
        raise ValueError(
            f"num_agents: scenario {cfg.name!r} has {cfg.num_agents} paths, got num_agents={n!r} "
            "(use scenario='random' for other team sizes)"
        )
    if "scenario_seed" in overrides:
        raise TypeError("scenario_seed only applies to scenario='random'")
    return _replace(cfg, overrides) if overrides else cfg
