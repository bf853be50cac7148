"""The settings reference, generated from the table the checks use (:data:`SETTINGS`,
:data:`REWARD_SETTINGS`): :func:`settings_markdown`."""

from __future__ import annotations

import dataclasses

from uavspoof_env.config.settings import REWARD_SETTINGS, SETTINGS, RewardWeights, ScenarioConfig
from uavspoof_env.config.validation import Setting

HEADER = ("Setting", "Type", "Default", "Allowed values", "Unit", "Meaning")


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _code(text: str) -> str:
    return f"`{text}`"


def _row(s: Setting) -> str:
    default = s.default_text or _code(repr(s.default))
    cells = (_code(s.name), s.type, default, s.rule.text, s.unit, s.doc)
    return "| " + " | ".join(_cell(c) for c in cells) + " |"


def settings_markdown() -> str:
    """A Markdown table of every setting: each
    :class:`~uavspoof_env.config.settings.ScenarioConfig` field in field order, then the
    :class:`~uavspoof_env.config.settings.RewardWeights` (``reward.<weight>``), with its type,
    default, allowed values (an interval ``[a, b]`` includes both ends, ``(a, b]`` excludes ``a``;
    array bounds hold for each entry), unit and meaning."""
    rows = [SETTINGS[f.name] for f in dataclasses.fields(ScenarioConfig)]
    rows += [REWARD_SETTINGS[f.name] for f in dataclasses.fields(RewardWeights)]
    lines = ["| " + " | ".join(HEADER) + " |", "|" + "---|" * len(HEADER)]
    return "\n".join(lines + [_row(s) for s in rows]) + "\n"
