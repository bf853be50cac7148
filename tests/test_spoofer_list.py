"""Several spoofers (``spoofers``): each zone slot against its closed form, the masks, TOML, bad
settings, the random generator, and the one-spoofer missions unchanged."""

import dataclasses
import textwrap

import numpy as np
import pytest

from uavspoof_env import baselines, make_scenario, uav_spoof_v0
from uavspoof_env.config import ScenarioConfig, load_toml
from uavspoof_env.harness.rollout import run_episode
from uavspoof_env.sim.observation import config_layout
from uavspoof_env.sim.world import World

# one UAV at rest at (0, 0): its path runs north, so it stays near the origin for the first steps
STILL = (((0.0, 0.0), (0.0, 1.0), (0.0, 2.0), (0.0, 3.0)),)


def _still_world(spoofers, **kw):
    cfg = ScenarioConfig(control_points=STILL, graph="complete", attacker=(500.0, 500.0), spoofers=spoofers, **kw)
    w = World(cfg)
    w.seed(0)
    w.reset()
    return w


def _hold(w, steps):
    for _ in range(steps):
        w.step(np.zeros((1, 1, 3)))


def test_a_uav_inside_overlapping_zones_gets_the_nearest_ones_bias():
    near = {"attacker": (5.0, 0.0), "r_effect": 40.0, "bias": (3.0, 0.0)}
    far = {"attacker": (-20.0, 0.0), "r_effect": 40.0, "bias": (0.0, -7.0)}
    w = _still_world([far, near])
    _hold(w, 1)
    assert w.in_zone[0, 0] and np.allclose(w.d[0, 0], (3.0, 0.0))
    steps = w.zone_steps[0, 0]
    assert steps.tolist() == [0.0, 1.0, 1.0]  # each zone counts its own steps inside (slot 0: the far first spoofer)


def test_a_spoofer_transmits_from_its_start_time():
    late = {"attacker": (0.0, 0.0), "r_effect": 30.0, "bias": (4.0, 4.0), "start_time": 1.0}
    w = _still_world([late])  # dt 0.1 s: from step 10
    _hold(w, 9)
    assert not w.in_zone[0, 0] and np.all(w.d[0, 0] == 0.0)
    _hold(w, 1)
    assert w.in_zone[0, 0] and np.allclose(w.d[0, 0], (4.0, 4.0))


def test_each_ramp_starts_at_its_own_zone_entry():
    ramp = {"attacker": (0.0, 0.0), "r_effect": 30.0, "bias": (10.0, 0.0), "bias_ramp_time": 1.0}
    w = _still_world([ramp])
    _hold(w, 4)
    assert np.allclose(w.d[0, 0], (4.0, 0.0))  # 4 of 10 steps up the ramp


def test_an_alarm_reveals_the_zones_the_uav_is_inside_and_its_slot_shows_it():
    zone = {"attacker": (0.0, 0.0), "r_effect": 30.0, "bias": (25.0, 25.0)}
    w = _still_world([zone], max_spoofers=3)
    lay = config_layout(w.config)
    obs = w.observations()[0, 0]
    assert obs[lay["zones"]].tolist() == [0.0] * 8  # nothing known: every slot zeros
    for _ in range(50):
        _hold(w, 1)
        if w.alarm[0, 0]:
            break
    assert w.alarm[0, 0] and w.zone_known[0, 0].tolist() == [False, True, False]
    slots = w.observations()[0, 0, lay["zones"]].reshape(2, 4)
    np.testing.assert_array_equal(slots[0], np.float32([1.0, 0.0, 0.0, 30.0]))
    np.testing.assert_array_equal(slots[1], np.zeros(4, np.float32))  # the unused slot stays empty
    assert w.observations()[0, 0, lay["attacker_known"]][0] == 0.0  # the first spoofer is still unknown


def test_a_spoofer_that_never_transmits_changes_nothing_but_the_observation_width():
    runs = []
    for extra in ((), ({"attacker": (1e5, 1e5), "start_time": 1e8},)):
        env = uav_spoof_v0.parallel_env(scenario="paper", r_effect=50.0, spoofers=extra, max_steps=1200)
        # the same escape rule in both worlds ("auto" holds the escape where there are two zone slots)
        runs.append(run_episode(env, baselines.make_policy("bilevel", env, escape="paper"), 0, trace=True))
    a, b = runs
    for key in ("steps", "arrival_step", "cost_zone_steps", "cost_estimation_steps"):
        assert a[key] == b[key], key
    assert all(np.array_equal(a["trace"][k], b["trace"][k]) for k in a["trace"])


def test_toml_spoofers_round_trip(tmp_path):
    path = tmp_path / "two.toml"
    path.write_text(
        textwrap.dedent(
            """
            base = "paper"
            r_effect = 40.0

            [[spoofers]]
            attacker = [150.0, 330.0]
            r_effect = 25.0
            bias_law = "capture"
            capture_point = [120.0, 300.0]

            [[spoofers]]
            attacker = [330.0, 120.0]
            attacker_velocity = [0.5, 0.0]
            start_time = 20.0
            """
        )
    )
    cfg = load_toml(path)
    want = make_scenario(
        "paper",
        r_effect=40.0,
        spoofers=[
            {"attacker": (150.0, 330.0), "r_effect": 25.0, "bias_law": "capture", "capture_point": (120.0, 300.0)},
            {"attacker": (330.0, 120.0), "attacker_velocity": (0.5, 0.0), "start_time": 20.0},
        ],
    )
    assert cfg == want and cfg.zone_slots == 3
    assert [dict(s) for s in cfg.spoofers] == [dict(s) for s in want.spoofers]
    assert cfg.spoofers[1].r_effect == 30.0  # unset keys take the first spoofer's defaults


@pytest.mark.parametrize(
    "spoofers, kind, field",
    [
        ({"attacker": (0, 0)}, TypeError, "spoofers: expected a list"),
        ([{"r_effect": 3.0}], ValueError, r"spoofers\[0\].attacker: required"),
        ([{"attacker": (0, 0)}, {"attacker": (0, 0), "r_effect": float("nan")}], ValueError, r"spoofers\[1\].r_effect"),
        ([{"attacker": (0, 0), "bias_law": "replay"}], ValueError, r"spoofers\[0\].bias_law"),
        ([{"attacker": (0, 0), "start_time": -1.0}], ValueError, r"spoofers\[0\].start_time"),
        ([{"attacker": (0, 0), "speed": 1.0}], TypeError, r"spoofers\[0\]: unknown setting 'speed'"),
        ([{"attacker": (0, 0)}] * 16, ValueError, "at most 15"),
    ],
)
def test_bad_spoofers_are_refused_naming_the_field(spoofers, kind, field):
    with pytest.raises(kind, match=field):
        make_scenario("paper", spoofers=spoofers)


def test_a_world_refuses_a_mission_with_more_spoofers_than_its_slots():
    w = World(make_scenario("paper"))
    with pytest.raises(ValueError, match="max_spoofers"):
        make_scenario("paper", spoofers=[{"attacker": (0, 0)}], max_spoofers=1)
    with pytest.raises(ValueError, match="spoofers: mission"):
        w.set_mission(make_scenario("paper", spoofers=[{"attacker": (0.0, 0.0)}]))


def test_random_missions_draw_further_spoofers_last():
    one = make_scenario("random", scenario_seed=7, num_agents=5)
    many = make_scenario("random", scenario_seed=7, num_agents=5, num_spoofers=(3, 3))
    assert len(many.spoofers) == 2 and many.max_spoofers == 3 and one.spoofers == ()
    assert dataclasses.replace(many, spoofers=(), max_spoofers=None) == one  # the first spoofer as drawn before
    counts = {len(make_scenario("random", scenario_seed=s, num_spoofers=(1, 3)).spoofers) for s in range(40)}
    assert counts == {0, 1, 2}
    with pytest.raises(ValueError, match="num_spoofers"):
        make_scenario("random", num_spoofers=(3, 2))


def test_bilevel_escapes_each_zone_it_detects_and_never_returns_to_one():
    """Two static zones on the paper's paths: every UAV detected inside a zone is out of it by its
    deadline, no UAV is inside a known zone after one, and every UAV arrives."""
    extra = [{"attacker": (360.0, 215.0), "r_effect": 35.0, "bias": (-10.0, 10.0)}]  # on uav_2's path
    env = uav_spoof_v0.parallel_env(scenario="paper", r_effect=40.0, spoofers=extra)
    ep = run_episode(env, baselines.make_policy("bilevel", env), 2)
    w = env.world
    assert w.zone_known[0].any(axis=0).all()  # both zones were met and detected
    assert ep["terminated"] and sum(ep["cost_zone_steps"]) == 0


def test_the_enclosing_circle_holds_both_circles_and_touches_each():
    from uavspoof_env.baselines.bilevel import enclosing_circle

    rng = np.random.default_rng(5)
    for _ in range(50):
        c1, c2 = rng.uniform(-50, 50, 2), rng.uniform(-50, 50, 2)
        r1, r2 = rng.uniform(1, 40, 2)
        c, R = enclosing_circle(c1, r1, c2, r2)
        gaps = [R - (np.linalg.norm(cc - c) + rr) for cc, rr in ((c1, r1), (c2, r2))]
        assert min(gaps) >= -1e-9  # holds both
        assert min(gaps) <= 1e-9  # and is no larger than it must be (touches the outer one)
    c, R = enclosing_circle(np.zeros(2), 10.0, np.array([1.0, 0.0]), 2.0)  # one inside the other
    assert R == 10.0 and np.array_equal(c, np.zeros(2))


def test_position_std_is_the_root_of_the_larger_eigenvalue():
    from uavspoof_env.baselines.bilevel import position_std

    rng = np.random.default_rng(3)
    L = rng.normal(size=(50, 4, 4))
    P = L @ L.transpose(0, 2, 1)
    upper = np.stack([P[:, i, j] for i in range(4) for j in range(i, 4)], 1)
    expected = np.sqrt(np.linalg.eigvalsh(P[:, :2, :2])[:, -1])
    np.testing.assert_allclose(position_std(upper), expected, rtol=1e-12)


def test_an_unknown_escape_rule_is_refused_naming_it():
    env = uav_spoof_v0.parallel_env(scenario="paper")
    with pytest.raises(ValueError, match="escape: 'fast'"):
        baselines.make_policy("bilevel", env, escape="fast")


def test_with_one_spoofer_auto_is_the_papers_escape_and_held_differs():
    env = uav_spoof_v0.parallel_env(scenario="paper")
    keys = ("steps", "arrival_step", "cost_zone_steps", "control_effort")
    runs = {e: run_episode(env, baselines.make_policy("bilevel", env, escape=e), 1) for e in ("auto", "paper", "held")}
    assert all(runs["auto"][k] == runs["paper"][k] for k in keys)
    assert runs["held"]["control_effort"] != runs["paper"]["control_effort"]
    assert runs["held"]["terminated"] and sum(runs["held"]["cost_zone_steps"]) == 0


@pytest.mark.parametrize("count,seed", [(2, 32), (3, 9), (3, 32)])
def test_held_escape_leaves_every_zone_by_its_deadline_where_the_papers_handover_does_not(count, seed):
    """Random missions (seeds of ``benchmarks/multi_spoofer.py``) where the paper's handover
    leaves zones late and re-enters them: with several zones the default, the held escape, leaves
    no step inside a known zone after a deadline, and every UAV arrives."""
    kw = {"scenario_seed": 4 * 10**9 + seed, "num_agents": 3 if seed % 2 else 5, "ramp_probability": 0.0}
    env = uav_spoof_v0.parallel_env(scenario="random", num_spoofers=count, **kw)
    paper = run_episode(env, baselines.make_policy("bilevel", env, escape="paper"), seed)
    policy = baselines.make_policy("bilevel", env)
    assert policy.hold
    held = run_episode(env, policy, seed)
    assert sum(paper["cost_zone_steps"]) > 0
    assert held["terminated"] and sum(held["cost_zone_steps"]) == 0
