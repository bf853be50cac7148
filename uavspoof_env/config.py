"""Scenario settings: one frozen, validated dataclass; the paper presets; a seeded random generator.

A bad value raises ``ValueError`` naming the field when the settings are made; an unknown keyword
raises ``TypeError``. Presets:

- ``paper``: the calibrated default that closes the loop (README, "Numbers that differ from the
  paper", lists every change and why).
- ``paper_literal``: exactly the printed numbers. With them the virtual targets stall
  (``rho / k_e = 0.167 m`` is below the estimate noise), see the README.
- ``random``: :func:`random_scenario` with ``scenario_seed`` and ``num_agents``.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from uavspoof_env.core import bezier
from uavspoof_env.core.consensus import adjacency_matrix, is_connected
from uavspoof_env.core.escape import ESCAPE_TESTS

PAPER_CONTROL_POINTS = (  # Table 1
    ((0.0, 0.0), (100.0, 100.0), (10.0, 300.0), (190.0, 400.0)),
    ((200.0, 0.0), (100.0, 100.0), (250.0, 200.0), (200.0, 400.0)),
    ((400.0, 0.0), (450.0, 150.0), (300.0, 300.0), (210.0, 400.0)),
)
COORDINATION_MODES = ("policy", "env")


def _matrix(value: Any, n: int, name: str) -> tuple:
    """A covariance given as a diagonal (n,) or a full (n, n) matrix, as nested tuples."""
    a = np.asarray(value, dtype=float)
    if a.shape == (n,):
        a = np.diag(a)
    if a.shape != (n, n):
        raise ValueError(f"{name}: expected a diagonal of length {n} or an {n}x{n} matrix, got shape {a.shape}")
    if not np.all(np.isfinite(a)) or not np.allclose(a, a.T):
        raise ValueError(f"{name}: must be finite and symmetric, got {a.tolist()}")
    return tuple(map(tuple, a.tolist()))


def _psd(a: tuple, name: str, strict: bool) -> None:
    eig = np.linalg.eigvalsh(np.asarray(a))
    if (strict and eig.min() <= 0) or eig.min() < -1e-12:
        kind = "positive definite" if strict else "positive semi-definite"
        raise ValueError(f"{name}: must be {kind}, eigenvalues {eig.tolist()}")


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the reward (env card, "Reward")."""

    track: float = 0.01  # per metre of true tracking error ||g_i(s_i) - r_i||
    coord: float = 10.0  # per unit of |sum_j a_ij (s_i - s_j)|
    progress: float = 1.0  # per unit of min(s_{k+1} - s_k, rho) / rho: actual progress, capped at the reference rate
    effort: float = 0.01  # per unit of (||u_i|| / u_max)^2
    arrival: float = 10.0  # once, to every agent, when the last UAV arrives

    def __post_init__(self):
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"reward.{f.name}: must be a finite number >= 0, got {v!r}")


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
    coordination: str = "policy"  # "policy": actions carry z_i; "env": the env applies eq rb control
    arrival_radius: float = 5.0
    max_steps: int = 3000
    reward: RewardWeights = field(default_factory=RewardWeights)

    def __post_init__(self):
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731  (frozen)
        ctrl = np.asarray(self.control_points, dtype=float)
        if ctrl.ndim != 3 or ctrl.shape[1:] != (4, 2) or ctrl.shape[0] < 1:
            raise ValueError(f"control_points: expected shape (N, 4, 2), got {ctrl.shape}")
        if not np.all(np.isfinite(ctrl)):
            raise ValueError("control_points: must be finite")
        set_("control_points", tuple(tuple(map(tuple, c)) for c in ctrl.tolist()))
        for name in ("dt", "v_max", "u_max", "rho", "k_e", "k_s", "arrival_radius"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name}: must be a finite number > 0, got {v!r}")
        for name in ("r_effect", "known_zone_margin"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{name}: must be a finite number >= 0, got {v!r}")
        if not (isinstance(self.bias_ramp_time, (int, float)) and self.bias_ramp_time >= 0):
            raise ValueError(f"bias_ramp_time: must be >= 0, got {self.bias_ramp_time!r}")
        if not 0 < self.alpha < 1:
            raise ValueError(f"alpha: must be in (0, 1), got {self.alpha!r}")
        if not 0 < self.delta < 1:
            raise ValueError(f"delta: must be in (0, 1), got {self.delta!r}")
        if not (isinstance(self.max_steps, int) and self.max_steps > 0):
            raise ValueError(f"max_steps: must be a positive int, got {self.max_steps!r}")
        if not isinstance(self.deny_gps_in_known_zone, bool):
            raise ValueError(f"deny_gps_in_known_zone: must be a bool, got {self.deny_gps_in_known_zone!r}")
        if self.escape_test not in ESCAPE_TESTS:
            raise ValueError(f"escape_test: must be one of {ESCAPE_TESTS}, got {self.escape_test!r}")
        if self.coordination not in COORDINATION_MODES:
            raise ValueError(f"coordination: must be one of {COORDINATION_MODES}, got {self.coordination!r}")
        for name, n in (("attacker", 2), ("bias", 2)):
            a = np.asarray(getattr(self, name), dtype=float)
            if a.shape != (n,) or not np.all(np.isfinite(a)):
                raise ValueError(f"{name}: expected {n} finite numbers, got {getattr(self, name)!r}")
            set_(name, tuple(a.tolist()))
        zeta = np.asarray(self.zeta, dtype=float)
        want = 2 if self.escape_test == "position" else 4
        if zeta.shape != (want,) or not np.all(zeta > 0):
            raise ValueError(f"zeta: expected {want} positive numbers for escape_test={self.escape_test!r}, got {self.zeta!r}")
        set_("zeta", tuple(zeta.tolist()))
        for name, n, strict in (("Sigma_w", 4, False), ("Sigma_G", 2, True), ("Sigma_I", 2, True), ("P0", 4, True)):
            m = _matrix(getattr(self, name), n, name)
            _psd(m, name, strict)
            if np.count_nonzero(np.asarray(m) - np.diag(np.diag(m))):
                # the on-board filter runs per axis in closed form (core.estimator): no coupling
                raise ValueError(f"{name}: must be diagonal (the filter runs per axis), got {m}")
            set_(name, m)
        adj = self.adjacency
        if self.num_agents > 1 and not is_connected(adj):
            raise ValueError("graph: the communication graph must be connected")
        if not isinstance(self.graph, str):
            set_("graph", tuple(map(tuple, adj.astype(int).tolist())))
        if self.z_max is not None and not (math.isfinite(self.z_max) and self.z_max > 0):
            raise ValueError(f"z_max: must be > 0 or None, got {self.z_max!r}")
        if isinstance(self.reward, dict):
            set_("reward", RewardWeights(**self.reward))
        elif not isinstance(self.reward, RewardWeights):
            raise ValueError(f"reward: expected RewardWeights or a dict, got {type(self.reward).__name__}")

    # derived quantities -------------------------------------------------------------------------
    @property
    def num_agents(self) -> int:
        return len(self.control_points)

    @property
    def z_top(self) -> float:
        return 3.0 * self.rho if self.z_max is None else float(self.z_max)

    @property
    def Sigma_y(self) -> np.ndarray:
        """``blockdiag(Sigma_G, Sigma_I)``, the stacked measurement noise of ``eq P_update``."""
        z = np.zeros((2, 2))
        return np.block([[self.array("Sigma_G"), z], [z, self.array("Sigma_I")]])

    @property
    def adjacency(self) -> np.ndarray:
        return adjacency_matrix(self.graph if isinstance(self.graph, str) else np.asarray(self.graph), self.num_agents)

    def array(self, name: str) -> np.ndarray:
        """A field as a float array (covariances as full matrices)."""
        return np.asarray(getattr(self, name), dtype=float)

    def replace(self, **overrides) -> "ScenarioConfig":
        return _replace(self, overrides)


def _replace(cfg: ScenarioConfig, overrides: dict) -> ScenarioConfig:
    names = {f.name for f in dataclasses.fields(ScenarioConfig)}
    unknown = sorted(set(overrides) - names)
    if unknown:
        raise TypeError(f"unknown scenario setting(s) {unknown}; valid settings: {sorted(names)}")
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


def random_scenario(
    scenario_seed: int = 0,
    num_agents: int = 3,
    graph: Any = "complete",
    ramp_probability: float = 0.3,
    **overrides,
) -> ScenarioConfig:
    """A seeded random mission: ``num_agents`` Bezier paths from a start line to a shared goal line,
    a spoofer placed near one path (radius 15-70 m, bias 5-20 m, constant or ramping)."""
    if not (isinstance(num_agents, int) and 2 <= num_agents <= 200):
        raise ValueError(f"num_agents: must be an int in [2, 200], got {num_agents!r}")
    rng = np.random.default_rng(scenario_seed)
    n = num_agents
    spacing, length = 60.0, 400.0 + 4.0 * n
    width = spacing * (n - 1)
    starts = np.stack([np.linspace(0.0, width, n), np.zeros(n)], -1)
    goals = np.stack([width / 2 + np.linspace(-5.0 * (n - 1), 5.0 * (n - 1), n), np.full(n, length)], -1)
    p1 = starts + np.stack([rng.uniform(-60, 60, n), rng.uniform(0.2, 0.4, n) * length], -1)
    p2 = goals + np.stack([rng.uniform(-60, 60, n), -rng.uniform(0.2, 0.4, n) * length], -1)
    ctrl = np.stack([starts, p1, p2, goals], axis=1)
    victim = rng.integers(n)
    s_att = rng.uniform(0.3, 0.7)
    offset = rng.uniform(-10.0, 10.0, 2)
    attacker = bezier.point(ctrl[victim], s_att) + offset
    r_effect = float(rng.uniform(15.0, 70.0))
    angle = rng.uniform(0, 2 * np.pi)
    bias = rng.uniform(5.0, 20.0) * np.array([np.cos(angle), np.sin(angle)])
    ramp = float(rng.uniform(5.0, 20.0)) if rng.uniform() < ramp_probability else 0.0
    peak = np.max(np.linalg.norm(bezier.derivative(ctrl[:, None], np.linspace(0, 1, 201)[None]), axis=-1))
    rho = 0.8 * 5.0 * 0.1 / peak  # peak reference speed 80 % of v_max
    settings = dict(
        name=f"random-{scenario_seed}",
        control_points=ctrl,
        graph=graph,
        attacker=tuple(attacker),
        r_effect=r_effect,
        bias=tuple(bias),
        bias_ramp_time=ramp,
        rho=float(rho),
        max_steps=int(2.0 / rho),
    )
    settings.update(overrides)
    return _replace(ScenarioConfig(), settings)


def load_toml(path: str | Path) -> ScenarioConfig:
    """A scenario file: ``base = "paper"`` (optional) then any settings, ``[reward]`` table too."""
    data = tomllib.loads(Path(path).read_text())
    base = data.pop("base", "paper")
    return make_scenario(base, **data)


def make_scenario(scenario: str | ScenarioConfig = "paper", **overrides) -> ScenarioConfig:
    """Resolve a preset name, a ``.toml`` path or a config, then apply keyword overrides.

    ``num_agents`` and ``scenario_seed`` go to the random generator; for the fixed presets
    ``num_agents`` must match their number of paths.
    """
    if isinstance(scenario, ScenarioConfig):
        cfg = scenario
    elif isinstance(scenario, (str, Path)) and str(scenario).endswith(".toml"):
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
    if n is not None and n != cfg.num_agents:
        raise ValueError(
            f"num_agents: scenario {cfg.name!r} has {cfg.num_agents} paths, got num_agents={n!r} "
            "(use scenario='random' for other team sizes)"
        )
    if "scenario_seed" in overrides:
        raise TypeError("scenario_seed only applies to scenario='random'")
    return _replace(cfg, overrides) if overrides else cfg
