"""The named missions and keyword overrides on top of one:

- ``paper``: the calibrated default that closes the loop (every change and why:
  docs/decisions.md#numbers-that-differ-from-the-paper-and-why).
- ``paper_literal``: exactly the printed numbers. With them the virtual targets stall
  (``rho / k_e = 0.167 m`` is below the estimate noise), see docs/decisions.md#numbers-that-differ-from-the-paper-and-why.
- ``random``: :func:`~uavspoof_env.config.generator.random_scenario` with ``scenario_seed`` and
  ``num_agents``.

:func:`from_preset` builds one of them (or takes a :class:`ScenarioConfig`) and applies the
overrides; :func:`~uavspoof_env.config.resolve.make_scenario` also reads ``.toml`` files.
"""

from __future__ import annotations

from typing import Any

from uavspoof_env.config.generator import random_scenario
from uavspoof_env.config.settings import MAX_AGENTS, ScenarioConfig, replace_settings
from uavspoof_env.config.validation import check_int

PRESETS: dict[str, dict[str, Any]] = {
    # Calibrated so the loop closes; every change from the printed values: docs/decisions.md#numbers-that-differ-from-the-paper-and-why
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


def from_preset(scenario: Any, **overrides) -> ScenarioConfig:
    """A preset name (``"random"`` included) or a config, with keyword overrides.

    ``num_agents``, ``scenario_seed``, ``ramp_probability``, ``attacker_speed_max``, ``bias_laws``, ``num_spoofers``, ``route_legs`` and ``graph`` go to the random
    generator; for the fixed presets and a config ``num_agents`` must match their number of paths.
    """
    if isinstance(scenario, ScenarioConfig):
        cfg = scenario
    elif scenario == "random":
        keys = (
            "scenario_seed",
            "num_agents",
            "ramp_probability",
            "attacker_speed_max",
            "bias_laws",
            "num_spoofers",
            "route_legs",
        )
        gen = {k: overrides.pop(k) for k in keys if k in overrides}
        if "graph" in overrides:
            gen["graph"] = overrides.pop("graph")
        return random_scenario(**gen, **overrides)
    elif scenario in PRESETS:
        cfg = ScenarioConfig(**PRESETS[scenario])
    else:
        raise ValueError(f"scenario: unknown scenario {scenario!r}; presets {sorted(PRESETS) + ['random']} or a .toml file")
    return with_overrides(cfg, overrides)


def with_overrides(cfg: ScenarioConfig, overrides: dict[str, Any]) -> ScenarioConfig:
    """``cfg`` with the keyword ``overrides`` of :func:`~uavspoof_env.config.resolve.make_scenario`:
    settings, and a ``num_agents`` that must be ``cfg``'s."""
    n = overrides.pop("num_agents", None)
    if n is not None and check_int("num_agents", n, 1, MAX_AGENTS) != cfg.num_agents:
        raise ValueError(
            f"num_agents: scenario {cfg.name!r} has {cfg.num_agents} paths, got num_agents={n!r} "
            "(use scenario='random' for other team sizes)"
        )
    if "scenario_seed" in overrides:
        raise TypeError("scenario_seed only applies to scenario='random'")
    return replace_settings(cfg, overrides) if overrides else cfg
