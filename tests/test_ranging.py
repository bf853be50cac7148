"""Inter-UAV ranging: a sensor only (the flight is the same with it on or off), ranges and
broadcasts as the true geometry gives them, its noise and losses on their own generators, its
settings checked by name."""

import numpy as np
import pytest
from scipy import stats

from uavspoof_env import World, make_scenario, uav_spoof_v0
from uavspoof_env.sim import kernel
from uavspoof_env.sim.observation import config_layout, layout

STEPS = 40


def _fly(seed=0, steps=STEPS, **settings):
    """(observations, infos) of every step of a `paper` mission flown with zero actions."""
    env = uav_spoof_v0.parallel_env(scenario="paper", r_effect=50.0, **settings)
    obs, infos = env.reset(seed=seed)
    out = [(obs, infos)]
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        act = {a: rng.uniform(-1, 1, env._dim) for a in env.agents}
        obs, _, _, _, infos = env.step(act)
        out.append((obs, infos))
    return env, out


def test_off_the_observation_and_the_world_are_as_without_it():
    cfg = make_scenario("paper")
    assert not cfg.ranging
    w = World(cfg, n_worlds=2)
    assert w.gps.shape[0] == 0 and w.obs_dim == layout(3)["zones"].stop
    assert set(config_layout(cfg)) == set(layout(3))


def test_ranging_changes_no_flight():
    """The same seed flies the same mission with ranging on: the observation before the ranging
    fields and every info are equal, step by step."""
    _, off = _fly(ranging=False)
    env, on = _fly(ranging=True, range_noise=0.3, range_drop=0.2)
    n = layout(3)["zones"].stop
    for (o1, i1), (o2, i2) in zip(off, on):
        for a in o1:
            np.testing.assert_array_equal(o1[a], o2[a][:n])
            for key in i1[a]:
                np.testing.assert_array_equal(np.asarray(i1[a][key]), np.asarray(i2[a][key]))


def test_ranges_and_broadcasts_are_the_true_geometry_and_the_gps_readings():
    env, steps = _fly(ranging=True, range_noise=0.0, range_max=250.0)
    lay, agents = config_layout(env.config), env.possible_agents
    nb = env.world.neighbours
    live_seen = dropped_seen = 0
    for obs, infos in steps[1:]:
        for i, a in enumerate(agents):
            o, x_i = obs[a], np.asarray(infos[a]["x"][:2])
            # the reading is the position, the spoofer's bias and the GPS noise (Eq. (1b))
            assert np.linalg.norm(o[lay["gps"]] - (x_i + np.asarray(infos[a]["d"]))) < 6 * np.sqrt(
                env.config.array("Sigma_G").max()
            )
            for m, j in enumerate(nb[i]):
                x_j = np.asarray(infos[agents[j]]["x"][:2])
                true = np.linalg.norm(x_i - x_j)
                rng_m, mask = o[lay["neighbour_range"]][m], o[lay["range_mask"]][m]
                broadcast = o[lay["neighbour_gps"]][2 * m : 2 * m + 2]
                if true <= 250.0:
                    live_seen += 1
                    assert mask == 1.0 and rng_m == pytest.approx(true, abs=1e-3)
                    np.testing.assert_array_equal(broadcast, obs[agents[j]][lay["gps"]])
                else:
                    dropped_seen += 1
                    assert mask == 0.0 and rng_m == 0.0 and not broadcast.any()
    assert live_seen and dropped_seen  # both kinds of link were seen


def test_range_noise_has_its_law_and_losses_their_rate():
    cfg = make_scenario("paper", ranging=True, range_noise=0.3, range_drop=0.25, range_max=1e4)
    w = World(cfg, n_worlds=64)
    w.seed(7)
    w.reset()
    lay, nb = config_layout(cfg), w.neighbours
    errors, lost, links = [], 0, 0
    rng = np.random.default_rng(7)
    for _ in range(20):
        w.step(rng.uniform(-1, 1, (64, 3, 3)))
        obs, r = w.observations(), w.fields[:, :, kernel.POS : kernel.POS + 2]
        true = np.linalg.norm(r[:, :, None, :] - r[:, np.maximum(nb, 0)], axis=-1)
        mask = obs[..., lay["range_mask"]] > 0
        errors.append((obs[..., lay["neighbour_range"]] - true)[mask])
        lost += (~mask).sum()
        links += mask.size
    e = np.concatenate(errors)
    assert stats.kstest(e / 0.3, "norm").pvalue > 0.01  # float32 observations: rounding far below 0.3 m
    assert stats.binomtest(int(lost), links, 0.25).pvalue > 0.01


def test_ranging_is_deterministic_and_a_world_of_a_batch_flies_its_own_seed():
    cfg = make_scenario("paper", ranging=True, range_noise=0.2, range_drop=0.1)
    runs = []
    for _ in range(2):
        w = World(cfg, n_worlds=3)
        w.seed([11, 12, 13])
        w.reset()
        for _ in range(10):
            w.step(np.zeros((3, 3, 3)))
        runs.append(w.observations().copy())
    np.testing.assert_array_equal(runs[0], runs[1])
    alone = World(cfg, n_worlds=1)
    alone.seed([12])
    alone.reset()
    for _ in range(10):
        alone.step(np.zeros((1, 3, 3)))
    np.testing.assert_array_equal(alone.observations()[0], runs[0][1])


@pytest.mark.parametrize(
    "setting,value,error",
    [("ranging", "yes", TypeError), ("range_noise", -0.1, ValueError), ("range_max", 0.0, ValueError),
     ("range_drop", 1.0, ValueError), ("range_drop", float("nan"), ValueError)],
)  # fmt: skip
def test_bad_ranging_settings_are_refused_by_name(setting, value, error):
    with pytest.raises(error, match=setting):
        make_scenario("paper", **{setting: value})


def test_the_threaded_step_writes_the_same_ranging_fields():
    cfg = make_scenario("paper", ranging=True, range_noise=0.2, range_drop=0.1)
    out = []
    for threads in (1, 2):
        w = World(cfg, n_worlds=2048, num_threads=threads)  # 6,144 UAVs: two threads are used
        w.seed(5)
        w.reset()
        rng = np.random.default_rng(5)
        for _ in range(3):
            w.step(rng.uniform(-1, 1, (2048, 3, 3)))
        out.append(w.observations().copy())
        w.close()
    np.testing.assert_array_equal(out[0], out[1])


# --- the team monitor on the ranges --------------------------------------------------------------


def test_the_team_monitor_needs_ranging_and_adds_its_fields_only_when_on():
    with pytest.raises(ValueError, match=r"team_monitor: True needs ranging=True"):
        make_scenario("paper", team_monitor=True)
    assert "team_S" not in config_layout(make_scenario("paper", ranging=True))
    lay = config_layout(make_scenario("paper", ranging=True, team_monitor=True))
    assert [lay[k].stop - lay[k].start for k in ("team_S", "team_alarm", "team_verdict")] == [1, 1, 1]


def test_the_team_monitor_changes_no_other_field():
    _, ranging = _fly(ranging=True, range_noise=0.3)
    env, team = _fly(ranging=True, range_noise=0.3, team_monitor=True)
    n = config_layout(env.config)["team_S"].start
    for (o1, _), (o2, _) in zip(ranging, team):
        for a in o1:
            np.testing.assert_array_equal(o1[a], o2[a][:n])


def test_the_team_monitor_alarms_at_its_budget_without_attack():
    """End to end, with the simulated GPS noise and ranges: at a budget of 360 onsets per UAV-hour
    (one per 100 steps at dt = 0.1 s) the UAVs' CUSUMs alarm at that rate, within a Poisson band."""
    cfg = make_scenario("paper", bias=(0.0, 0.0), attacker=(1e6, 1e6), ranging=True, team_monitor=True,
                        team_false_alarms=360.0, range_max=1e4)  # fmt: skip
    w = World(cfg, n_worlds=64)
    w.seed(3)
    w.reset()
    col = config_layout(cfg)["team_alarm"].start
    rng, alarms, steps = np.random.default_rng(3), 0, 400
    for _ in range(steps):
        w.step(rng.uniform(-0.2, 0.2, (64, 3, 3)))
        alarms += int(w.observations()[..., col].sum())
    expected = 64 * 3 * steps / 100
    assert stats.poisson.cdf(alarms, expected) > 0.001 and stats.poisson.sf(alarms, expected) > 0.001, (alarms, expected)


def test_the_team_monitor_isolates_the_spoofed_uav():
    from uavspoof_env import baselines

    env = uav_spoof_v0.parallel_env(scenario="paper", r_effect=30.0, ranging=True, team_monitor=True)
    policy = baselines.make_policy("pd_only", env)  # never reacts: the flight goes through the zone
    obs, infos = env.reset(seed=1)
    policy.reset(1)
    col = config_layout(env.config)["team_verdict"].start
    entered, isolated, accused = None, None, set()
    k = 0
    while env.agents:
        obs, _, _, _, infos = env.step(policy.act(obs))
        k += 1
        for a in obs:
            if obs[a][col] == 1.0:
                accused.add(a)
                if a == "uav_1" and isolated is None:
                    isolated = k
        if entered is None and infos["uav_1"]["in_zone"]:
            entered = k
    assert entered is not None and isolated is not None and isolated - entered <= 2
    assert accused == {"uav_1"}


# --- the team monitor gating GPS -----------------------------------------------------------------


def test_gps_monitor_team_needs_the_team_monitor():
    with pytest.raises(ValueError, match=r"gps_monitor: 'team' needs team_monitor=True"):
        make_scenario("paper", ranging=True, gps_monitor="team")
    with pytest.raises(ValueError, match="gps_monitor"):
        make_scenario("paper", gps_monitor="both")
    assert make_scenario("paper").gps_monitor == "paper"


def _bilevel_error(gps_monitor: str, seed: int = 0, **settings) -> tuple[bool, float]:
    """``bilevel`` on one `paper` mission: whether it completed, and the largest end error (m)."""
    from uavspoof_env import baselines
    from uavspoof_env.harness.batch_rollout import fly_batch
    from uavspoof_env.sim.batch import scenario_config

    cfg = scenario_config("paper", {"ranging": True, "team_monitor": True, "gps_monitor": gps_monitor, **settings})
    (rec,) = fly_batch([cfg], [seed], lambda env: baselines.make_policy("bilevel", env),
                       lambda w, e: {"error_m": float(np.hypot(*(w.r[e] - w.r_hat[e]).T).max())})  # fmt: skip
    return rec["terminated"], rec["error_m"]


def test_bilevel_on_the_team_monitor_completes_against_the_stealthy_attacker():
    """The stealthy attacker keeps the paper's statistic below its threshold and drags the estimate
    away; the team's verdict takes GPS out, the escape runs, and GPS comes back once the links agree."""
    stealthy = {"bias": (30.0 / np.sqrt(2), 30.0 / np.sqrt(2)), "bias_law": "stealthy", "stealth_margin": 0.1}
    paper_done, paper_error = _bilevel_error("paper", **stealthy)
    team_done, team_error = _bilevel_error("team", **stealthy)
    assert not paper_done and paper_error > 100.0
    assert team_done and team_error < 5.0


def test_a_rejected_reading_is_taken_back_out_of_the_estimate():
    """pd_only through the zone with the team gate: on the step the verdict finds uav_1 spoofed, the
    step's reading is marked untrusted after the fact (without the take-back it stays trusted: this
    assertion fails) and the estimate moves no more than a GPS-denied step moves it."""
    from uavspoof_env import baselines

    env = uav_spoof_v0.parallel_env(scenario="paper", r_effect=30.0, bias=(4.0, 4.0), ranging=True, team_monitor=True,
                                    gps_monitor="team")  # fmt: skip
    policy = baselines.make_policy("pd_only", env)
    obs, infos = env.reset(seed=2)
    policy.reset(2)
    col = config_layout(env.config)["team_verdict"].start
    before = None
    while env.agents:
        err = np.asarray(infos["uav_1"]["x"][:2]) - np.asarray(infos["uav_1"]["x_hat"][:2])
        obs, _, _, _, infos = env.step(policy.act(obs))
        if obs["uav_1"][col] == 1.0:
            after = np.asarray(infos["uav_1"]["x"][:2]) - np.asarray(infos["uav_1"]["x_hat"][:2])
            before = err
            break
    assert before is not None, "uav_1 was never found spoofed"
    assert np.linalg.norm(after - before) < 0.5
    assert not infos["uav_1"]["gps_trusted"]


def test_bilevel_names_the_monitor_it_flies_on():
    """``BiLevel(monitor=...)`` must match the environment's ``gps_monitor``: the alarm it reacts to
    is the one the on-board estimator gates GPS with."""
    from uavspoof_env.baselines.bilevel import BiLevel

    team = uav_spoof_v0.parallel_env(scenario="paper", ranging=True, team_monitor=True, gps_monitor="team")
    paper = uav_spoof_v0.parallel_env(scenario="paper")
    assert BiLevel(team, monitor="team").monitor == "team"
    assert BiLevel(paper).monitor == "paper" and BiLevel(paper, monitor="paper").monitor == "paper"
    with pytest.raises(ValueError, match="monitor: 'team' needs the environment made with gps_monitor='team'"):
        BiLevel(paper, monitor="team")
    with pytest.raises(ValueError, match="monitor: 'paper' needs .* this one has gps_monitor='team'"):
        BiLevel(team, monitor="paper")
