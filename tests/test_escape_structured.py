"""The escape-structured set-up (docs/learned-policies.md#the-escape-structured-set-up): its neutral
action flies bilevel bit for bit, each action component changes only the escape decision it
names, bad settings and actions are refused by name, and it trains, loads and evaluates."""

import json
import pickle

import numpy as np
import pytest

from uavspoof_env import uav_spoof_v0
from uavspoof_env.agents.escape_structured import (
    ACTION,
    EXTRA_NAMES,
    NEUTRAL,
    OBS_DIM,
    EscapeBatch,
    EscapeStructure,
    EscapeStructuredPolicy,
    check_action,
)
from uavspoof_env.agents.evaluate import _make
from uavspoof_env.baselines.bilevel import BiLevel, rotate
from uavspoof_env.harness.batch_rollout import fly_batch
from uavspoof_env.learning.features import DIM
from uavspoof_env.sim.batch import scenario_config

SETTINGS = {"algo": "ppo", "setup": "escape_structured", "decision_interval": 5}
ARMED = DIM + EXTRA_NAMES.index("armed")  # the features' column: the action is in force
MISSIONS = [  # (scenario, overrides, reset seed)
    ("paper", {"r_effect": 30.0}, 0),
    # 5 UAVs, the bias ramping in: detected 76 steps after the entry, so bilevel rolls back and dashes
    ("random", {"scenario_seed": 2 * 10**9, "num_agents": 5, "ramp_probability": 1.0}, 0),
    ("random", {"scenario_seed": 2 * 10**9 + 5, "num_agents": 5, "ramp_probability": 1.0, "num_spoofers": 2}, 5),
]
ATTACK_FREE = ("paper", {"r_effect": 30.0, "attacker": (1e5, 1e5)}, 0)


def constant(action, seen=None):
    """A policy factory: the set-up with a model that always outputs ``action``; ``seen`` collects
    the features it was asked on."""

    def predict(x):
        if seen is not None:
            seen.append(x.copy())
        return np.tile(np.asarray(action, float), (len(x), 1))

    return lambda env: EscapeStructuredPolicy(predict, SETTINGS, env)


def fly(missions, factory):
    configs = [scenario_config(s, o) for s, o, _ in missions]
    return fly_batch(configs, [seed for *_, seed in missions], factory)


def comparable(rec: dict) -> dict:
    rec = dict(rec)
    rec.pop("wall_s")
    stats = {k: v for k, v in rec.pop("policy_stats").items() if "_ms" not in k}  # solve times aside
    return rec | {"policy_stats": stats}


def test_the_neutral_action_flies_bilevel_bit_for_bit():
    """Zeros: bilevel's margin, hold, dash heading and side, set at every decision where a UAV is
    engaged, and every record field equals bilevel's, on a paper mission, a late detection of a
    ramped bias (rollback and dash) and a mission of two spoofers (the held escape)."""
    seen: list[np.ndarray] = []
    structured = fly(MISSIONS, constant(NEUTRAL, seen))
    bilevel = fly(MISSIONS, lambda env: _make("bilevel", env))
    for m, a, b in zip(MISSIONS, structured, bilevel):
        assert comparable(a) == comparable(b), m
        assert b["attacked"], m  # a zone was met
    armed = sum(int((x[:, ARMED] > 0.5).sum()) for x in seen)
    assert armed > 50  # the overrides were set, to their neutral values, at many UAV-decisions


def test_a_wider_margin_changes_the_escape_and_no_flight_without_a_detection():
    """a_margin = 1 (40 m): the ESC's potential acts 40 m out (10 m for bilevel), so the paper
    flight differs; with the escape held, it runs on until the estimate is 40 m out of the zone. A
    mission whose zone no UAV meets is bilevel's whatever the action."""
    env = uav_spoof_v0.parallel_env(scenario="paper", r_effect=30.0)
    policy = constant([1.0, 1.0, 0.0, 0.0])(env)
    obs, _ = env.reset(seed=0)
    policy.reset(0)
    exits = []
    while env.agents:
        escaping = policy.base.escaping.copy()
        acts = policy.act(obs)
        raw = np.stack([obs[a] for a in env.possible_agents]).astype(float)
        ended = escaping & ~policy.base.escaping
        if ended.any():
            known, centres, radii = policy.base.zones(raw)
            D = np.linalg.norm(raw[:, policy.layout["x_hat"]][:, :2] - centres[:, 0], axis=1) - radii[:, 0]
            exits += D[ended].tolist()
        obs, *_ = env.step(acts)
    assert exits and all(40.0 <= d < 42.0 for d in exits)
    assert comparable(fly(MISSIONS[:1], constant([1.0, 0.0, 0.0, 0.0]))[0]) != comparable(
        fly(MISSIONS[:1], lambda env: _make("bilevel", env))[0]
    )
    free = comparable(fly([ATTACK_FREE], lambda env: _make("bilevel", env))[0])
    assert not free["attacked"]
    for action in (np.ones(4), -np.ones(4), [0.7, -0.2, 0.5, -0.9]):
        assert comparable(fly([ATTACK_FREE], constant(action))[0]) == free


def test_the_hold_makes_the_one_zone_escape_the_held_dash():
    """a_hold = 1 on a one-zone mission (bilevel escapes by the ESC there): from the first decision
    of the escape the UAV dashes, held until its estimate is out, so the ESC is solved only in the
    control periods before that decision."""
    structured = fly(MISSIONS[:1], constant([0.0, 1.0, 0.0, 0.0]))[0]
    bilevel = fly(MISSIONS[:1], lambda env: _make("bilevel", env))[0]
    assert bilevel["policy_stats"]["esc_solves"] > 100
    assert 0 < structured["policy_stats"]["esc_solves"] < SETTINGS["decision_interval"]


def _lockstep(scenario, overrides, seed, setup, steps, escape="auto"):
    """Two bilevels on the same observations (flown by the first); ``setup(b)`` sets the second's
    overrides before each act. Yields ``(step, bilevel A, bilevel B, action A, action B)``."""
    env = uav_spoof_v0.parallel_env(scenario=scenario, **overrides)
    a, b = BiLevel(env, escape=escape), BiLevel(env, escape=escape)
    obs, _ = env.reset(seed=seed)
    a.reset(seed)
    b.reset(seed)
    for k in range(steps):
        raw = np.stack([obs[n] for n in env.possible_agents]).astype(float)
        setup(b)
        ua, ub = a.act_array(raw), b.act_array(raw)
        yield k, a, b, ua, ub
        obs, *_ = env.step(dict(zip(env.possible_agents, ua.astype(np.float32))))
        if not env.agents:
            return


def test_the_dash_offset_turns_the_dash_and_nothing_else():
    """The held escape (a dash) with a heading offset: until the first escape both bilevels act
    alike, and at its first step the offset one's acceleration is the other's turned by the offset."""
    offset = 0.6
    first = None
    for k, a, _, ua, ub in _lockstep("paper", {"r_effect": 30.0}, 0, lambda b: b.override(dash_offset=offset), 1300, "held"):
        if not a.escaping.any():
            assert np.array_equal(ua, ub), k
            continue
        i = int(np.flatnonzero(a.escaping)[0])
        np.testing.assert_allclose(ub[i, :2], rotate(ua[i, :2], offset), atol=1e-12)
        others = np.arange(len(ua)) != i
        assert np.array_equal(ua[others], ub[others])
        first = k
        break
    assert first is not None


@pytest.mark.parametrize("side", [1, -1])
def test_the_side_changes_nothing_before_the_walk_round_it_sets(side):
    """A side asked for while the UAV escapes acts only on the walk round after the escape: the
    flight is bilevel's, step for step, until that walk round starts, and it then takes that side."""
    started = None
    for k, _, b, ua, ub in _lockstep("paper", {"r_effect": 30.0}, 0, lambda b: b.override(rows=b.escaping, side=side), 2500):
        if b.walk_side.any():
            assert set(b.walk_side[b.walk_side != 0].tolist()) == {side}
            started = k
            break
        assert np.array_equal(ua, ub), k
    assert started is not None


def test_the_forced_walk_round_goes_round_the_asked_way():
    """Flown by a side-overriding bilevel itself (paper mission, r_effect 50 m, whose targets pass
    inside the circle): each forced walk round brings the UAV's bearing round the zone to its
    target's the asked way, the long way (more than half a turn) where bilevel would take the other,
    and ends there."""
    walks = {}
    for side in (1, -1):
        env = uav_spoof_v0.parallel_env(scenario="paper", r_effect=50.0)
        p = BiLevel(env)
        obs, _ = env.reset(seed=0)
        p.reset(0)
        togo: dict[int, list[float]] = {}
        while env.agents:
            raw = np.stack([obs[n] for n in env.possible_agents]).astype(float)
            p.override(rows=p.escaping | p.held, side=side)
            acts = p.act_array(raw)
            for i in np.flatnonzero(p.walk_side).tolist():
                assert p.walk_side[i] == side
                togo.setdefault(i, []).append(float(p._togo[i]))  # the angle left to the target's bearing
            obs, *_ = env.step(dict(zip(env.possible_agents, acts.astype(np.float32))))
        assert togo, side
        for left in togo.values():
            assert left[-1] < 0.1 and left[-1] < left[0], side
        walks[side] = max(left[0] for left in togo.values())
    assert min(walks.values()) < np.pi < max(walks.values())  # one side the short way, the other the long way


def test_bad_settings_actions_and_overrides_are_refused_by_name():
    for kwargs, match in (
        ({"margin_low": -1.0}, r"escape_structure.margin_low: .*-1.0"),
        ({"margin_low": 30.0, "margin_high": 20.0}, r"margin_low.*30.0.*20.0"),
        ({"max_dash_offset_deg": 120.0}, r"max_dash_offset_deg: in \[0, 90\] deg, got 120.0"),
        ({"band": 1.0}, r"escape_structure.band: in \[0, 1\), got 1.0"),
        ({"band": True}, r"escape_structure.band: a finite number, got True"),
        ({"margin_high": float("nan")}, r"escape_structure.margin_high: a finite number, got nan"),
    ):
        with pytest.raises(ValueError, match=match):
            EscapeStructure(**kwargs)
    with pytest.raises(ValueError, match=r"unknown setting 'margin'"):
        EscapeStructure.from_settings({"margin": 20.0})
    with pytest.raises(ValueError, match=r"must hold bilevel's escape margin 10.0"):
        EscapeStructure(margin_low=15.0).check_margin(10.0)
    with pytest.raises(ValueError, match=r"row 1, hold \(a\[1\]\) = nan"):
        check_action([[0, 0, 0, 0], [0, np.nan, 0, 0]], 2)
    with pytest.raises(ValueError, match=r"shape \(3, 4\), got shape \(3, 2\)"):
        check_action(np.zeros((3, 2)), 3)
    np.testing.assert_array_equal(check_action([[2.0, -3.0, 0.5, 0.0]], 1), [[1.0, -1.0, 0.5, 0.0]])  # clipped

    env = uav_spoof_v0.parallel_env(scenario="paper")
    p = BiLevel(env)
    for kwargs, match in (
        ({"margin": -1.0}, r"margin: a finite margin >= 0 m, got -1.0 for row 0"),
        ({"margin": [10.0, np.inf, 10.0]}, r"margin: .*got inf for row 1"),
        ({"hold": 2}, r"hold: one of \(-1, 0, 1\), got 2.0 for row 0"),
        ({"hold": True}, r"hold: one of \(-1, 0, 1\), got True"),
        ({"dash_offset": 2.0}, r"dash_offset: a finite angle within \+-pi/2 rad, got 2.0"),
        ({"side": [0, 0.5, 0]}, r"side: one of \(-1, 0, 1\), got 0.5 for row 1"),
        ({"margin": [10.0, 20.0]}, r"margin: a number or one per row \(3\), got shape \(2,\)"),
    ):
        with pytest.raises(ValueError, match=match):
            p.override(**kwargs)
    with pytest.raises(ValueError, match="dash_offset"):
        p.override(margin=20.0, dash_offset=5.0)
    assert np.all(p.escape_margin == 10.0)  # a refused call sets nothing
    p.override(rows=[2], margin=25.0, side=-1)
    assert p.escape_margin.tolist() == [10.0, 10.0, 25.0] and p.side.tolist() == [0, 0, -1]
    p.reset(0)
    assert p.escape_margin.tolist() == [10.0] * 3 and not p.side.any()  # every episode starts neutral

    batch = EscapeBatch(1, "paper", max_steps=20)
    batch.reset(seed=0)
    with pytest.raises(ValueError, match="uav_1"):
        batch.step(np.array([[0, 0, 0, 0], [0, 0, np.nan, 0], [0, 0, 0, 0]]))
    with pytest.raises(ValueError, match="base"):
        EscapeBatch(1, "paper", base=object())


def test_the_batch_observes_the_escape_and_reports_where_its_action_acted():
    """On the paper mission (r_effect 50 m): features of OBS_DIM, the zone's geometry and deadline
    among them once detected, and ``corrected`` exactly at the engaged decisions."""
    batch = EscapeBatch(1, "paper", r_effect=50.0, max_steps=1300)
    feats = batch.reset(seed=0)
    assert feats.shape == (3, OBS_DIM) and batch.action_dim == len(ACTION)
    low, high = batch.observation_bounds()
    engaged = 0
    for _ in range(260):
        armed = feats[:, ARMED] > 0.5
        out = batch.step(np.full((3, 4), 0.3))
        assert np.array_equal(out["corrected"][0], armed)
        if armed.any():
            engaged += 1
            f = feats[armed]
            assert np.all(f[:, 13] == 1.0) and np.all(f[:, DIM + EXTRA_NAMES.index("r_effect")] == 0.5)  # known, 50 m
            assert np.any(f[:, 17] > 0.0)  # the time to the escape deadline
        feats = out["features"]
        assert np.all(feats >= low) and np.all(feats <= high)
        if out["terminated"].any() or out["truncated"].any():
            break
    assert engaged > 5


def test_a_checkpointed_training_env_steps_on_as_the_uninterrupted_one():
    """A checkpoint taken while an override is set (bilevel's state, the overrides, the features of
    the decision) restores a fresh env that steps on to the same features."""
    pytest.importorskip("stable_baselines3")
    from uavspoof_env.agents.envs import make_training_env, set_training_env_state, training_env_state

    rng = np.random.default_rng(3)
    actions = [rng.uniform(-1, 1, (3, 4)).astype(np.float32) for _ in range(800)]
    env = make_training_env("escape_structured", 1, 4)
    env.reset()
    k = 0
    while not (env.batch.base.policies[0].escape_margin != 10.0).any():
        env.step(actions[k])
        k += 1
    state = pickle.loads(pickle.dumps(training_env_state(env)))  # as a checkpoint writes it
    assert "baselines" in state[0] and "_extras" in state[0]["learning"]
    rest = [env.step(a)[0] for a in actions[k : k + 60]]
    again = make_training_env("escape_structured", 1, 4)
    again.reset()
    set_training_env_state(again, state)
    for a, expected in zip(actions[k : k + 60], rest):
        assert np.array_equal(again.step(a)[0], expected)


def test_train_load_and_fly_as_in_training(tmp_path):
    """`uavspoof train --setup escape_structured` (SB3 PPO, a few hundred agent-steps): the run
    folder loads as an escape-structured policy, which flies the paper interface exactly as the
    learning interface does with the same network, detection and escape included."""
    pytest.importorskip("stable_baselines3")
    from uavspoof_env.agents import load_policy
    from uavspoof_env.agents.train import train
    from uavspoof_env.learning.batch import learning_config

    out = tmp_path / "es"
    train("ppo", "escape_structured", 300, 0, out, n_worlds=1, checkpoint_every=10_000, progress_bar=False)
    settings = json.loads((out / "settings.json").read_text())
    assert settings["setup"] == "escape_structured" and settings["escape_structure"] == EscapeStructure().as_dict()
    env = uav_spoof_v0.parallel_env(scenario=learning_config("paper", {"r_effect": 50.0}))
    pol = load_policy(out, env)
    assert isinstance(pol, EscapeStructuredPolicy)
    batch = EscapeBatch(1, env.config, decision_interval=5)
    feats = batch.reset(seed=4)
    obs, _ = env.reset(seed=4)
    pol.reset(4)
    engaged = 0
    for _ in range(200):  # decisions, past the detection
        a = pol.forward(feats)
        engaged += int((feats[:, ARMED] > 0.5).any())
        feats = batch.step(a)["features"]
        for _ in range(5):
            obs, *_ = env.step(pol.act(obs))
        assert np.array_equal(env.world.x, batch.world.x)
    assert engaged > 0


def test_train_refuses_what_the_set_up_cannot_fly(tmp_path):
    pytest.importorskip("stable_baselines3")
    from uavspoof_env.agents.policy import read_settings
    from uavspoof_env.agents.train import parse_escape, train

    with pytest.raises(ValueError, match=r"escape_structure.band: in \[0, 1\), got 2.0"):
        train("ppo", "escape_structured", 300, 0, tmp_path / "a", escape_structure={"band": 2.0}, progress_bar=False)
    with pytest.raises(ValueError, match="only for setup 'escape_structured'"):
        train("ppo", "engaged", 300, 0, tmp_path / "b", escape_structure={"band": 0.5}, progress_bar=False)
    with pytest.raises(ValueError, match="coordination: .*needs 'policy'"):
        train("ppo", "escape_structured", 300, 0, tmp_path / "c", coordination="env", progress_bar=False)
    assert not any((tmp_path / d).exists() for d in "abc")
    assert parse_escape(["margin_high=30", "band=0.5"]) == {"margin_high": 30.0, "band": 0.5}
    with pytest.raises(ValueError, match="KEY one of"):
        parse_escape(["margin=30"])
    with pytest.raises(ValueError, match="max_dash_offset_deg must be a number"):
        parse_escape(["max_dash_offset_deg=wide"])
    (tmp_path / "settings.json").write_text(
        json.dumps(SETTINGS | {"escape_structure": {"margin_low": 12.0, "margin_high": 11.0}})
    )
    with pytest.raises(ValueError, match=r"settings.json: escape_structure.margin_low"):
        read_settings(tmp_path / "settings.json")


def test_paired_rewards_are_zero_with_the_neutral_action():
    """The paired env over the escape-structured batch: with the neutral action the learner's worlds
    fly bilevel exactly as the twin does, so every paired reward is 0, and `corrected` marks the
    decisions where a UAV was engaged."""
    pytest.importorskip("stable_baselines3")
    from uavspoof_env.agents.paired import PairedVecEnv

    env = PairedVecEnv("escape_structured", n_worlds=1, seed=5, num_agents=3)
    assert env.observation_space.shape == (OBS_DIM,) and env.action_space.shape == (4,)
    env.reset()
    corrected = done = 0
    for _ in range(700):
        env.step_async(np.zeros((3, 4), np.float32))
        _, r, d, infos = env.step_wait()
        assert np.all(r == 0.0)
        corrected += sum(i["corrected"] for i in infos)
        done += int(d.any())
        if done:
            break
    assert done and corrected > 0


def test_a_benchmarl_run_loads_and_flies_over_bilevel(tmp_path):
    """The BenchMARL route (MAPPO, one short iteration): the TorchRL env of the set-up, its mapping's
    settings in the run folder, and the saved policy flies the paper interface as an
    escape-structured policy."""
    pytest.importorskip("benchmarl")
    from torchrl.envs.utils import check_env_specs

    from uavspoof_env import uav_spoof_v1
    from uavspoof_env.agents import load_policy
    from uavspoof_env.agents.benchmarl import LearningTorchEnv, train

    env = LearningTorchEnv(n_worlds=2, seed=0, setup="escape_structured")
    assert env.batch.action_dim == len(ACTION) and env.batch.obs_dim == OBS_DIM
    check_env_specs(env)
    with pytest.raises(ValueError, match="only for setup 'escape_structured'"):
        train("mappo", 400, 0, tmp_path / "x", n_worlds=2, progress_bar=False, escape_structure={"band": 0.5})
    train(
        "mappo",
        400,
        0,
        tmp_path / "es",
        n_worlds=2,
        progress_bar=False,
        setup="escape_structured",
        escape_structure={"margin_high": 30.0},
    )
    par = uav_spoof_v1.raw_env("paper", max_steps=20).par
    pol = load_policy(tmp_path / "es", par)
    assert isinstance(pol, EscapeStructuredPolicy) and pol.structure.margin_high == 30.0
    obs, _ = par.reset(seed=0)
    pol.reset(0)
    acts = pol.act(obs)
    assert all(par.action_space(k).contains(v) for k, v in acts.items())
