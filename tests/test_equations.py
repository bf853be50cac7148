"""Each equation against an independent form."""

import numpy as np
import pytest
from scipy import optimize, stats

from uavspoof_env import make_scenario
from uavspoof_env.core import bezier, consensus, detector, escape, estimator, linalg, model
from uavspoof_env.sim.world import World

M = model.system_matrices(0.1)
A, B, C, D, C_G, C_I = (M[k] for k in ("A", "B", "C", "D", "C_G", "C_I"))
SW_LIT = 0.1 * np.eye(4)
SY = np.diag([1.0, 1.0, 0.01, 0.01])


def _trace_P(K_flat, P, gps, Sw):
    K = K_flat.reshape(4, 4) if gps else np.hstack([np.zeros((4, 2)), K_flat.reshape(4, 2)])
    return np.trace(estimator.update_covariance(P, K, A, C, D, Sw, SY))


@pytest.mark.parametrize("gps", [True, False])
def test_gain_minimises_trace_of_P(gps):
    rng = np.random.default_rng(0)
    X = rng.normal(size=(4, 4))
    P = X @ X.T + 0.1 * np.eye(4)
    K = estimator.gain(P, np.array(gps), A, C, D, SW_LIT, SY)
    x0 = np.zeros(16 if gps else 8)
    res = optimize.minimize(_trace_P, x0, args=(P, gps, SW_LIT), method="BFGS", options={"gtol": 1e-10})
    K_bf = res.x.reshape(4, 4) if gps else np.hstack([np.zeros((4, 2)), res.x.reshape(4, 2)])
    assert np.allclose(K, K_bf, atol=1e-5)
    if not gps:
        assert np.allclose(K[:, :2], 0.0)


def test_imu_only_gain_is_constant_for_the_double_integrator():
    K1 = estimator.gain(np.eye(4), np.array(False), A, C, D, SW_LIT, SY)
    K2 = estimator.gain(50 * np.eye(4), np.array(False), A, C, D, SW_LIT, SY)
    assert np.allclose(K1, K2)
    assert np.allclose(K1[2:, 2:], 0.1 / 0.11 * np.eye(2))  # docs/decisions.md#gain-and-d


def test_steady_state_matches_spec_sanity_values():
    P = estimator.steady_state_covariance(A, C, D, SW_LIT, SY)
    assert np.allclose(np.diag(P), [0.2909, 0.2909, 0.3294, 0.3294], atol=1e-4)
    P_d = detector.attack_covariance(P, A, C_G, SW_LIT, np.eye(2))
    assert np.allclose(P_d, 1.410 * np.eye(2), atol=1e-3)
    assert detector.chi2_statistic(np.array([10.0, 10.0]), P_d) == pytest.approx(141.8, abs=0.1)


def test_threshold_and_chi2_table_value():
    assert detector.chi2_value(0.01, 2) == pytest.approx(9.2103, abs=1e-4)  # chi-square table
    assert detector.cusum_threshold(0.01, 0.15) == pytest.approx(10.8357, abs=1e-4)
    # geometric sum form of Eq. (12)
    assert detector.cusum_threshold(0.01, 0.15) == pytest.approx(sum(0.15**i * 9.21034 for i in range(200)), rel=1e-5)


def test_cusum_equals_discounted_sum():
    rng = np.random.default_rng(1)
    q = rng.chisquare(2, 50)
    S = 0.0
    for k, qk in enumerate(q):
        S = detector.cusum_update(S, qk, 0.15)
        assert S == pytest.approx(sum(0.15 ** (k - j) * q[j] for j in range(k + 1)))


def test_linalg_closed_forms():
    rng = np.random.default_rng(2)
    X = rng.normal(size=(20, 4, 4))
    S = X @ X.mT + 0.1 * np.eye(4)
    assert np.allclose(linalg.inv_spd(S), np.linalg.inv(S))
    v = rng.normal(size=(20, 2))
    S2 = S[:, :2, :2]
    assert np.allclose(linalg.quad_inv(v, S2), np.einsum("bi,bij,bj->b", v, np.linalg.inv(S2), v))
    assert np.allclose(linalg.sandwich(A, S), A @ S @ A.T)


def _close_to_covariance(samples, Sigma, n_sigma=5.0):
    """Sample covariance within ``n_sigma`` standard errors of ``Sigma`` (Wishart: the standard
    error of entry ij is sqrt((S_ii S_jj + S_ij^2) / n))."""
    n = samples.shape[0]
    emp = np.cov(samples.T)
    d = np.diag(Sigma)
    se = np.sqrt((np.outer(d, d) + Sigma**2) / n)
    return np.all(np.abs(emp - Sigma) <= n_sigma * se)


def test_monte_carlo_error_covariance_matches_P():
    cfg = make_scenario("paper", alpha=1e-300, r_effect=0.0)  # no alarms: GPS+IMU mode throughout
    w = World(cfg, n_worlds=3000)
    w.seed(0)
    w.reset()
    for _ in range(60):
        w.step(np.zeros((w.E, 3, 3)))  # u = 0
    assert not w.alarm.any()
    assert np.allclose(w.P.reshape(-1, 4, 4), w.P[0, 0])  # the covariance does not depend on the data
    assert _close_to_covariance((w.x - w.x_hat).reshape(-1, 4), w.P[0, 0])


def test_monte_carlo_gps_denied_covariance_matches_P():
    # a spoofer covering the whole map with a huge bias keeps every UAV GPS-denied
    cfg = make_scenario("paper", r_effect=1e6, bias=(1e4, 1e4))
    w = World(cfg, n_worlds=3000)
    w.seed(1)
    w.reset()
    for _ in range(80):
        w.step(np.zeros((w.E, 3, 3)))  # u = 0
    assert w.alarm.all()
    assert _close_to_covariance((w.x - w.x_hat).reshape(-1, 4), w.P[0, 0])


def test_monte_carlo_attack_covariance_matches_P_d():
    cfg = make_scenario("paper", alpha=1e-300, r_effect=0.0)
    w = World(cfg, n_worlds=3000)
    w.seed(2)
    w.reset()
    for _ in range(60):
        P_prev = w.P[0, 0].copy()
        w.step(np.zeros((w.E, 3, 3)))  # u = 0
    P_d = detector.attack_covariance(P_prev, A, C_G, cfg.array("Sigma_w"), cfg.array("Sigma_G"))
    assert _close_to_covariance(w.d_hat.reshape(-1, 2), P_d)
    # and the normalised statistic is chi-square(2) under H0
    q = detector.chi2_statistic(w.d_hat.reshape(-1, 2), P_d)
    assert stats.kstest(q, stats.chi2(2).cdf).pvalue > 1e-3


def _de_casteljau(ctrl, s):
    pts = [np.asarray(p, float) for p in ctrl]
    while len(pts) > 1:
        pts = [(1 - s) * a + s * b for a, b in zip(pts[:-1], pts[1:])]
    return pts[0]


def test_bezier_against_de_casteljau_finite_differences_and_polyline():
    cfg = make_scenario("paper")
    ctrl = np.asarray(cfg.control_points)
    for s in np.linspace(0, 1, 11):
        for i in range(3):
            assert np.allclose(bezier.point(ctrl[i], s), _de_casteljau(ctrl[i], s))
    s = np.linspace(0.01, 0.99, 7)
    h = 1e-6
    fd = (bezier.point(ctrl[:, None], s + h) - bezier.point(ctrl[:, None], s - h)) / (2 * h)
    assert np.allclose(bezier.derivative(ctrl[:, None], s), fd, rtol=1e-6, atol=1e-4)
    fd2 = (bezier.derivative(ctrl[:, None], s + h) - bezier.derivative(ctrl[:, None], s - h)) / (2 * h)
    assert np.allclose(bezier.second_derivative(ctrl[:, None], s), fd2, rtol=1e-5, atol=1e-3)
    grid = bezier.point(ctrl[:, None], np.linspace(0, 1, 200_001))
    poly = np.linalg.norm(np.diff(grid, axis=1), axis=-1).sum(axis=1)
    assert np.allclose(bezier.arc_length(ctrl), poly, rtol=1e-7)
    assert np.allclose(bezier.arc_length(ctrl), [459.8, 416.1, 464.5], atol=0.1)  # SPEC section 4


def test_attacked_uav_is_uav_1():
    ctrl = np.asarray(make_scenario("paper").control_points)
    pts = bezier.point(ctrl[:, None], np.linspace(0, 1, 20001))
    dmin = np.linalg.norm(pts - [200.0, 200.0], axis=-1).min(axis=1)
    assert dmin[1] == pytest.approx(7.37, abs=0.01) and dmin[0] > 70 and dmin[2] > 70


def test_escape_time_reference_loop_meets_definition_1():
    rng = np.random.default_rng(3)
    X = rng.normal(size=(30, 4, 4))
    Ps = 0.1 * X @ X.mT + 0.05 * np.eye(4)
    for Sw in (SW_LIT, np.diag([1e-4, 1e-4, 2.5e-3, 2.5e-3])):
        zeta = np.array([10.0, 10.0])
        ref = escape.escape_time(Ps, zeta, 0.01, A, C, D, Sw, SY)
        # at k_esc the tolerance test fails, one step earlier it holds (Definition 1)
        k = int(ref[0])
        P = Ps[0]
        for _ in range(k - 1):
            P = estimator.update_covariance(P, estimator.gain(P, np.array(False), A, C, D, Sw, SY), A, C, D, Sw, SY)
        assert escape.tolerance_statistic(P, zeta) >= stats.chi2.isf(0.01, 2)
        P = estimator.update_covariance(P, estimator.gain(P, np.array(False), A, C, D, Sw, SY), A, C, D, Sw, SY)
        assert escape.tolerance_statistic(P, zeta) < stats.chi2.isf(0.01, 2)


def test_escape_time_full_state_variant():
    P = estimator.steady_state_covariance(A, C, D, SW_LIT, SY)
    k_pos = escape.escape_time(P, np.array([10.0, 10.0]), 0.01, A, C, D, SW_LIT, SY)
    k_full = escape.escape_time(P, np.full(4, 10.0), 0.01, A, C, D, SW_LIT, SY, test="full")
    assert k_full > k_pos  # a loose velocity tolerance delays the escape time (docs/decisions.md#escape-time)


def test_consensus_law_formula_and_agreement():
    adj = consensus.adjacency_matrix("ring", 5)
    s = np.array([0.1, 0.2, 0.3, 0.0, 0.5])
    err = np.array([1.0, 0.0, 2.0, 0.0, 100.0])
    att = np.array([False, False, True, False, False])
    z = consensus.coordination_input(err, consensus.disagreement(s, adj), att, 1 / 1500, 5e-5, 0.005)
    nbrs = consensus.neighbour_lists(adj)
    sparse = [consensus.neighbour_disagreement(s[i], s[nbrs[i][nbrs[i] >= 0]].sum(), (nbrs[i] >= 0).sum()) for i in range(5)]
    np.testing.assert_allclose(sparse, consensus.disagreement(s, adj), atol=1e-15)
    by_hand = [
        max(
            -5e-5 * err[i]
            - 0.005 * sum(s[i] - s[j] for j in range(5) if adj[i, j])
            + 1 / 1500
            + (5e-5 * err[i] if att[i] else 0),
            0,
        )
        for i in range(5)
    ]
    assert np.allclose(z, by_hand) and np.all(z >= 0) and z[4] == 0.0
    for graph in ("complete", "ring", "line"):
        adj = consensus.adjacency_matrix(graph, 6)
        s = np.random.default_rng(4).uniform(0, 0.3, 6)
        for _ in range(20000):
            z = consensus.coordination_input(np.zeros(6), consensus.disagreement(s, adj), np.zeros(6, bool), 1e-4, 5e-5, 0.005)
            s = s + z  # no clipping: pure Eq. (4)
        assert np.ptp(s) < 1e-3 * np.ptp(np.random.default_rng(4).uniform(0, 0.3, 6))


def test_plant_sensors_and_governor():
    rng = np.random.default_rng(5)
    x = rng.normal(size=(50, 4))
    u = rng.normal(size=(50, 2)) * 3
    w = rng.normal(size=(50, 4))
    assert np.allclose(model.plant_step(x, u, w, A, B), (A @ x.T).T + (B @ u.T).T + w)
    x2 = model.plant_step(x, u, w, A, B)
    v = rng.normal(size=(50, 2))
    assert np.allclose(model.imu_measurement(x2, x, v, C_I), x2[:, 2:] - x[:, 2:] + v)
    d = rng.normal(size=(50, 2))
    assert np.allclose(model.gps_measurement(x2, d, v, C_G), x2[:, :2] + d + v)
    vel = model.clip_norm(rng.normal(size=(50, 2)) * 5, 5.0)
    ua = np.array([model.velocity_governor(*vel[j], *u[j], 0.1, 5.0, 2.0) for j in range(len(u))])
    assert np.all(np.linalg.norm(vel + 0.1 * ua, axis=1) <= 5.0 + 1e-9)
    assert np.all(np.linalg.norm(ua, axis=1) <= np.minimum(np.linalg.norm(u, axis=1), 2.0) + 1e-9)
    # the rows form (policies simulating many commands) is the scalar form, row by row
    assert np.allclose(model.velocity_governor_rows(vel, u, 0.1, 5.0, 2.0), ua, rtol=0, atol=1e-12)


def test_spoofer_bias_constant_and_ramp():
    from uavspoof_env.core import spoofer

    assert [spoofer.bias_fraction(k, 0.0) for k in (1.0, 50.0)] == [1.0, 1.0]  # the paper's constant bias
    assert [spoofer.bias_fraction(k, 100.0) for k in (1.0, 50.0, 100.0, 150.0)] == [0.01, 0.5, 1.0, 1.0]
    assert spoofer.in_zone(200.0, 229.9, 200.0, 200.0, 30.0) and not spoofer.in_zone(221.3, 221.3, 200.0, 200.0, 30.0)


@pytest.mark.parametrize("df", [1, 2, 3, 4, 6])
@pytest.mark.parametrize("alpha", [1e-6, 0.001, 0.01, 0.05, 0.3])
def test_chi2_value_is_scipys_chi2_quantile(alpha, df):
    """The closed form for df = 2 and chdtri otherwise, against scipy.stats.chi2.isf."""
    assert detector.chi2_value(alpha, df) == pytest.approx(stats.chi2.isf(alpha, df), rel=1e-14)
