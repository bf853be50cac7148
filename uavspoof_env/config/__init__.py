"""Scenario settings, one module a job:

- :mod:`~uavspoof_env.config.validation`: the checks, raising ``TypeError``/``ValueError`` that
  name the setting and the value;
- :mod:`~uavspoof_env.config.settings`: ``ScenarioConfig`` and ``RewardWeights``, declared by
  the table of every setting (``SETTINGS``, ``REWARD_SETTINGS``), and the bounds;
- :mod:`~uavspoof_env.config.generator`: the seeded random missions, ``random_scenario``;
- :mod:`~uavspoof_env.config.presets`: ``PRESETS`` (``paper``, ``paper_literal``) and overrides;
- :mod:`~uavspoof_env.config.toml_files`: scenario files, ``load_toml``;
- :mod:`~uavspoof_env.config.resolve`: ``make_scenario``, for any ``scenario=`` argument;
- :mod:`~uavspoof_env.config.reference`: ``settings_markdown()``, the settings as a Markdown
  table.

Every name in ``__all__`` is importable from ``uavspoof_env.config``.
"""

from __future__ import annotations

from uavspoof_env.config.generator import (
    CORRIDOR_LENGTH,
    LATTICE_MAX_RANKS,
    LATTICE_SPACING,
    LINE_MAX_AGENTS,
    PEAK_SPEED_FRACTION,
    RANDOM_MAX_AGENTS,
    STALL_ERROR_MIN,
    random_scenario,
)
from uavspoof_env.config.presets import PRESETS
from uavspoof_env.config.reference import settings_markdown
from uavspoof_env.config.resolve import make_scenario
from uavspoof_env.config.settings import (
    BOUNDS,
    COORDINATION_MODES,
    LENGTH_MAX,
    MAX_AGENTS,
    MAX_BATCH_UAVS,
    MAX_STEPS,
    MISSION_FIELDS,
    PAPER_CONTROL_POINTS,
    REWARD_SETTINGS,
    REWARD_WEIGHT_MAX,
    SEED_MAX,
    SETTINGS,
    VARIANCE_MAX,
    VARIANCE_MIN,
    RewardWeights,
    ScenarioConfig,
    check_n_worlds,
    check_setting,
)
from uavspoof_env.config.toml_files import load_toml
from uavspoof_env.config.validation import (
    Setting,
    check_bool,
    check_choice,
    check_int,
    check_real,
    check_real_array,
    is_number,
)

__all__ = [
    "BOUNDS",
    "COORDINATION_MODES",
    "CORRIDOR_LENGTH",
    "LATTICE_MAX_RANKS",
    "LATTICE_SPACING",
    "LENGTH_MAX",
    "LINE_MAX_AGENTS",
    "MAX_AGENTS",
    "MAX_BATCH_UAVS",
    "MAX_STEPS",
    "MISSION_FIELDS",
    "PAPER_CONTROL_POINTS",
    "PEAK_SPEED_FRACTION",
    "PRESETS",
    "RANDOM_MAX_AGENTS",
    "REWARD_SETTINGS",
    "REWARD_WEIGHT_MAX",
    "SEED_MAX",
    "SETTINGS",
    "STALL_ERROR_MIN",
    "VARIANCE_MAX",
    "VARIANCE_MIN",
    "RewardWeights",
    "ScenarioConfig",
    "Setting",
    "check_bool",
    "check_choice",
    "check_int",
    "check_n_worlds",
    "check_real",
    "check_real_array",
    "check_setting",
    "is_number",
    "load_toml",
    "make_scenario",
    "random_scenario",
    "settings_markdown",
]
