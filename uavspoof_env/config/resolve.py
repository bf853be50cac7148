"""What ``scenario=`` may be, resolved: :func:`make_scenario` turns a preset name, a ``.toml``
path or a :class:`~uavspoof_env.config.settings.ScenarioConfig`, with keyword overrides, into the mission."""

from __future__ import annotations

from pathlib import Path

from uavspoof_env.config.presets import from_preset, with_overrides
from uavspoof_env.config.settings import ScenarioConfig
from uavspoof_env.config.toml_files import load_toml
from uavspoof_env.config.validation import show_value


def make_scenario(scenario: str | Path | ScenarioConfig = "paper", **overrides) -> ScenarioConfig:
    """Resolve a preset name, a ``.toml`` path or a config, then apply keyword overrides.

    ``num_agents`` and ``scenario_seed`` go to the random generator; for the fixed presets
    ``num_agents`` must match their number of paths.
    """
    if isinstance(scenario, ScenarioConfig):
        return from_preset(scenario, **overrides)
    if not isinstance(scenario, (str, Path)):
        raise TypeError(f"scenario: expected a preset name, a .toml path or a ScenarioConfig, got {show_value(scenario)}")
    if str(scenario).endswith(".toml"):
        return with_overrides(load_toml(scenario), overrides)
    return from_preset(scenario, **overrides)
