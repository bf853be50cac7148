"""The stages of the compiled step, called as plain Python: the UAV stages (uavspoof_env.sim.stages)
against the paper's matrix forms, the task (uavspoof_env.sim.task) against its formulas and truth
tables and against the world's step outcome, and the observation writer against
``observation.layout``, field by field."""

import itertools
import math

import numpy as np
import pytest

from uavspoof_env import make_scenario
from uavspoof_env.core import bezier, consensus, detector, estimator, model, spoofer
from uavspoof_env.sim import kernel, observation, stages, task
from uavspoof_env.sim.observation import layout
from uavspoof_env.sim.world import World

DT = 0.1
M = model.system_matrices(DT)
A, B, C, D, C_G, C_I = (M[k] for k in ("A", "B", "C", "D", "C_G", "C_I"))
Q_R, Q_V, SIGMA_G, SIGMA_I = (1e-4, 3e-4), (2.5e-3, 1e-3), (1.0, 2.0), (0.01, 0.04)  # different axes
SIGMA_W = np.diag(Q_R + Q_V)
SIGMA_Y = np.diag(SIGMA_G + SIGMA_I)
KAPPA = tuple(estimator.axis_imu_gain(np.array(Q_V), np.array(SIGMA_I)))


def _cases(n=25, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        a, c = rng.uniform(0.05, 40.0, 2), rng.uniform(1e-3, 4.0, 2)
        b = rng.uniform(-0.9, 0.9, 2) * np.sqrt(a * c)
        yield rng, (a[0], a[1], b[0], b[1], c[0], c[1])


def _matrix(P):
    """The 4x4 ``P_k`` of a per-axis tuple ``(a^x, a^y, b^x, b^y, c^x, c^y)``."""
    return kernel.covariance_matrices(np.array([P], dtype=float))[0]


def _t(v):
    return tuple(float(e) for e in v)


# the UAV stages ------------------------------------------------------------------------------------
def test_plant_is_the_governor_then_eq_1a():
    rng = np.random.default_rng(1)
    for _ in range(50):
        x, u, w = rng.normal(0, 4, 4), rng.normal(0, 3, 2), rng.normal(0, 0.1, 4)
        u_applied, x_next = stages.plant(_t(x), _t(u), _t(w), DT, 5.0, 2.0)
        ref_u = model.velocity_governor_rows(x[2:], u, DT, 5.0, 2.0)
        np.testing.assert_allclose(u_applied, ref_u, rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(x_next, model.plant_step(x, np.array(u_applied), w, A, B), rtol=1e-13, atol=1e-14)
        assert math.hypot(*u_applied) <= 2.0 + 1e-12


def test_sensors_are_eqs_1b_1c_and_the_imu_innovation_for_any_estimate():
    rng = np.random.default_rng(2)
    for _ in range(30):
        x, x_prev, d, u = rng.normal(0, 5, 4), rng.normal(0, 5, 4), rng.normal(0, 10, 2), rng.normal(0, 2, 2)
        v_G, v_I, x_hat = rng.normal(0, 1, 2), rng.normal(0, 0.1, 2), rng.normal(0, 5, 4)
        y_G, innov_I = stages.sensors(_t(x), _t(x_prev), _t(d), _t(u), _t(v_G), _t(v_I), DT)
        np.testing.assert_allclose(y_G, model.gps_measurement(x, d, v_G, C_G), atol=1e-13)
        y_I = model.imu_measurement(x, x_prev, v_I, C_I)
        ref = y_I - C_I @ (estimator.predict(x_hat, u, A, B) - x_hat)  # y^I - C^I (A x_hat + B u - x_hat)
        np.testing.assert_allclose(innov_I, ref, atol=1e-13)


def test_detect_is_eqs_9_to_11_on_the_matrix_forms():
    for rng, P in _cases():
        x_hat, u, y_G, S_prev = rng.normal(0, 5, 4), rng.normal(0, 2, 2), rng.normal(0, 20, 2), rng.uniform(0, 30)
        prior, AP, d_hat, S = stages.detect(_t(x_hat), _t(u), _t(y_G), P, S_prev, Q_R, SIGMA_G, DT, 0.7)
        x_prior = estimator.predict(x_hat, u, A, B)
        np.testing.assert_allclose(prior, x_prior, atol=1e-13)
        APA = A @ _matrix(P) @ A.T
        np.testing.assert_allclose(AP, [APA[0, 0], APA[1, 1], APA[0, 2], APA[1, 3]], rtol=1e-12)
        np.testing.assert_allclose(d_hat, detector.attack_estimate(y_G, x_prior, C_G), atol=1e-12)
        P_d = detector.attack_covariance(_matrix(P), A, C_G, SIGMA_W, SIGMA_Y[:2, :2])
        ref_S = 0.7 * S_prev + detector.chi2_statistic(np.array(d_hat), P_d)
        assert S == pytest.approx(ref_S, rel=1e-12)


@pytest.mark.parametrize("trusted", [True, False])
def test_estimate_is_the_gain_law_eq_6_and_eq_7_on_the_matrix_forms(trusted):
    for rng, P in _cases(seed=3):
        x_hat, u, y_G, y_I = rng.normal(0, 5, 4), rng.normal(0, 2, 2), rng.normal(0, 20, 2), rng.normal(0, 0.3, 2)
        prior, AP, d_hat, _ = stages.detect(_t(x_hat), _t(u), _t(y_G), P, 0.0, Q_R, SIGMA_G, DT, 0.5)
        innov_I = _t(y_I - DT * u)
        x_new, P_new = stages.estimate(prior, AP, P, d_hat, innov_I, trusted, KAPPA, Q_R, Q_V, SIGMA_G, SIGMA_I)
        K = estimator.gain(_matrix(P), np.array(trusted), A, C, D, SIGMA_W, SIGMA_Y)
        np.testing.assert_allclose(
            x_new, estimator.update_estimate(x_hat, u, y_G, y_I, K, A, B, C_G, C_I), rtol=1e-12, atol=1e-12
        )
        P_ref = estimator.update_covariance(_matrix(P), K, A, C, D, SIGMA_W, SIGMA_Y)
        np.testing.assert_allclose(_matrix(P_new), P_ref, rtol=1e-11, atol=1e-14)


def test_estimate_gps_is_eq_6_with_the_gain_given():
    for rng, P in _cases(seed=4):
        x_gps, u, y_G, y_I = rng.normal(0, 5, 4), rng.normal(0, 2, 2), rng.normal(0, 20, 2), rng.normal(0, 0.3, 2)
        K = estimator.gain(_matrix(P), np.array(True), A, C, D, SIGMA_W, SIGMA_Y)
        K_gps = (K[0, 0], K[1, 1], K[2, 0], K[3, 1])  # (k_r^x, k_r^y, k_v^x, k_v^y)
        got = stages.estimate_gps(_t(x_gps), _t(u), _t(y_G), _t(y_I - DT * u), K_gps, KAPPA, DT)
        np.testing.assert_allclose(got, estimator.update_estimate(x_gps, u, y_G, y_I, K, A, B, C_G, C_I), rtol=1e-12, atol=1e-12)


def test_spoof_injects_the_bias_inside_the_zone_ramping_in():
    zone, bias = (200.0, 200.0, 30.0), (10.0, -5.0)
    assert stages.spoof((0.0, 0.0, 1.0, 1.0), zone, 7.0, bias, 0.0) == (False, 0.0, (0.0, 0.0))
    assert stages.spoof((200.0, 230.0, 0.0, 0.0), zone, 0.0, bias, 0.0) == (True, 1.0, bias)  # on the boundary: inside
    assert stages.spoof((210.0, 200.0, 0.0, 0.0), zone, 4.0, bias, 10.0) == (True, 5.0, (5.0, -2.5))  # half-way up the ramp
    assert stages.spoof((210.0, 200.0, 0.0, 0.0), zone, 40.0, bias, 10.0) == (True, 41.0, bias)


def test_coordination_input_is_eq_5_on_the_estimate():
    zone, rho, k_e, k_s = (50.0, 50.0, 20.0), 1 / 1500, 5e-5, 0.02
    for target, r_hat, dis, alarm, known in [
        ((10.0, 0.0), (0.0, 0.0), 0.001, False, False),
        ((10.0, 0.0), (0.0, 0.0), -0.002, True, False),  # alarm: z_hat on
        ((50.0, 55.0), (0.0, 0.0), 0.0, False, True),  # known zone holds the target: z_hat on
        ((0.0, 0.0), (300.0, 400.0), 0.0, False, True),  # far behind, target outside the zone: z = 0
    ]:
        err = math.hypot(target[0] - r_hat[0], target[1] - r_hat[1])
        attacked = alarm or (known and math.hypot(target[0] - 50.0, target[1] - 50.0) <= 20.0)
        ref = max(-k_e * err - k_s * dis + rho + attacked * k_e * err, 0.0)
        hit = known and bool(spoofer.in_zone(target[0], target[1], *zone))  # the kernel's test of each known zone
        assert stages.coordination_input(target, r_hat, dis, alarm, hit, rho, k_e, k_s) == pytest.approx(ref, abs=1e-18)
    assert stages.coordination_input((0.0, 0.0), (300.0, 400.0), 0.0, False, False, rho, k_e, k_s) == 0.0


def test_target_is_the_bezier_point():
    ctrl = np.array([[0.0, 0.0], [100.0, 300.0], [250.0, -50.0], [400.0, 400.0]])
    coef = bezier.power_basis(ctrl)
    for s in (0.0, 0.3, 0.77, 1.0):
        np.testing.assert_allclose(stages.target(_t(coef[:, 0]), _t(coef[:, 1]), s), bezier.point(ctrl, s), atol=1e-10)


def test_scaled_noise_splits_w_v_G_v_I():
    n, sd = tuple(range(1, 9)), (0.5,) * 4 + (2.0,) * 2 + (0.1,) * 2
    w, v_G, v_I = stages.scaled_noise(n, sd)
    assert w == (0.5, 1.0, 1.5, 2.0) and v_G == (10.0, 12.0) and v_I == pytest.approx((0.7, 0.8))


# the task ------------------------------------------------------------------------------------------
def test_gps_trust_gate_truth_table():
    deny_zone = (0.0, 0.0, 40.0)
    inside_r_hat, outside_r_hat = (10.0, 0.0), (100.0, 0.0)
    for alarm, known, deny_known, inside in itertools.product((False, True), repeat=4):
        r_hat = inside_r_hat if inside else outside_r_hat
        want = (not inside) if (deny_known and known) else (not alarm)
        in_deny = bool(spoofer.in_zone(r_hat[0], r_hat[1], *deny_zone))
        assert task.gps_trusted(alarm, known, deny_known, in_deny) == want, (alarm, known, deny_known, inside)


def test_attacker_becomes_known_on_a_detection_inside_the_zone():
    for known, alarm, inside in itertools.product((False, True), repeat=3):
        assert task.attacker_known(known, alarm, inside) == (known or (alarm and inside))


def test_arrival_needs_s_1_and_the_arrival_radius():
    goal, r2 = (100.0, 50.0), 5.0**2
    assert task.arrived(1.0, (103.0, 54.0), goal, r2)  # exactly on the radius
    assert not task.arrived(1.0, (103.0, 54.01), goal, r2)
    assert not task.arrived(0.999, (100.0, 50.0), goal, r2)  # at the goal, target not yet
    assert task.tracking_error((3.0, 4.0), (0.0, 0.0, 9.0, 9.0)) == 5.0


def test_costs():
    zeta, x = (10.0, 10.0), (0.0, 0.0, 0.0, 0.0)
    near, far = (9.9, -9.9), (0.0, 10.5)
    assert task.costs(x, near, zeta, False, False, 50, -1, -1) == (0.0, 0.0)
    assert task.costs(x, far, zeta, False, False, 50, -1, -1) == (0.0, 1.0)
    # inside a known zone: a cost only past the escape deadline k > k^a + k^esc
    assert task.costs(x, near, zeta, True, True, 30, 10, 20) == (0.0, 0.0)
    assert task.costs(x, near, zeta, True, True, 31, 10, 20) == (1.0, 0.0)
    assert task.costs(x, far, zeta, True, False, 31, 10, 20) == (0.0, 1.0)  # zone not known
    assert task.costs(x, near, zeta, False, True, 31, 10, 20) == (0.0, 0.0)  # outside
    assert task.costs(x, near, zeta, True, True, 31, -1, 20) == (0.0, 0.0)  # no detection


def test_reward_is_its_formula():
    rho, w_p, w_t, w_c, w_e = 1 / 1500, 1.0, 0.01, 2.0, 0.05 / 4.0
    for ds, err, dis, u in [
        (0.5 / 1500, 3.0, -0.01, (1.0, -2.0)),
        (3 / 1500, 0.0, 0.02, (0.0, 0.0)),
        (0.0, 12.0, 0.0, (2.0, 0.0)),
    ]:
        own = task.reward_own(ds, rho, w_p / rho, w_t, err)
        want = w_p / rho * min(ds, rho) - w_t * err - w_c * abs(dis) - w_e * (u[0] ** 2 + u[1] ** 2)
        assert task.reward(own, dis, u, w_c, w_e) == pytest.approx(want, rel=1e-14, abs=1e-15)
    assert task.reward_own(5 * rho, rho, w_p / rho, 0.0, 0.0) == pytest.approx(w_p)  # progress capped at rho


def test_episode_end_table():
    #          any_arrival, all_arrived, was_terminated, k, max_steps -> finished, terminated, truncated
    assert task.episode_end(False, True, False, 5, 10) == (False, False, False)
    assert task.episode_end(True, False, False, 5, 10) == (False, False, False)
    assert task.episode_end(True, True, False, 5, 10) == (True, True, False)
    assert task.episode_end(True, True, False, 10, 10) == (True, True, False)  # terminated wins over truncated
    assert task.episode_end(False, True, True, 12, 10) == (False, True, False)
    assert task.episode_end(False, True, False, 10, 10) == (False, False, True)


def test_the_world_step_outcome_is_the_task_formula():
    """Reward, costs and tracking error of the compiled step, recomputed from the world's state
    with the task's formulas (numpy), over an episode with detections in the zone and arrivals."""
    cfg = make_scenario("paper", attacker=(200.0, 200.0), r_effect=30.0, max_steps=3000)
    w = World(cfg, n_worlds=3)
    w.seed(5)
    w.reset()
    rng = np.random.default_rng(0)
    rw, zeta, lay = cfg.reward, np.asarray(cfg.zeta[:2]), layout(3)
    arrivals = 0
    for _ in range(2500):
        s_prev, arrived_prev = w.s.copy(), w.arrived.copy()
        obs = w.observations()
        pd = 0.05 * (obs[..., lay["target"]] - w.r_hat) + 0.315 * (obs[..., lay["target_velocity"]] - w.v_hat)
        a = np.concatenate([pd / cfg.u_max + rng.uniform(-0.2, 0.2, (3, 3, 2)), rng.uniform(-0.4, -0.2, (3, 3, 1))], axis=-1)
        out = w.step(a)
        track = np.hypot(*(w.g - w.r).transpose(2, 0, 1))
        np.testing.assert_allclose(out["tracking_error"], track, rtol=1e-13, atol=1e-12)
        reward = rw.progress / cfg.rho * np.minimum(w.s - s_prev, cfg.rho) - rw.track * track
        reward -= rw.coord * np.abs(w.disagreement) + rw.effort / cfg.u_max**2 * (w.u**2).sum(-1)
        finished = w.terminated & ~arrived_prev.all(-1)
        reward += np.where(finished[:, None], rw.arrival, 0.0)
        np.testing.assert_allclose(out["reward"], reward, rtol=1e-12, atol=1e-12)
        est = (np.abs(w.r - w.r_hat) > zeta).any(-1)
        late = w.in_zone & w.attacker_known & (w.k_a >= 0) & (w.k[:, None] > w.k_a + w.k_esc)
        np.testing.assert_array_equal(out["cost_estimation"], est.astype(float))
        np.testing.assert_array_equal(out["cost_zone"], late.astype(float))
        np.testing.assert_array_equal(out["cost"], est + late.astype(float))
        np.testing.assert_array_equal(w.arrival_step >= 0, w.arrived)
        arrivals = max(arrivals, int(w.arrived.sum()))
        if w.terminated.all():
            break
    assert (w.k_a >= 0).any() and w.attacker_known.any() and arrivals > 0 and w.terminated.any()


# the observation -----------------------------------------------------------------------------------
@pytest.mark.parametrize("n_slots", [0, 1, 2, 5, 40])
def test_field_offsets_follow_the_layout(n_slots):
    lay = layout(n_slots + 1, n_slots)
    for name, _, _ in observation.FIELDS:
        fixed, blocks = observation.field_offset(name)
        assert lay[name].start == fixed + blocks * n_slots == kernel._OBS[name] + kernel._OBS_WRITTEN[name][1] * n_slots
    with pytest.raises(KeyError, match="not an observation field"):
        observation.field_offset("nope")


def test_a_layout_the_writer_does_not_follow_is_refused_at_import(monkeypatch):
    fields = list(observation.FIELDS)
    fields[0], fields[1] = fields[1], fields[0]  # the same fields; a different order is fine
    monkeypatch.setattr(observation, "FIELDS", tuple(fields))
    assert kernel._obs_offsets()["x_hat_gps"] == 0
    monkeypatch.setattr(observation, "FIELDS", tuple(fields[:-1]) + (("clock", 1, "?"),))
    with pytest.raises(ImportError, match="update write_observations"):
        kernel._obs_offsets()
    monkeypatch.setattr(observation, "FIELDS", tuple(f for f in fields if f[0] != "s") + (("s", 1, "?"),))
    with pytest.raises(ImportError, match="update write_observations"):  # s moved past the neighbour slots
        kernel._obs_offsets()


@pytest.mark.parametrize("n_agents, graph", [(3, "complete"), (3, "line"), (2, "complete"), (5, "ring"), (6, "complete")])
def test_the_writer_fills_every_field_where_the_layout_says(n_agents, graph):
    """A random state (estimates, covariance, detections, zone knowledge, s near and at 1) through
    ``write_observations``, each field of ``observation.layout`` against that state."""
    # a second spoofer (moving) and a third, unused zone slot
    extra = [{"attacker": (120.0, 80.0), "attacker_velocity": (1.0, -0.5), "r_effect": 25.0}]
    cfg = make_scenario("random", scenario_seed=1, num_agents=n_agents, graph=graph, spoofers=extra, max_spoofers=3)
    w = World(cfg, n_worlds=4)
    rng = np.random.default_rng(n_agents)
    E, N = w.E, w.N
    w.fields[:] = rng.normal(0, 50, w.fields.shape)
    w.fields[..., kernel.COORD_S] = rng.uniform(0, 1, (E, N))
    w.fields[0, 0, kernel.COORD_S] = 1.0  # the target stops at the goal
    w.flags[:] = rng.random(w.flags.shape) < 0.5
    w.zone_uav[:] = rng.random(w.zone_uav.shape) < 0.5  # known, no steps inside
    w.flags[..., kernel.ATTACKER_KNOWN] = w.zone_known.any(axis=-1)  # any zone known, as the step keeps it
    w.counters[:] = rng.integers(-1, 500, w.counters.shape)
    w.counters[1, :, kernel.DETECTION_STEP] = -1
    w.k[:] = rng.integers(0, 3000, E)
    w._zones_now(slice(None))  # the centres at those steps, as a step sets them
    obs = np.full((E, N, w.obs_dim), np.nan, dtype=np.float32)
    w._write_observations(0, E, obs)
    lay, nbrs, f32 = layout(N, w.neighbours.shape[1], 3), w.neighbours, np.float32
    assert lay["zones"].stop == w.obs_dim and np.isfinite(obs).all()  # every entry written
    centres = w.zone_centres
    for e, i in itertools.product(range(E), range(N)):
        o = obs[e, i]
        get = lambda name, o=o: o[lay[name]]  # noqa: E731
        np.testing.assert_array_equal(get("x_hat"), f32(w.x_hat[e, i]))
        np.testing.assert_array_equal(get("x_hat_gps"), f32(w.x_hat_gps[e, i]))
        np.testing.assert_array_equal(get("target"), f32(w.g[e, i]))
        s, z = w.s[e, i], w.z[e, i]
        g_dot = bezier.derivative(w.ctrl[e, i], s) * z / cfg.dt if s < 1.0 else np.zeros(2)
        np.testing.assert_allclose(get("target_velocity"), g_dot, rtol=1e-5, atol=1e-3)
        np.testing.assert_array_equal(get("goal"), f32(w.goal[e, i]))
        assert (get("s")[0], get("z_prev")[0], get("disagreement")[0]) == (f32(s), f32(z), f32(w.disagreement[e, i]))
        np.testing.assert_array_equal(get("neighbour_s"), np.where(nbrs[i] >= 0, w.s[e, nbrs[i]], 0.0).astype(f32))
        np.testing.assert_array_equal(get("neighbour_mask"), (nbrs[i] >= 0).astype(f32))
        np.testing.assert_array_equal(get("d_hat"), f32(w.d_hat[e, i]))
        assert get("S")[0] == f32(w.S[e, i]) and get("alarm")[0] == float(w.alarm[e, i])
        np.testing.assert_array_equal(get("P"), f32(w.P[e, i][np.triu_indices(4)]))
        detected = w.k_a[e, i] >= 0
        assert get("time_since_detection")[0] == (f32((w.k[e] - w.k_a[e, i]) * cfg.dt) if detected else -1.0)
        assert get("escape_time")[0] == (f32(w.k_esc[e, i] * cfg.dt) if detected else -1.0)
        known = bool(w.zone_known[e, i, 0])
        assert get("attacker_known")[0] == float(known)
        np.testing.assert_array_equal(get("attacker"), f32(centres[e, 0]) if known else [0.0, 0.0])
        assert get("r_effect")[0] == (f32(w.r_effect[e]) if known else 0.0)
        assert get("time")[0] == f32(w.k[e] * cfg.dt)
        for j, slot in enumerate(get("zones").reshape(-1, 4), start=1):  # (known, x^a, r_effect); slot 2 unused
            want = [1.0, *centres[e, j], w.zones[e, j, kernel.Z_R_EFFECT]] if w.zone_known[e, i, j] else [0.0] * 4
            np.testing.assert_array_equal(slot, f32(want))


def test_observation_values():
    coef = bezier.power_basis(np.array([[0.0, 0.0], [100.0, 300.0], [250.0, -50.0], [400.0, 400.0]]))
    cx, cy = _t(coef[:, 0]), _t(coef[:, 1])
    np.testing.assert_allclose(
        observation.target_velocity(cx, cy, 0.4, 0.002, DT), bezier.derivative_from_basis(coef, 0.4) * 0.02
    )
    assert observation.target_velocity(cx, cy, 1.0, 0.002, DT) == (0.0, 0.0)
    assert observation.detection_times(130, 100, 128, DT) == pytest.approx((3.0, 12.8))
    assert observation.detection_times(130, -1, 128, DT) == (-1.0, -1.0)
    assert observation.attacker_seen(True, 200.0, 150.0, 30.0) == (1.0, 200.0, 150.0, 30.0)
    assert observation.attacker_seen(False, 200.0, 150.0, 30.0) == (0.0, 0.0, 0.0, 0.0)


def test_the_kernel_cache_key_covers_the_stage_modules(monkeypatch):
    """numba's cache checks only the kernel file's timestamp: a change in a module compiled into
    the kernel must change its cache key."""
    from pathlib import Path

    base = kernel._source_hash()
    read = Path.read_bytes
    for name in ("stages.py", "task.py", "observation.py", "normals.py", "actions.py", "estimator.py"):
        monkeypatch.setattr(Path, "read_bytes", lambda self, name=name: read(self) + (b"#" if self.name == name else b""))
        assert kernel._source_hash() != base, name
    monkeypatch.setattr(Path, "read_bytes", read)
    assert kernel._source_hash() == base


def test_consensus_stage_matches_the_dense_disagreement():
    """The kernel's neighbour-list disagreement against the dense definition, after steps."""
    cfg = make_scenario("random", scenario_seed=2, num_agents=7, graph="ring")
    w = World(cfg, n_worlds=2)
    w.seed(1)
    w.reset()
    for _ in range(20):
        w.step(np.random.default_rng(3).uniform(-1, 1, (2, 7, 3)))
    np.testing.assert_allclose(w.disagreement, consensus.disagreement(w.s, cfg.adjacency), atol=1e-15)
