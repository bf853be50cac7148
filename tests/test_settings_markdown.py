"""The settings reference, ``uavspoof_env.config.settings_markdown()``: a Markdown table with a row
for every field of ``ScenarioConfig`` and ``RewardWeights``, whose printed bounds and choices are
the ones validation enforces (checked from the printed text, not from the table behind it)."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest

from uavspoof_env.config import (
    BOUNDS,
    PAPER_CONTROL_POINTS,
    REWARD_SETTINGS,
    SETTINGS,
    RewardWeights,
    ScenarioConfig,
    make_scenario,
    settings_markdown,
)

HEADER = ["Setting", "Type", "Default", "Allowed values", "Unit", "Meaning"]
# an interval as printed: [a, b], (a, b], ... with %g numbers or ints with thousands separators
INTERVAL = re.compile(r"([\[(])(-?[0-9][0-9.e+\-]*(?:,[0-9]{3})*), (-?[0-9][0-9.e+\-]*(?:,[0-9]{3})*)([\])])")


def _cells(line: str) -> list[str]:
    assert line.startswith("| ") and line.endswith(" |"), line
    return [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", line[2:-2])]


def _rows() -> dict[str, dict[str, str]]:
    lines = settings_markdown().strip().split("\n")
    assert _cells(lines[0]) == HEADER and set(lines[1]) == set("|-")
    rows = {}
    for line in lines[2:]:
        cells = _cells(line)
        assert len(cells) == len(HEADER), line
        name = cells[0].strip("`")
        assert name not in rows, f"{name} twice"
        rows[name] = dict(zip(HEADER, cells))
    return rows


ROWS = _rows()


def _intervals(name: str) -> list[tuple[str, float, float, str]]:
    """The printed intervals of a row; of integers (``int`` and the number of paths) where the row's
    type is ``int`` or an end has thousands separators."""
    out = []
    for left, low, high, right in INTERVAL.findall(ROWS[name]["Allowed values"]):
        integer = ROWS[name]["Type"] == "int" or "," in low + high
        number = (lambda s: int(s.replace(",", ""))) if integer else float
        out.append((left, number(low), number(high), right))
    return out


def test_every_field_has_a_row_in_field_order():
    fields = [f.name for f in dataclasses.fields(ScenarioConfig)]
    fields += [f"reward.{f.name}" for f in dataclasses.fields(RewardWeights)]
    assert list(ROWS) == fields
    assert all(r["Meaning"] for r in ROWS.values()) and all(r["Type"] for r in ROWS.values())


def test_the_table_behind_it_covers_every_field_and_the_bounds():
    assert set(SETTINGS) == {f.name for f in dataclasses.fields(ScenarioConfig)}
    assert set(REWARD_SETTINGS) == {f.name for f in dataclasses.fields(RewardWeights)}
    for name, (low, high, ends, unit) in BOUNDS.items():
        assert (low, high, ends, unit) == (
            SETTINGS[name].rule.low,
            SETTINGS[name].rule.high,
            SETTINGS[name].rule.ends,
            SETTINGS[name].unit,
        )
        assert ROWS[name]["Unit"] == unit


def test_printed_defaults_are_the_dataclass_defaults():
    for cls, prefix in ((ScenarioConfig, ""), (RewardWeights, "reward.")):
        for f in dataclasses.fields(cls):
            printed = ROWS[prefix + f.name]["Default"]
            if f.default is dataclasses.MISSING:
                assert printed == f"`{f.default_factory.__name__}()`"
            elif f.name == "control_points":
                assert f.default == PAPER_CONTROL_POINTS and "3 paths" in printed
            else:
                assert printed == f"`{f.default!r}`", f.name


# For each row, what to pass for a number x at each printed interval, in the order printed;
# None: that interval is not probed at its top (N = 10,000 paths needs a 10,000 x 10,000 adjacency).
def _paths(x):
    ctrl = np.array(PAPER_CONTROL_POINTS)
    ctrl[1, 2, 0] = x
    return {"control_points": ctrl}


PROBES = {
    "control_points": [lambda n: {"control_points": [PAPER_CONTROL_POINTS[0]] * n, "graph": "complete"}, _paths],
    "attacker": [lambda x: {"attacker": (x, 0.0)}],
    "attacker_velocity": [lambda x: {"attacker_velocity": (0.0, x)}],
    "attacker_waypoints": [lambda x: {"attacker_waypoints": [(1.0, x, 0.0)]}],
    "capture_point": [lambda x: {"capture_point": (x, 0.0)}],
    "bias": [lambda x: {"bias": (0.0, x)}],
    "zeta": [lambda x: {"zeta": (x, 1.0)}],
    "Sigma_w": [lambda x: {"Sigma_w": (0.1, x, 0.1, 0.1)}],
    "Sigma_G": [lambda x: {"Sigma_G": (x, 1.0)}],
    "Sigma_I": [lambda x: {"Sigma_I": (1.0, x)}],
    "P0": [lambda x: {"P0": (1.0, 1.0, x, 0.1)}],
    **{f"reward.{w}": [lambda x, w=w: {"reward": {w: x}}] for w in REWARD_SETTINGS},
}
NOT_PROBED_AT_TOP = {("control_points", 0)}


def _accepted(kw: dict) -> None:
    make_scenario("paper", **kw)


def _refused(kw: dict, name: str) -> None:
    with pytest.raises(ValueError, match=re.escape(name)):
        make_scenario("paper", **kw)


def _outward(x, direction: float):
    return x + int(direction) if isinstance(x, int) else math.nextafter(x, direction * math.inf)


NUMERIC = [name for name in ROWS if _intervals(name)]


def test_every_numeric_setting_prints_its_bounds():
    numeric = set(BOUNDS) | {"max_steps", "team_window", "reacquire_window", *PROBES}  # the plain int settings too
    assert set(NUMERIC) == numeric


@pytest.mark.parametrize("name", NUMERIC)
def test_printed_bounds_are_enforced(name):
    """At each printed end: an included end is accepted and the next number outside refused; an
    excluded end is refused and the next number inside accepted."""
    probes = PROBES.get(name, [lambda x: {name: x}])
    intervals = _intervals(name)
    assert len(intervals) == len(probes), intervals
    for i, ((left, low, high, right), probe) in enumerate(zip(intervals, probes)):
        assert low < high
        for end, bracket, outward in ((low, left, -1.0), (high, right, 1.0)):
            if end is high and (name, i) in NOT_PROBED_AT_TOP:
                _refused(probe(_outward(end, outward)), name)
                continue
            if bracket in "[]":
                _accepted(probe(end))
                _refused(probe(_outward(end, outward)), name)
            else:
                _refused(probe(end), name)
                _accepted(probe(_outward(end, -outward)))


def test_a_scalar_is_stored_as_printed_at_its_bounds():
    for name in BOUNDS:
        ((left, low, high, right),) = _intervals(name)
        if right == "]":
            assert getattr(make_scenario("paper", **{name: high}), name) == high


@pytest.mark.parametrize("name", ["escape_test", "coordination", "graph"])
def test_printed_choices_are_the_accepted_ones(name):
    options = re.findall(r"`'([a-z_]+)'`", ROWS[name]["Allowed values"])
    assert options
    for option in options:
        kw = {name: option}
        if name == "escape_test" and option == "full":
            kw["zeta"] = (1.0,) * 4
        assert getattr(make_scenario("paper", **kw), name) == option
    with pytest.raises(ValueError, match=name):
        make_scenario("paper", **{name: "not_" + options[0]})


def test_optional_and_boolean_settings_say_so():
    assert "None" in ROWS["z_max"]["Allowed values"] and make_scenario("paper", z_max=None).z_max is None
    assert ROWS["deny_gps_in_known_zone"]["Allowed values"] == "True or False"


def test_several_bad_scalars_name_the_first_in_the_table():
    """``__post_init__`` checks the settings in the table's order."""
    names = list(BOUNDS)
    for a, b in zip(names, names[1:]):
        with pytest.raises(ValueError, match=f"^{a}: "):
            make_scenario("paper", **{a: math.inf, b: math.inf})
