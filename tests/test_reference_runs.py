"""The reference learning runs: the shipped config, the bands over seeds, the table over seeds,
and the hard tier's missions."""

import json
from pathlib import Path

import numpy as np
import pytest

from uavspoof_env.agents import reference
from uavspoof_env.agents.evaluate import HARD_BASE, HELDOUT_BASE, suite_episode

ROOT = Path(__file__).resolve().parent.parent


def test_the_shipped_config_has_every_row_with_enough_seeds():
    rows = reference.load_rows()
    assert {"ppo", "mappo", "ippo", "ppo_lagrangian_residual"} <= set(rows)
    assert all(len(r["seeds"]) >= 3 for r in rows.values()) and len(rows["ppo_lagrangian_residual"]["seeds"]) >= 5
    cmd = reference.command("mappo", rows["mappo"], 1, reference.Path("reference/learning"))
    assert (
        cmd
        == "uavspoof train --algo mappo --setup end_to_end --timesteps 10000000 --n-worlds 64 --coordination env --seed 1 --out reference/learning/mappo/seed_1"
    )


def test_a_row_with_reward_weights_and_initial_noise_has_them_in_its_command():
    row = {
        "algo": "ppo",
        "setup": "engaged",
        "timesteps": 500_000,
        "seeds": [0],
        "reward": {"w_zone": 10.0},
        "log_std_init": -2.5,
    }
    assert (
        reference.command("x", row, 2, reference.Path("out"))
        == "uavspoof train --algo ppo --setup engaged --timesteps 500000 --reward w_zone=10 --log-std-init -2.5 --seed 2 --out out/x/seed_2"
    )


def test_the_docs_give_each_rows_command_as_it_runs():
    """The commands table of docs/learned-policies.md is what ``uavspoof reference-runs`` runs."""
    import re

    text = (ROOT / "docs" / "learned-policies.md").read_text()
    shown = dict(re.findall(r"^\| `(\w+)`[^|]*\| `(uavspoof train [^`]+)` \|", text, flags=re.M))
    for config in (reference.CONFIG, reference.CONFIG.parent / "reference_rllib.toml"):
        for name, row in reference.load_rows(config).items():
            out = reference.Path("reference/learning_rllib" if "rllib" in config.name else "reference/learning")
            assert shown.get(name) == reference.command(name, row, "S", out), name


def test_a_config_without_a_field_is_refused(tmp_path):
    (tmp_path / "c.toml").write_text('[rows.x]\nalgo = "ppo"\nsetup = "end_to_end"\nseeds = [0]\n')
    with pytest.raises(ValueError, match="rows.x: missing 'timesteps'"):
        reference.load_rows(tmp_path / "c.toml")


def test_band_interpolates_the_seeds_onto_one_grid():
    a = [(0.0, 0.0), (10.0, 10.0)]
    b = [(0.0, 2.0), (5.0, 4.0), (8.0, 6.0)]
    out = reference.band([a, b], points=5)
    assert out["x"] == pytest.approx([0, 2, 4, 6, 8])  # up to the shortest run
    assert out["mean"][0] == pytest.approx(1.0) and out["mean"][-1] == pytest.approx((8 + 6) / 2)
    assert all(lo <= m <= hi for lo, m, hi in zip(out["low"], out["mean"], out["high"]))


def test_seeds_table_against_hand_values(tmp_path):
    rows = {"r": {"algo": "ppo", "setup": "end_to_end", "timesteps": 1, "seeds": [0, 1, 2]}}
    seeds = [str(reference.run_folder(tmp_path, "r", s)) for s in range(3)]
    per = {"bilevel": [1, 0, 1, 0], seeds[0]: [1, 1, 1, 0], seeds[1]: [0, 0, 1, 0], seeds[2]: [1, 0, 1, 0]}
    (tmp_path / "heldout").mkdir()
    (tmp_path / "heldout" / "results.json").write_text(json.dumps({"headline_by_episode": per}))
    t = reference.seeds_table(tmp_path, rows, ["heldout"])["r"]["heldout"]
    assert t["per_seed"] == [0.75, 0.25, 0.5] and t["bilevel"] == 0.5
    assert t["iqm"] == pytest.approx(0.5)  # the middle of three
    # P(seed > bilevel) per mission, ties half: seed 0 wins one of 4 and ties 3 -> (1 + 1.5) / 4
    assert t["probability_of_improvement"] == pytest.approx(np.mean([2.5 / 4, 1.5 / 4, 2 / 4]))
    assert "| r | heldout | 3 |" in (tmp_path / "seeds.md").read_text()


def test_the_hard_tier_flies_missions_no_other_suite_or_training_draws():
    from uavspoof_env.agents.envs import TRAIN_SEEDS

    seeds = [suite_episode("hard", i)["overrides"]["scenario_seed"] for i in range(200)]
    assert min(seeds) == HARD_BASE > HELDOUT_BASE + 10**6 > TRAIN_SEEDS[1]
    assert {suite_episode("hard", i)["overrides"]["num_agents"] for i in range(4)} == {5, 6}
    with pytest.raises(ValueError, match="suite"):
        suite_episode("nope", 0)


def test_the_validation_missions_are_in_no_suite_and_no_training():
    """The missions a row is tuned on (``agents/configs/validation/``) lie beyond every suite's and
    the training missions' scenario seeds, and are the kinds they say they are."""
    from uavspoof_env.agents.envs import TRAIN_SEEDS
    from uavspoof_env.agents.evaluate import suite_missions

    folder = ROOT / "agents" / "configs" / "validation"  # kept where the validation records name it
    held, hard = (suite_missions(str(folder / f"{name}.toml")) for name in ("heldout", "hard"))
    assert len(held) == 60 and len(hard) == 40
    suites = {suite_episode(s, i)["overrides"].get("scenario_seed") for s in ("heldout", "hard") for i in range(10**4)}
    for missions in (held, hard):
        seeds = [m["overrides"]["scenario_seed"] for m in missions]
        assert len(set(seeds)) == len(seeds) and not set(seeds) & suites and min(seeds) > max(HARD_BASE + 10**6, TRAIN_SEEDS[1])
    assert {m["overrides"]["num_agents"] for m in held} == {3, 5} and {m["overrides"]["num_agents"] for m in hard} == {5, 6}
    assert all(m["overrides"]["ramp_probability"] == 1.0 for m in hard)
