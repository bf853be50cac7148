"""The headline row's aim: its config, the bounds against known intervals, the verdict per seed."""

import json

import pytest

from uavspoof_env.agents.aim import check, check_config, holds, markdown
from uavspoof_env.agents.reference import CONFIG, load_aim, load_aims, load_rows, run_folder

ROWS = {"r": {"seeds": [0, 1, 2]}}
AIM = {
    "row": "r",
    "suites": ["heldout"],
    "seeds_needed": 2,
    "bounds": [
        {"metric": "headline_success", "end": "low", "at_least": -0.05},
        {"metric": "mission_time_s", "end": "high", "below": 0.0},
    ],
}


def test_the_shipped_config_states_an_aim_for_a_row_with_five_seeds():
    aims = load_aims(CONFIG)
    assert aims and load_aim(CONFIG) == aims[-1]  # the last one is the headline row's
    for aim in aims:
        assert len(load_rows(CONFIG)[aim["row"]]["seeds"]) >= 5
        assert {b["metric"] for b in aim["bounds"]} >= {"headline_success", "arrival_spread_s", "zone_cost_steps"}


def test_a_config_may_state_one_aim_as_a_table_or_none(tmp_path):
    rows = '[rows.r]\nalgo = "ppo"\nsetup = "residual"\ntimesteps = 10\nseeds = [0, 1, 2]\n'
    table = '[aim]\nrow = "r"\nsuites = ["heldout"]\nseeds_needed = 2\nbounds = []\n'
    (tmp_path / "one.toml").write_text(rows + table)
    (tmp_path / "none.toml").write_text(rows)
    assert [a["row"] for a in load_aims(tmp_path / "one.toml")] == ["r"]
    assert load_aims(tmp_path / "none.toml") == [] and load_aim(tmp_path / "none.toml") is None
    (tmp_path / "bad.toml").write_text(rows + table.replace('"r"', '"q"'))
    with pytest.raises(ValueError, match="aim.row"):
        load_aims(tmp_path / "bad.toml")


@pytest.mark.parametrize(
    "change, field",
    [
        ({"row": "nope"}, "aim.row"),
        ({"seeds_needed": 4}, "aim.seeds_needed"),
        ({"bounds": [{"metric": "speed", "end": "low", "at_least": 0}]}, r"aim.bounds\[0\].metric"),
        ({"bounds": [{"metric": "mission_time_s", "end": "mid", "below": 0}]}, r"aim.bounds\[0\].end"),
        ({"bounds": [{"metric": "mission_time_s", "end": "high"}]}, r"aim.bounds\[0\]"),
    ],
)
def test_bad_aims_are_refused_naming_the_field(change, field):
    with pytest.raises(ValueError, match=field):
        check_config(AIM | change, ROWS)


def test_bounds_take_the_named_end_of_the_interval():
    assert holds({"end": "low", "at_least": -0.05}, [-0.05, 0.3])
    assert not holds({"end": "low", "at_least": -0.05}, [-0.06, 0.3])
    assert holds({"end": "high", "at_most": 1.0}, [-9.0, 1.0])
    assert not holds({"end": "high", "below": 0.0}, [-3.0, 0.0])  # strictly below
    assert not holds({"end": "high", "at_most": 1.0}, [None, None])  # nothing to compare: fails


def _results(tmp_path, intervals):
    summary = {"bilevel": {}}
    for s, (headline, time) in intervals.items():
        summary[str(run_folder(tmp_path, "r", s))] = {
            "paired_vs_bilevel": {"headline_success": {"ci95": headline}, "mission_time_s": {"ci95": time}}
        }
    (tmp_path / "heldout").mkdir()
    (tmp_path / "heldout" / "results.json").write_text(json.dumps({"summary": summary}))


def test_the_verdict_counts_the_seeds_that_pass_every_bound(tmp_path):
    _results(tmp_path, {0: ([-0.01, 0.05], [-3.0, -1.0]), 1: ([-0.08, 0.0], [-3.0, -1.0]), 2: ([0.0, 0.1], [-2.0, -0.5])})
    v = check(check_config(AIM, ROWS), tmp_path, [0, 1, 2])
    assert [v["seeds"][f"seed_{s}"]["passes"] for s in (0, 1, 2)] == [True, False, True]
    assert v["seeds_passing"] == 2 and v["reached"]
    assert "aim reached: yes" in markdown(v)
    v = check(check_config(AIM | {"seeds_needed": 3}, ROWS), tmp_path, [0, 1, 2])
    assert not v["reached"] and "aim reached: no" in markdown(v)


def test_a_seed_missing_from_the_results_does_not_pass(tmp_path):
    _results(tmp_path, {0: ([0.0, 0.1], [-3.0, -1.0])})
    v = check(check_config(AIM, ROWS), tmp_path, [0, 1])
    assert v["seeds"]["seed_1"]["passes"] is False and "not evaluated" in markdown(v)
