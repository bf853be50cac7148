"""The per-axis closed forms the simulation runs, against the general 4x4 matrix forms, and the
batched world against a plain matrix-form simulation of the same equations and noise."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavspoof_env import make_scenario
from uavspoof_env.core import detector, escape, estimator, model
from uavspoof_env.sim import kernel
from uavspoof_env.sim.actions import z_to_action
from uavspoof_env.sim.world import World

DT = 0.1
M = model.system_matrices(DT)
A, B, C, D, C_G, C_I = (M[k] for k in ("A", "B", "C", "D", "C_G", "C_I"))
NOISES = {  # (Sigma_w diagonal, Sigma_G, Sigma_I): the paper's, the printed one, different axes
    "paper": ((1e-4, 1e-4, 2.5e-3, 2.5e-3), (1.0, 1.0), (0.01, 0.01)),
    "literal": ((0.1, 0.1, 0.1, 0.1), (1.0, 1.0), (0.01, 0.01)),
    "anisotropic": ((1e-4, 3e-4, 2.5e-3, 1e-3), (1.0, 2.0), (0.01, 0.04)),
}


def _axis_params(noise):
    q, g, i = (np.asarray(x, dtype=float) for x in noise)
    return q[:2], q[2:], g, i  # q_r, q_v, sigma_G, sigma_I per axis (x, y)


def _matrices(noise):
    q, g, i = noise
    return np.diag(q), np.diag(np.concatenate([g, i]))


def _P(a, b, c):
    """4x4 covariances from per-axis entries shaped (2, n)."""
    return kernel.covariance_matrices(np.concatenate([a.T, b.T, c.T], axis=-1))


def _random_axis_P(rng, n):
    a = rng.uniform(0.01, 50.0, (2, n))
    c = rng.uniform(1e-3, 5.0, (2, n))
    b = rng.uniform(-0.95, 0.95, (2, n)) * np.sqrt(a * c)
    return a, b, c


@pytest.mark.parametrize("noise", NOISES)
@pytest.mark.parametrize("gps", [True, False])
def test_axis_gain_and_covariance_equal_matrix_form(noise, gps):
    q_r, q_v, sG, sI = (p[:, None] for p in _axis_params(NOISES[noise]))
    Sw, Sy = _matrices(NOISES[noise])
    a, b, c = _random_axis_P(np.random.default_rng(0), 40)
    P = _P(a, b, c)
    K = estimator.gain(P, np.full(40, gps), A, C, D, Sw, Sy)
    P_next = estimator.update_covariance(P, K, A, C, D, Sw, Sy)
    alpha, beta = estimator.axis_prior(a, b, c, DT)
    k_r, k_v = estimator.axis_gain(alpha, beta, float(gps), q_r, sG)
    kappa = estimator.axis_imu_gain(q_v, sI)
    K_axis = np.zeros_like(K)
    for ax in range(2):  # columns: GPS x, GPS y, IMU x, IMU y; rows: r^x, r^y, v^x, v^y
        K_axis[:, ax, ax], K_axis[:, ax + 2, ax], K_axis[:, ax + 2, ax + 2] = k_r[ax], k_v[ax], kappa[ax]
    np.testing.assert_allclose(K_axis, K, rtol=1e-12, atol=1e-15)
    new = estimator.axis_update_covariance(alpha, beta, c, k_r, k_v, kappa, q_r, q_v, sG, sI)
    np.testing.assert_allclose(_P(*new), P_next, rtol=1e-11, atol=1e-14)


@pytest.mark.parametrize("noise", NOISES)
def test_axis_estimate_and_detector_equal_matrix_form(noise):
    rng = np.random.default_rng(1)
    q_r, q_v, sG, sI = (p[:, None] for p in _axis_params(NOISES[noise]))
    Sw, Sy = _matrices(NOISES[noise])
    a, b, c = _random_axis_P(rng, 30)
    P = _P(a, b, c)
    x_hat, u = rng.normal(size=(30, 4)) * 10, rng.normal(size=(30, 2))
    y_G, y_I = rng.normal(size=(30, 2)) * 10, rng.normal(size=(30, 2))
    gps = rng.random(30) < 0.5
    K = estimator.gain(P, gps, A, C, D, Sw, Sy)
    ref = estimator.update_estimate(x_hat, u, y_G, y_I, K, A, B, C_G, C_I)
    r_hat, v_hat, uT = x_hat[:, :2].T, x_hat[:, 2:].T, u.T
    r_prior, v_prior = estimator.axis_predict(r_hat, v_hat, uT, DT)
    alpha, beta = estimator.axis_prior(a, b, c, DT)
    k_r, k_v = estimator.axis_gain(alpha, beta, gps.astype(float), q_r, sG)
    d_hat = detector.axis_attack_estimate(y_G.T, r_prior)
    r1, v1 = estimator.axis_update_estimate(r_prior, v_prior, d_hat, y_I.T - DT * uT, k_r, k_v, estimator.axis_imu_gain(q_v, sI))
    np.testing.assert_allclose(np.concatenate([r1, v1]).T, ref, rtol=1e-12, atol=1e-12)
    # detector: d_hat, P^d (diagonal per axis) and the chi-square statistic
    x_prior = estimator.predict(x_hat, u, A, B)
    np.testing.assert_allclose(d_hat.T, detector.attack_estimate(y_G, x_prior, C_G), atol=1e-12)
    P_d = detector.attack_covariance(P, A, C_G, Sw, Sy[:2, :2])
    P_d_axis = detector.axis_attack_covariance(alpha, q_r, sG)
    np.testing.assert_allclose(np.stack([P_d[:, 0, 0], P_d[:, 1, 1]]), P_d_axis, rtol=1e-12)
    assert np.allclose(P_d[:, 0, 1], 0.0)
    np.testing.assert_allclose(
        detector.axis_chi2_statistic(d_hat[0], d_hat[1], P_d_axis[0], P_d_axis[1]),
        detector.chi2_statistic(d_hat.T, P_d),
        rtol=1e-12,
    )


def test_axis_plant_and_sensors_equal_matrix_form():
    rng = np.random.default_rng(2)
    x, u, w = rng.normal(size=(50, 4)), rng.normal(size=(50, 2)), rng.normal(size=(50, 4))
    r, v = model.axis_plant_step(x[:, :2].T, x[:, 2:].T, u.T, w[:, :2].T, w[:, 2:].T, DT)
    x2 = model.plant_step(x, u, w, A, B)
    np.testing.assert_allclose(np.concatenate([r, v]).T, x2, atol=1e-14)
    d, n = rng.normal(size=(50, 2)), rng.normal(size=(50, 2))
    np.testing.assert_allclose(model.axis_gps_measurement(r, d.T, n.T).T, model.gps_measurement(x2, d, n, C_G), atol=1e-14)
    np.testing.assert_allclose(model.axis_imu_measurement(v, x[:, 2:].T, n.T).T, model.imu_measurement(x2, x, n, C_I), atol=1e-14)


@pytest.mark.parametrize("noise", NOISES)
def test_denied_covariance_closed_form_equals_recursion(noise):
    q_r, q_v, sG, sI = (p[:, None] for p in _axis_params(NOISES[noise]))
    kappa = estimator.axis_imu_gain(q_v, sI)
    q_c = (1 - kappa) ** 2 * q_v + kappa**2 * sI
    a, b, c = _random_axis_P(np.random.default_rng(3), 10)
    a0, b0, c0 = a.copy(), b.copy(), c.copy()
    for j in range(1, 301):
        alpha, beta = estimator.axis_prior(a, b, c, DT)
        a, b, c = estimator.axis_update_covariance(alpha, beta, c, 0.0, 0.0, kappa, q_r, q_v, sG, sI)
        if j in (1, 2, 17, 300):
            closed = escape.axis_denied_covariance(a0, b0, c0, float(j), DT, q_r, q_c)
            for got, want in zip(closed, (a, b, c)):
                np.testing.assert_allclose(got, want, rtol=1e-10)


@pytest.mark.parametrize("noise", NOISES)
@pytest.mark.parametrize("test", ["position", "full"])
def test_axis_escape_time_equals_reference_loop(noise, test):
    q_r, q_v, sG, sI = (p[:, None] for p in _axis_params(NOISES[noise]))
    Sw, Sy = _matrices(NOISES[noise])
    kappa = estimator.axis_imu_gain(q_v, sI)
    q_c = (1 - kappa) ** 2 * q_v + kappa**2 * sI
    a, b, c = _random_axis_P(np.random.default_rng(4), 25)
    a, c = a * 0.02, c * 0.02  # start inside the tolerance, so the escape times are > 0
    zeta = np.array([10.0, 10.0]) if test == "position" else np.array([10.0, 10.0, 3.0, 3.0])
    ref = escape.escape_time(_P(a, b, c), zeta, 0.01, A, C, D, Sw, Sy, test=test)
    threshold = detector.chi2_value(0.01, 2 if test == "position" else 4)
    zeta4 = np.resize(zeta, 4)
    got = [
        escape.axis_escape_time(a[:, n], b[:, n], c[:, n], zeta4, threshold, test == "full", DT, q_r[:, 0], q_c[:, 0])
        for n in range(a.shape[1])
    ]
    assert (ref > 0).sum() >= 10  # most start inside the tolerance
    np.testing.assert_array_equal(got, ref)


@settings(max_examples=40, deadline=None)
@given(modes=st.lists(st.booleans(), min_size=1, max_size=300), noise=st.sampled_from(sorted(NOISES)))
def test_axis_covariance_stays_positive_definite(modes, noise):
    q_r, q_v, sG, sI = (p[:, None] for p in _axis_params(NOISES[noise]))
    kappa = estimator.axis_imu_gain(q_v, sI)
    a, b, c = np.ones((2, 1)), np.zeros((2, 1)), np.full((2, 1), 0.1)
    for gps in modes:
        alpha, beta = estimator.axis_prior(a, b, c, DT)
        k_r, k_v = estimator.axis_gain(alpha, beta, float(gps), q_r, sG)
        a, b, c = estimator.axis_update_covariance(alpha, beta, c, k_r, k_v, kappa, q_r, q_v, sG, sI)
        assert np.all(a > 0) and np.all(a * c - b * b > 0)


def _reference_run(cfg, E, steps, seed, actions):
    """The world's equations in their 4x4 matrix form, one env and one UAV at a time, drawing
    the same noise in the same order. The monitor as documented: the detector sees the
    estimate that has not fused spoofed GPS (docs/decisions.md#detector-innovation); GPS is fused
    unless the alarm is up or, once the zone is known, while the estimate is within ``r_effect +
    margin`` of it (docs/decisions.md#gps-trust-in-a-known-zone)."""
    from uavspoof_env.core import spoofer

    rng = np.random.default_rng(seed)
    N = cfg.num_agents
    Sw, Sy, P0 = cfg.array("Sigma_w"), cfg.Sigma_y, cfg.array("P0")
    Lw, Ly, L0 = np.sqrt(np.diag(Sw)), np.sqrt(np.diag(Sy)), np.sqrt(np.diag(P0))
    ctrl = np.asarray(cfg.control_points)
    x = np.zeros((E, N, 4))
    x[..., :2] = ctrl[:, 0]
    x_hat = x + rng.standard_normal((E, N, 4)) * L0
    P = np.broadcast_to(P0, (E, N, 4, 4)).copy()
    S = np.zeros((E, N))
    alarm = np.zeros((E, N), bool)
    known = np.zeros((E, N), bool)
    inside_steps = np.zeros((E, N))
    thr = detector.cusum_threshold(cfg.alpha, cfg.delta)
    ramp = cfg.bias_ramp_time / cfg.dt
    trace = []
    for k in range(steps):
        noise = rng.standard_normal((E, N, 8))
        u_cmd = actions(k)
        for e in range(E):
            for i in range(N):
                u = np.array(model.velocity_governor(*x[e, i, 2:], *u_cmd[e, i], cfg.dt, cfg.v_max, cfg.u_max))
                x_prev = x[e, i].copy()
                x[e, i] = model.plant_step(x_prev, u, noise[e, i, :4] * Lw, A, B)
                inside = bool(np.linalg.norm(x[e, i, :2] - cfg.attacker) <= cfg.r_effect)
                inside_steps[e, i] = inside_steps[e, i] + 1 if inside else 0
                d = np.asarray(cfg.bias) * spoofer.bias_fraction(inside_steps[e, i], ramp) if inside else np.zeros(2)
                y_G = model.gps_measurement(x[e, i], d, noise[e, i, 4:6] * Ly[:2], C_G)
                y_I = model.imu_measurement(x[e, i], x_prev, noise[e, i, 6:] * Ly[2:], C_I)
                x_prior = estimator.predict(x_hat[e, i], u, A, B)
                d_hat = detector.attack_estimate(y_G, x_prior, C_G)
                P_d = detector.attack_covariance(P[e, i], A, C_G, Sw, Sy[:2, :2])
                S[e, i] = detector.cusum_update(S[e, i], detector.chi2_statistic(d_hat, P_d), cfg.delta)
                alarm[e, i] = S[e, i] > thr
                trusted = not alarm[e, i]
                if cfg.deny_gps_in_known_zone and known[e, i]:
                    trusted = bool(np.linalg.norm(x_hat[e, i, :2] - cfg.attacker) > cfg.r_effect + cfg.known_zone_margin)
                K = estimator.gain(P[e, i], np.array(trusted), A, C, D, Sw, Sy)
                x_hat[e, i] = estimator.update_estimate(x_hat[e, i], u, y_G, y_I, K, A, B, C_G, C_I)
                P[e, i] = estimator.update_covariance(P[e, i], K, A, C, D, Sw, Sy)
                known[e, i] |= alarm[e, i] and inside
        trace.append((x.copy(), x_hat.copy(), P.copy(), S.copy(), alarm.copy()))
    return trace


CASES = {
    # the spoofer sits on UAV 0's start, so detection, GPS-denied flight and recovery all happen
    "paper, constant bias": dict(attacker=(5.0, 5.0), r_effect=40.0, deny_gps_in_known_zone=False),
    "different axes, ramping bias, known-zone gate": dict(
        attacker=(5.0, 5.0),
        r_effect=40.0,
        bias_ramp_time=3.0,
        Sigma_w=NOISES["anisotropic"][0],
        Sigma_G=NOISES["anisotropic"][1],
        Sigma_I=NOISES["anisotropic"][2],
    ),
}


@pytest.mark.parametrize("case", CASES)
def test_world_equals_matrix_form_simulation(case):
    cfg = make_scenario("paper", **CASES[case])
    E, steps = 2, 250
    acts = np.random.default_rng(9).uniform(-1.25, 1.25, (steps, E, 3, 3))  # normalised, beyond the box too
    acts[..., 2] = z_to_action(cfg.rho, cfg.z_top)
    w = World(cfg, n_worlds=E)
    assert (w.params[kernel.Q_R] != w.params[kernel.Q_R + 1]) == ("axes" in case)
    w.seed(11)
    w.reset()
    got, gated = [], 0
    for k in range(steps):
        w.step(acts[k])
        got.append((w.x, w.x_hat, w.P, w.S.copy(), w.alarm.copy()))
        gated += int((w.gps_trusted != ~w.alarm).sum())
    ref = _reference_run(cfg, E, steps, 11, lambda k: cfg.u_max * np.clip(acts[k, ..., :2], -1, 1))
    assert any(g[4].any() for g in got) and not got[-1][4].all()  # alarms raised, and cleared
    assert (gated > 0) == cfg.deny_gps_in_known_zone  # the known-zone gate overrode the alarm
    for (x, x_hat, P, S, alarm), (rx, rx_hat, rP, rS, ralarm) in zip(got, ref):
        np.testing.assert_allclose(x, rx, atol=1e-9)
        np.testing.assert_allclose(x_hat, rx_hat, atol=1e-8)
        np.testing.assert_allclose(P, rP, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(S, rS, rtol=1e-8, atol=1e-8)
        np.testing.assert_array_equal(alarm, ralarm)
