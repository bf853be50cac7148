"""The mission's settings: one frozen, validated dataclass (:class:`ScenarioConfig`, with its
:class:`RewardWeights`), declared by a table (:data:`SETTINGS`, :data:`REWARD_SETTINGS`) of every
setting's type, default, allowed values, unit and meaning. ``__post_init__`` checks each setting by
its table entry, and :func:`~uavspoof_env.config.reference.settings_markdown` prints the same
entries, so the reference cannot drift from what is enforced.

A bad setting raises when the settings are made, naming the field and the value (the kinds of
error: :mod:`uavspoof_env.config.validation`). An unknown keyword raises ``TypeError``. Numbers may
be Python or numpy scalars; they are stored as Python ``float``/``int``/``bool``. Every number has
a bound (:data:`BOUNDS` and the constants below), generous for any real mission and tight enough
that every quantity the world computes stays finite, float32 observations included, for
:data:`MAX_STEPS` steps (docs/environment.md#settings).
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from uavspoof_env.config.validation import (
    Choice,
    Covariance,
    Flag,
    Graph,
    Integer,
    Paths,
    Point,
    Real,
    Setting,
    Text,
    Tolerance,
    Waypoints,
    check_bool,
    check_int,
    check_real,
    show_value,
)
from uavspoof_env.core.consensus import adjacency_matrix
from uavspoof_env.core.escape import ESCAPE_TESTS
from uavspoof_env.core.spoofer import BIAS_LAWS

PAPER_CONTROL_POINTS = (  # Table 1
    ((0.0, 0.0), (100.0, 100.0), (10.0, 300.0), (190.0, 400.0)),
    ((200.0, 0.0), (100.0, 100.0), (250.0, 200.0), (200.0, 400.0)),
    ((400.0, 0.0), (450.0, 150.0), (300.0, 300.0), (210.0, 400.0)),
)
COORDINATION_MODES = ("policy", "env")
LOCATION_MODES = ("revealed", "estimated")
GPS_MONITORS = ("paper", "team")  # which monitor's alarm gates GPS (docs/decisions.md#gps-re-acquisition)
# what World.set_mission loads per env; every other setting is compiled for all of a world's envs
MISSION_FIELDS = (
    "name",
    "control_points",
    "attacker",
    "attacker_velocity",
    "attacker_waypoints",
    "r_effect",
    "known_zone_margin",
    "bias",
    "bias_ramp_time",
    "bias_law",
    "capture_point",
    "stealth_margin",
    "meaconing_delay",
    "spoofers",
    "rho",
    "max_steps",
    "z_max",
)
# the settings of one spoofer: the top-level ones are the first spoofer's, and each entry of
# `spoofers` takes them too, with a start time (docs/decisions.md#spoofer-list)
SPOOFER_KEYS = (
    "attacker",
    "attacker_velocity",
    "attacker_waypoints",
    "r_effect",
    "bias",
    "bias_ramp_time",
    "bias_law",
    "capture_point",
    "stealth_margin",
    "meaconing_delay",
)
MAX_SPOOFERS = 16  # zone slots of a world at most
MAX_WAYPOINTS = 8  # rows of attacker_waypoints at most
MEACONING_MAX_S = 30.0  # s: the longest replay delay

# --- bounds ------------------------------------------------------------------------------------------
# Why these suffice (docs/environment.md#settings): over MAX_STEPS steps of dt <= 10 s the
# GPS-denied covariance grows to at most dt^2 (q_v + sigma_I) k^3 ~ 1e32, the CUSUM to at most
# k |2 d|^2 / sigma_G ~ 1e35 and positions to ~1e16 m, all below float32's 3.4e38.
LENGTH_MAX = 1e7  # m: |coordinates| (paths, attacker), |bias| per axis, radii, zeta (Earth's radius: 6.4e6)
SPEED_MAX = 1e3  # m/s: v_max and the attacker's speed per axis (the zone then moves at most 1e12 m over MAX_STEPS)
VARIANCE_MIN, VARIANCE_MAX = 1e-12, 1e6  # per-step variances on the diagonals (std 1 um to 1 km)
MAX_STEPS = 10**8  # steps per episode (116 days at dt = 0.1 s)
MAX_AGENTS = 10_000  # UAVs per mission: the dense n x n adjacency then takes 800 MB
REWARD_WEIGHT_MAX = 1e6
MAX_BATCH_UAVS = 10**7  # n_worlds * num_agents in a vector env (about 1.7 KB of memory a UAV)
SEED_MAX = 2**64  # scenario seeds in [0, SEED_MAX)


@dataclass(frozen=True)
class Spoofer:
    """One further spoofer of a mission (an entry of ``spoofers``): the first spoofer's settings
    (:data:`SPOOFER_KEYS`, the same meaning, units and bounds) and ``start_time``, the time (s)
    from which it transmits. Normalised by the ``spoofers`` rule; ``dict(spoofer)`` gives the
    table back."""

    attacker: tuple
    attacker_velocity: tuple
    attacker_waypoints: tuple
    r_effect: float
    bias: tuple
    bias_ramp_time: float
    bias_law: str
    capture_point: tuple
    stealth_margin: float
    meaconing_delay: float
    start_time: float

    def keys(self):
        return [f.name for f in dataclasses.fields(self)]

    def __getitem__(self, key: str) -> Any:
        return getattr(self, key)


START_TIME = Setting(
    "start_time", "float", 0.0, Real(0.0, 1e9), "s", "Time from which the spoofer transmits (its zone is empty before)."
)


@dataclass(frozen=True)
class SpooferList:
    """A list of tables (a TOML ``[[spoofers]]`` array), each with ``attacker`` and any of the
    first spoofer's settings and ``start_time``; each checked by its setting's rule and named
    ``spoofers[j].<key>`` in an error. At most ``MAX_SPOOFERS - 1`` entries."""

    def check(self, s: Setting, v: Any, cfg: Any = None) -> tuple:
        if isinstance(v, (dict, str)) or not isinstance(v, (list, tuple)):
            raise TypeError(f"spoofers: expected a list of tables (TOML [[spoofers]]), got {show_value(v)}")
        if len(v) > MAX_SPOOFERS - 1:
            raise ValueError(f"spoofers: at most {MAX_SPOOFERS - 1} further spoofers, got {len(v)}")
        valid = (*SPOOFER_KEYS, "start_time")
        out = []
        for j, entry in enumerate(v):
            if isinstance(entry, Spoofer):
                entry = dict(entry)
            if not isinstance(entry, dict):
                raise TypeError(f"spoofers[{j}]: expected a table of spoofer settings, got {show_value(entry)}")
            unknown = sorted(set(entry) - set(valid), key=str)
            if unknown:
                raise TypeError(f"spoofers[{j}]: unknown setting {unknown[0]!r}; a spoofer takes {list(valid)}")
            if "attacker" not in entry:
                raise ValueError(f"spoofers[{j}].attacker: required (the centre of its zone at step 0, m)")
            values = {}
            for key in valid:
                setting = START_TIME if key == "start_time" else SETTINGS[key]
                named = dataclasses.replace(setting, name=f"spoofers[{j}].{key}")
                values[key] = named.check(entry.get(key, setting.default), cfg)
            if values["attacker_waypoints"] and any(values["attacker_velocity"]):
                raise ValueError(
                    f"spoofers[{j}].attacker_waypoints: a route needs attacker_velocity (0, 0), got {values['attacker_velocity']}"
                )
            out.append(Spoofer(**values))
        return tuple(out)

    text = f"a list of up to {MAX_SPOOFERS - 1} tables of the spoofer settings above, `attacker` required, and `start_time`"


@dataclass(frozen=True)
class ZoneSlots:
    """``None`` (one slot per spoofer of the mission) or an int in ``[1 + len(spoofers),
    MAX_SPOOFERS]`` (checked after ``spoofers``)."""

    def check(self, s: Setting, v: Any, cfg: Any) -> int | None:
        if v is None:
            return None
        need = 1 + len(cfg.spoofers)
        return check_int(s.name, v, need, MAX_SPOOFERS, f" (the mission has {need} spoofers)")

    text = f"None or an int in [1 + len(spoofers), {MAX_SPOOFERS}]"


@dataclass(frozen=True)
class NeedsRanging:
    """A bool; True only with ``ranging=True`` (checked after it): the team monitor reads the ranges."""

    def check(self, s: Setting, v: Any, cfg: Any) -> bool:
        on = check_bool(s.name, v)
        if on and not cfg.ranging:
            raise ValueError(f"{s.name}: True needs ranging=True (the monitor reads the inter-UAV ranges), got ranging=False")
        return on

    text = "True (with ranging) or False"


@dataclass(frozen=True)
class GpsMonitor:
    """``'paper'`` or ``'team'``; ``'team'`` only with ``team_monitor=True`` (checked after it)."""

    def check(self, s: Setting, v: Any, cfg: Any) -> str:
        mode = Choice(GPS_MONITORS).check(s, v, cfg)
        if mode == "team" and not cfg.team_monitor:
            raise ValueError(f"{s.name}: 'team' needs team_monitor=True (and ranging=True), got team_monitor=False")
        return mode

    text = "'paper', or 'team' (with team_monitor)"


@dataclass(frozen=True)
class Reacquire:
    """An int of steps, 0 (off) or more; above 0 only with ``gps_monitor='paper'`` (checked after it):
    the team monitor's verdict has its own window (``team_window``)."""

    def check(self, s: Setting, v: Any, cfg: Any) -> int:
        steps = Integer(0, 100_000).check(s, v, cfg)
        if steps > 0 and cfg.gps_monitor != "paper":
            raise ValueError(
                f"{s.name}: {steps} needs gps_monitor='paper' (the team monitor's verdict is re-acquired after "
                f"team_window steps), got gps_monitor={cfg.gps_monitor!r}"
            )
        return steps

    text = "an int in [0, 100000]; above 0 only with gps_monitor='paper'"


# the rule of the reward field (the other rules: validation)
@dataclass(frozen=True)
class Weights:
    """:class:`RewardWeights`, or a dict of some of its weights (the others keep their defaults)."""

    def check(self, s: Setting, v: Any, cfg: Any = None) -> RewardWeights:
        if isinstance(v, dict):
            valid = [f.name for f in dataclasses.fields(RewardWeights)]
            unknown = sorted(set(v) - set(valid), key=str)
            if unknown:
                raise TypeError(f"reward got an unexpected keyword argument {unknown[0]!r}; valid reward weights: {valid}")
            return RewardWeights(**v)
        if not isinstance(v, RewardWeights):
            raise TypeError(f"reward: expected RewardWeights or a dict of weights, got {show_value(v)}")
        return v

    text = "RewardWeights, or a dict (a TOML `[reward]` table) of the `reward.*` weights below"


def _table(*settings: Setting) -> dict[str, Setting]:
    return {s.field: s for s in settings}


def _default(table: dict[str, Setting], name: str) -> Any:
    return table[name].default


# --- the tables, and the dataclasses whose fields (in their public order) take defaults and checks from them
# The reward (env card, "Reward"). A weight's unit is left empty: its error message has none.
REWARD_SETTINGS: dict[str, Setting] = _table(
    Setting(
        "reward.track", "float", 0.01, Real(0.0, REWARD_WEIGHT_MAX), "", "Per metre of true tracking error norm(g_i(s_i) - r_i)."
    ),
    Setting("reward.coord", "float", 10.0, Real(0.0, REWARD_WEIGHT_MAX), "", "Per unit of abs(sum_j a_ij (s_i - s_j))."),
    Setting(
        "reward.progress",
        "float",
        1.0,
        Real(0.0, REWARD_WEIGHT_MAX),
        "",
        "Per unit of min(s_(k+1) - s_k, rho) / rho: actual progress, capped at the reference rate.",
    ),
    Setting("reward.effort", "float", 0.01, Real(0.0, REWARD_WEIGHT_MAX), "", "Per unit of (norm(u_i) / u_max)^2."),
    Setting(
        "reward.arrival", "float", 10.0, Real(0.0, REWARD_WEIGHT_MAX), "", "Once, to every agent, when the last UAV arrives."
    ),
)


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the reward (env card, "Reward"), each in ``[0, REWARD_WEIGHT_MAX]``; what each
    weighs: :data:`REWARD_SETTINGS`."""

    track: float = _default(REWARD_SETTINGS, "track")
    coord: float = _default(REWARD_SETTINGS, "coord")
    progress: float = _default(REWARD_SETTINGS, "progress")
    effort: float = _default(REWARD_SETTINGS, "effort")
    arrival: float = _default(REWARD_SETTINGS, "arrival")

    def __post_init__(self):
        for name, s in REWARD_SETTINGS.items():
            object.__setattr__(self, name, s.check(getattr(self, name)))


# The mission, in the order __post_init__ checks it: a mission with several bad settings names the
# first. A check may read the settings before it (zeta: escape_test; graph: control_points).
SETTINGS: dict[str, Setting] = _table(
    Setting("name", "str", "custom", Text(), "", "Label of the mission (`random-<seed>` for a random one)."),
    Setting(
        "control_points",
        "array (N, 4, 2)",
        PAPER_CONTROL_POINTS,
        Paths(LENGTH_MAX, MAX_AGENTS),
        "m",
        "Cubic Bezier control points P^(0..3) of each UAV's path; N is the number of UAVs.",
        "the paper's 3 paths (Table 1)",
    ),
    Setting("dt", "float", 0.1, Real(1e-4, 10.0), "s", "Length of a step."),
    Setting("v_max", "float", 5.0, Real(1e-6, 1e3), "m/s", "Speed limit of every UAV."),
    Setting("u_max", "float", 2.0, Real(1e-6, 1e3), "m/s^2", "Acceleration limit; the effort reward divides by u_max^2."),
    Setting("r_effect", "float", 30.0, Real(0.0, LENGTH_MAX), "m", "Radius of the spoofer's zone around `attacker`."),
    Setting(
        "known_zone_margin",
        "float",
        10.0,
        Real(0.0, LENGTH_MAX),
        "m",
        "Added to r_effect for the monitor's known-zone test (the ESC's margin).",
    ),
    Setting(
        "attacker_location",
        "str",
        "revealed",
        Choice(LOCATION_MODES),
        "",
        "`'revealed'`: a zone's centre is known from its detection (the paper's); `'estimated'`: from the received "
        "signal strength the team pools (docs/decisions.md#estimated-location), the radius widened by twice its std.",
    ),
    Setting(
        "rss_shadowing",
        "float",
        4.0,
        Real(0.0, 20.0),
        "dB",
        "Standard deviation of the log-normal shadowing on each signal-strength reading (estimated location).",
    ),
    Setting(
        "path_loss_exponent",
        "float",
        2.0,
        Real(1.0, 6.0),
        "",
        "n of the log-distance path loss P = P_0 - 10 n log10(d) (2: free space, Friis; estimated location).",
    ),
    Setting(
        "rss_range",
        "float",
        8.0,
        Real(1.0, 100.0),
        "",
        "UAVs within this many r_effect of a transmitting spoofer read its signal strength (estimated location): a "
        "signal is heard far beyond the range where it captures a receiver.",
    ),
    # inter-UAV ranging (docs/environment.md#inter-uav-ranging), off in the paper
    Setting(
        "ranging",
        "bool",
        False,
        Flag(),
        "",
        "Each UAV measures its range to each neighbour on the communication graph (UWB two-way ranging, which the "
        "spoofer does not touch) and receives their broadcast GPS readings; adds the observation's ranging fields.",
    ),
    Setting(
        "range_noise",
        "float",
        0.1,
        Real(0.0, 10.0),
        "m",
        "Standard deviation of each range measurement (ranging): a UWB radio's, about 0.1 m line of sight.",
    ),
    Setting("range_max", "float", 300.0, Real(0.0, LENGTH_MAX, "(]"), "m", "Links longer than this measure nothing (ranging)."),
    Setting(
        "range_drop",
        "float",
        0.0,
        Real(0.0, 1.0, "[)"),
        "",
        "Probability that a link's exchange (range and broadcast GPS) is lost in a control period (ranging).",
    ),
    # the team monitor over the ranges (docs/decisions.md#team-monitor-statistic), off in the paper
    Setting(
        "team_monitor",
        "bool",
        False,
        NeedsRanging(),
        "",
        "Run the team monitor over the ranges (needs ranging): each UAV's statistic over its links, its CUSUM, and "
        "which UAVs the links isolate as spoofed; adds the observation's team fields. GPS trust stays the paper's.",
    ),
    Setting(
        "team_false_alarms",
        "float",
        0.2,
        Real(1e-6, 1e4),
        "per UAV-hour",
        "False-alarm budget of each UAV's CUSUM and of each link's test (team monitor): sets their thresholds. The "
        "verdict needs a pattern of links and errs far less often (docs/decisions.md#team-monitor-threshold).",
    ),
    Setting(
        "team_allowance", "float", 1.0, Real(0.0, 100.0, "(]"), "", "Allowance a of the team CUSUMs, S = max(0, S + T - df - a)."
    ),
    Setting(
        "team_window",
        "int",
        20,
        Integer(1, 100_000),
        "steps",
        "A link stays inconsistent this many steps after its test alarms (team monitor's isolation).",
    ),
    Setting(
        "gps_monitor",
        "str",
        "paper",
        GpsMonitor(),
        "",
        "Whose alarm gates GPS, reveals the zone and starts the escape: `'paper'` (its CUSUM, Eq. (12)) or `'team'` "
        "(the team monitor's verdict spoofed or ambiguous, a reading it rejects taken back out of the estimate; GPS trusted again "
        "once the links agree for team_window steps outside every known zone, judged by the estimate or by a reading the "
        "links have cleared).",
    ),
    Setting(
        "reacquire_window",
        "int",
        0,
        Reacquire(),
        "steps",
        "With the paper's monitor: an alarm that stays up this many steps while each GPS reading agrees with the "
        "GPS-only estimate (Est. 1's innovation test at alpha) and the reading and the estimate are outside every known "
        "zone hands GPS back: the estimate fuses the reading and the CUSUM restarts. 0: never, the paper "
        "(docs/decisions.md#gps-re-acquisition).",
    ),
    Setting(
        "arrival_radius",
        "float",
        5.0,
        Real(0.0, LENGTH_MAX, "(]"),
        "m",
        "A UAV has arrived when s_i = 1 and it is this close to its goal g_i(1).",
    ),
    Setting(
        "bias_ramp_time",
        "float",
        0.0,
        Real(0.0, MAX_STEPS * 10.0),
        "s",
        "0: the paper's constant bias; above 0: the bias ramps linearly up to `bias` over this time.",
    ),
    # alpha, zeta, escape_test: the paper gives none (docs/decisions.md#escape-time)
    Setting(
        "alpha",
        "float",
        0.01,
        Real(0.0, 1.0, "()"),
        "",
        "Significance of the chi-square tests: the CUSUM threshold chi2_2(alpha) / (1 - delta) and the escape time.",
    ),
    Setting("delta", "float", 0.15, Real(0.0, 1.0, "()"), "", "Forgetting factor of the CUSUM, S_k = delta S_(k-1) + statistic."),
    # s lives in [0, 1]; the progress reward divides by rho
    Setting("rho", "float", 1.0 / 1500.0, Real(1e-7, 1.0), "per step", "Reference progress of the virtual targets along s."),
    Setting(
        "k_e",
        "float",
        5e-5,
        Real(0.0, 1.0, "(]"),
        "1/m",
        "Tracking-error gain of Eq. (5): a target stops once its UAV's tracking error reaches rho / k_e.",
    ),
    # k_s lambda_max < 2 needs k_s < 1 on any connected graph of 2+ UAVs
    Setting("k_s", "float", 0.02, Real(0.0, 1.0, "(]"), "", "Consensus gain of Eq. (5)."),
    # from below: policies divide z by it
    Setting(
        "z_max",
        "float or None",
        None,
        Real(1e-9, 1.0, optional=True),
        "per step",
        "Top of the coordination action z_i; None: 3 rho.",
    ),
    Setting("max_steps", "int", 3000, Integer(1, MAX_STEPS), "steps", "Steps after which an episode is truncated."),
    # (docs/decisions.md#gps-trust-in-a-known-zone)
    Setting(
        "deny_gps_in_known_zone",
        "bool",
        True,
        Flag(),
        "",
        "Monitor: no GPS fusion while x_hat is inside the known zone (r_effect + known_zone_margin).",
    ),
    Setting(
        "escape_test",
        "str",
        "position",
        Choice(ESCAPE_TESTS),
        "",
        "Escape-time test: on the position (2 states) or the full state (4).",
    ),
    Setting(
        "coordination",
        "str",
        "policy",
        Choice(COORDINATION_MODES),
        "",
        "`'policy'`: the actions carry z_i; `'env'`: the env applies Eq. (5).",
    ),
    Setting("attacker", "2 floats", (200.0, 200.0), Point(LENGTH_MAX), "m", "Centre x^a of the spoofer's zone at step 0."),
    Setting(
        "attacker_velocity",
        "2 floats",
        (0.0, 0.0),
        Point(SPEED_MAX),
        "m/s",
        "Velocity v^a of the zone's centre, x^a_k = x^a + v^a k dt (a UAV-borne spoofer); (0, 0): the paper's static spoofer.",
    ),
    Setting(
        "attacker_waypoints",
        "rows (t, x, y)",
        (),
        Waypoints(LENGTH_MAX, 1e9, MAX_WAYPOINTS),
        "s, m, m",
        "A UAV-borne spoofer on a route: the zone's centre moves in straight lines from `attacker` (t = 0) through each "
        "waypoint (x, y) at its time t, and stays at the last; needs attacker_velocity (0, 0).",
    ),
    Setting("bias", "2 floats", (10.0, 10.0), Point(LENGTH_MAX), "m", "The spoofed GPS bias d."),
    Setting(
        "bias_law",
        "str",
        "offset",
        Choice(BIAS_LAWS),
        "",
        "`'offset'`: d_k = d (ramped by `bias_ramp_time`), the paper's; `'capture'`: every UAV reported at "
        "`capture_point`; `'stealthy'`: the offset, held so the CUSUM stays at or below (1 - `stealth_margin`) h; "
        "`'meaconing'`: the UAV's own position `meaconing_delay` ago.",
    ),
    Setting(
        "capture_point",
        "2 floats",
        (200.0, 260.0),
        Point(LENGTH_MAX),
        "m",
        "The fake point p of the capture law: d_k = (p - r_k) min(1, t_in / T_ramp).",
    ),
    Setting(
        "stealth_margin",
        "float",
        0.1,
        Real(0.0, 1.0, "[)"),
        "",
        "eps of the stealthy law: it keeps the CUSUM S_k at or below (1 - eps) times the threshold h.",
    ),
    Setting(
        "meaconing_delay",
        "float",
        1.0,
        Real(0.0, MEACONING_MAX_S, "(]"),
        "s",
        "tau of the meaconing law, d_k = r_(k - tau) - r_k (a replayed signal); rounded to whole steps, at least one.",
    ),
    Setting(
        "spoofers",
        "list of tables",
        (),
        SpooferList(),
        "",
        "Further spoofers (TOML `[[spoofers]]`), each with the settings above of its own (`attacker` required) and "
        "`start_time` (s); where zones overlap, the UAV's receiver follows the nearest transmitter; "
        "`()`: the paper's one spoofer.",
    ),
    Setting(
        "max_spoofers",
        "int or None",
        None,
        ZoneSlots(),
        "",
        "Zone slots of the observation (a world's batch of missions shares them); None: 1 + len(spoofers).",
    ),
    Setting(
        "zeta",
        "2 or 4 floats",
        (10.0, 10.0),
        Tolerance(LENGTH_MAX),
        "m (m/s on velocity)",
        "Tolerable estimation error of the escape-time test, per tested state.",
    ),
    Setting(
        "Sigma_w",
        "4 floats",
        (1e-4, 1e-4, 2.5e-3, 2.5e-3),
        Covariance(4, 0.0, VARIANCE_MAX),
        "m^2, m^2, (m/s)^2, (m/s)^2",
        "Process noise covariance per step on [x, y, v_x, v_y].",
    ),
    Setting("Sigma_G", "2 floats", (1.0, 1.0), Covariance(2, VARIANCE_MIN, VARIANCE_MAX), "m^2", "GPS noise covariance."),
    Setting(
        "Sigma_I",
        "2 floats",
        (0.01, 0.01),
        Covariance(2, VARIANCE_MIN, VARIANCE_MAX),
        "(m/s)^2",
        "IMU noise covariance (the velocity change over a step).",
    ),
    Setting(
        "P0",
        "4 floats",
        (1.0, 1.0, 0.1, 0.1),
        Covariance(4, VARIANCE_MIN, VARIANCE_MAX),
        "m^2, m^2, (m/s)^2, (m/s)^2",
        "Initial covariance of the estimate.",
    ),
    # the paper gives none (docs/decisions.md#communication-graph)
    Setting("graph", "str or N x N array", "complete", Graph(), "", "Communication graph of the consensus."),
    Setting("reward", "RewardWeights or dict", RewardWeights(), Weights(), "", "Weights of the reward.", "`RewardWeights()`"),
)

# scalar settings: (low, high, ends, unit); ends "[]" both included, "(]" the low end excluded
BOUNDS: dict[str, tuple[float, float, str, str]] = {
    name: (s.rule.low, s.rule.high, s.rule.ends, s.unit) for name, s in SETTINGS.items() if isinstance(s.rule, Real)
}


def check_setting(name: str, v: Any) -> float:
    """A scalar setting checked against its :data:`BOUNDS`."""
    return check_real(name, v, *BOUNDS[name])


def check_n_worlds(n_worlds: Any, num_agents: int) -> int:
    """``n_worlds`` of a vector env of ``num_agents``-UAV missions: an int, at most
    :data:`MAX_BATCH_UAVS` UAVs in all (a clear error, not numpy's ``MemoryError``)."""
    high = max(1, MAX_BATCH_UAVS // num_agents)
    return check_int("n_worlds", n_worlds, 1, high, f" ({MAX_BATCH_UAVS:,} UAVs in all at most, {num_agents} a world)")


@dataclass(frozen=True)
class ScenarioConfig:
    """Everything that defines a mission. Units SI; steps of ``dt`` seconds. Each field's type,
    default, allowed values, unit and meaning: :data:`SETTINGS` (as a table:
    :func:`~uavspoof_env.config.reference.settings_markdown`)."""

    name: str = _default(SETTINGS, "name")
    control_points: tuple = _default(SETTINGS, "control_points")
    dt: float = _default(SETTINGS, "dt")
    v_max: float = _default(SETTINGS, "v_max")
    u_max: float = _default(SETTINGS, "u_max")
    Sigma_w: Any = _default(SETTINGS, "Sigma_w")
    Sigma_G: Any = _default(SETTINGS, "Sigma_G")
    Sigma_I: Any = _default(SETTINGS, "Sigma_I")
    P0: Any = _default(SETTINGS, "P0")
    graph: Any = _default(SETTINGS, "graph")
    attacker: tuple = _default(SETTINGS, "attacker")
    attacker_velocity: tuple = _default(SETTINGS, "attacker_velocity")
    attacker_waypoints: tuple = _default(SETTINGS, "attacker_waypoints")
    r_effect: float = _default(SETTINGS, "r_effect")
    bias: tuple = _default(SETTINGS, "bias")
    bias_ramp_time: float = _default(SETTINGS, "bias_ramp_time")
    bias_law: str = _default(SETTINGS, "bias_law")
    capture_point: tuple = _default(SETTINGS, "capture_point")
    stealth_margin: float = _default(SETTINGS, "stealth_margin")
    meaconing_delay: float = _default(SETTINGS, "meaconing_delay")
    spoofers: tuple = _default(SETTINGS, "spoofers")
    max_spoofers: int | None = _default(SETTINGS, "max_spoofers")
    alpha: float = _default(SETTINGS, "alpha")
    delta: float = _default(SETTINGS, "delta")
    zeta: tuple = _default(SETTINGS, "zeta")
    escape_test: str = _default(SETTINGS, "escape_test")
    rho: float = _default(SETTINGS, "rho")
    k_e: float = _default(SETTINGS, "k_e")
    k_s: float = _default(SETTINGS, "k_s")
    z_max: float | None = _default(SETTINGS, "z_max")
    deny_gps_in_known_zone: bool = _default(SETTINGS, "deny_gps_in_known_zone")
    known_zone_margin: float = _default(SETTINGS, "known_zone_margin")
    attacker_location: str = _default(SETTINGS, "attacker_location")
    rss_shadowing: float = _default(SETTINGS, "rss_shadowing")
    path_loss_exponent: float = _default(SETTINGS, "path_loss_exponent")
    rss_range: float = _default(SETTINGS, "rss_range")
    ranging: bool = _default(SETTINGS, "ranging")
    range_noise: float = _default(SETTINGS, "range_noise")
    range_max: float = _default(SETTINGS, "range_max")
    range_drop: float = _default(SETTINGS, "range_drop")
    team_monitor: bool = _default(SETTINGS, "team_monitor")
    team_false_alarms: float = _default(SETTINGS, "team_false_alarms")
    team_allowance: float = _default(SETTINGS, "team_allowance")
    team_window: int = _default(SETTINGS, "team_window")
    gps_monitor: str = _default(SETTINGS, "gps_monitor")
    reacquire_window: int = _default(SETTINGS, "reacquire_window")
    coordination: str = _default(SETTINGS, "coordination")
    arrival_radius: float = _default(SETTINGS, "arrival_radius")
    max_steps: int = _default(SETTINGS, "max_steps")
    reward: RewardWeights = field(default_factory=RewardWeights)

    def __post_init__(self):
        for name, s in SETTINGS.items():
            object.__setattr__(self, name, s.check(getattr(self, name), self))  # (frozen)

    # derived quantities -------------------------------------------------------------------------
    @property
    def num_agents(self) -> int:
        return len(self.control_points)

    @property
    def zone_slots(self) -> int:
        """Zone slots of a world built from this config: ``max_spoofers``, or one per spoofer."""
        return 1 + len(self.spoofers) if self.max_spoofers is None else self.max_spoofers

    @property
    def spoofer_list(self) -> tuple[Spoofer, ...]:
        """Every spoofer of the mission, the first (the top-level settings) included."""
        first = Spoofer(**{key: getattr(self, key) for key in SPOOFER_KEYS}, start_time=0.0)
        return (first, *self.spoofers)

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

    def replace(self, **overrides) -> ScenarioConfig:
        return replace_settings(self, overrides)

    def world_differences(self, world: ScenarioConfig) -> list[str]:
        """This mission's settings that a :class:`~uavspoof_env.sim.world.World` built from ``world``
        compiles for all its envs and that differ from ``world``'s, as ``"field: value (world's
        value)"``: every field but :data:`MISSION_FIELDS` and those its coordination mode does not
        use (``k_e``, ``k_s`` in ``"policy"``); graphs compare as adjacency."""
        unused = () if world.coordination == "env" else ("k_e", "k_s")
        out = []
        for f in dataclasses.fields(self):
            mine, theirs = getattr(self, f.name), getattr(world, f.name)
            if f.name in MISSION_FIELDS or f.name in unused or mine == theirs:
                continue
            if f.name == "graph" and np.array_equal(self.adjacency, world.adjacency):
                continue
            out.append(f"{f.name}: {show_value(mine, 60)} ({show_value(theirs, 60)})")
        return out


def replace_settings(cfg: ScenarioConfig, overrides: dict) -> ScenarioConfig:
    """``cfg`` with the settings ``overrides`` (a dict of field names), validated again."""
    names = {f.name for f in dataclasses.fields(ScenarioConfig)}
    unknown = sorted(set(overrides) - names)
    if unknown:
        # Python's own wording, which clients such as TorchRL's GymEnv recognise (they retry without it)
        raise TypeError(f"ScenarioConfig got an unexpected keyword argument {unknown[0]!r}; valid settings: {sorted(names)}")
    return dataclasses.replace(cfg, **overrides)


def _check_tables() -> None:
    """Every field has exactly one table entry and the dataclass default is the entry's."""
    for cls, table in ((ScenarioConfig, SETTINGS), (RewardWeights, REWARD_SETTINGS)):
        fields = {f.name: f for f in dataclasses.fields(cls)}
        if set(fields) != set(table):
            raise RuntimeError(f"{cls.__name__}: fields {sorted(fields)} but settings {sorted(table)}")
        for name, f in fields.items():
            default = f.default_factory() if callable(f.default_factory) else f.default
            if default != table[name].default:
                raise RuntimeError(f"{cls.__name__}.{name}: default {default!r}, table {table[name].default!r}")


_check_tables()
