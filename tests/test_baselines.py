"""The bi-level baseline: coordination law, PD, ESC on canned states, fallback, closed loop."""

import numpy as np
import pytest

import baselines
from baselines.avoid import avoid_reference
from baselines.esc import EscapeController, ESCResult
from baselines.pd import pd_law
from baselines.rollout import run_episode
from uavspoof_env import uav_spoof_v0
from uavspoof_env.core import bezier, model

M = model.system_matrices(0.1)


def test_make_policy_and_interface():
    env = uav_spoof_v0.parallel_env()
    for name in ("bilevel", "pd_only", "pd_detect"):
        pol = baselines.make_policy(name, env)
        obs, _ = env.reset(seed=0)
        pol.reset(0)
        acts = pol.act(obs)
        assert set(acts) == set(env.agents)
        assert all(env.action_space(a).contains(acts[a]) for a in acts)
    with pytest.raises(ValueError, match="policy"):
        baselines.make_policy("nope", env)


def test_pd_law_is_the_printed_controller_and_saturates():
    g, g_dot = np.array([[10.0, 0.0]]), np.array([[1.0, 0.0]])
    r, v = np.zeros((1, 2)), np.zeros((1, 2))
    assert np.allclose(pd_law(g, g_dot, r, v), [[0.05 * 10 + 0.315 * 1, 0.0]])
    u = pd_law(np.array([[1e4, 1e4]]), g_dot, r, v)
    assert np.linalg.norm(u) == pytest.approx(2.0)
    # closed loop on the double integrator converges to a fixed target (damping ratio 0.704)
    x = np.array([0.0, 0.0, 0.0, 0.0])
    for _ in range(2000):
        u = pd_law(np.array([20.0, -10.0]), np.zeros(2), x[:2], x[2:])
        x = M["A"] @ x + M["B"] @ u
    assert np.allclose(x[:2], [20.0, -10.0], atol=0.05)


def test_coordination_law_in_the_policy_is_nonnegative_and_agrees():
    env = uav_spoof_v0.parallel_env()
    pol = baselines.make_policy("pd_detect", env)
    obs, _ = env.reset(seed=0)
    lay = pol.layout
    o = np.stack([obs[a] for a in env.agents]).astype(float)
    o[:, lay["disagreement"]] = np.array([[0.3], [-0.1], [-0.2]])
    z = pol.coordination(o, o[:, lay["x_hat"]])
    assert np.all(z >= 0)
    assert z[0] == 0.0 and z[2] > z[1]  # the agent ahead waits, the one behind speeds up


def test_avoid_reference_keeps_out():
    center, R = np.array([[0.0, 0.0]]), np.array([50.0])
    ref, _ = avoid_reference(
        np.array([[60.0, 0.0]]), np.array([[-60.0, 0.0]]), np.array([[0.0, 3.0]]), center, R, np.array([True])
    )
    assert np.linalg.norm(ref - center) == pytest.approx(50.0)
    assert ref[0, 1] != 0.0  # walks around rather than through
    g = np.array([[60.0, 5.0]])
    ref, _ = avoid_reference(np.array([[60.0, 0.0]]), g, np.zeros((1, 2)), center, R, np.array([True]))
    assert np.array_equal(ref, g)  # clear line of sight: track the target


def _canned(esc, r_effect=50.0, steps_left=60):
    ctrl = np.array([[200, 0], [100, 100], [250, 200], [200, 400]], float)
    s = np.linspace(0, 1, 10001)
    pts = bezier.point(ctrl, s)
    i = np.argmax(np.linalg.norm(pts - [200, 200], axis=1) < r_effect)
    rho = 1 / 1500
    x = np.r_[pts[i], bezier.derivative(ctrl, s[i]) * rho / 0.1]
    ss = np.minimum(s[i] + rho * np.arange(esc.N + 1), 1)
    goal = np.vstack([bezier.point(ctrl, ss).T, (bezier.derivative(ctrl, ss) * rho / 0.1).T])
    mask = (np.arange(esc.N + 1) >= steps_left).astype(float)
    return x, goal, mask


def test_esc_on_a_canned_state_leaves_the_zone_by_the_deadline():
    esc = EscapeController(M["A"], M["B"], 110)
    x, goal, mask = _canned(esc)
    res = esc.solve(x, goal, mask, [200.0, 200.0], 50.0)
    assert res.success
    D = np.linalg.norm(res.X[:2].T - [200.0, 200.0], axis=1)
    assert np.all(D[60:] > 50.0)  # predicted outside r_effect from the deadline on
    assert np.all(np.linalg.norm(res.X[2:], axis=0) <= 5.0 + 1e-4)
    U = np.diff(res.X[2:], axis=1) / 0.1
    assert np.all(np.linalg.norm(U, axis=0) <= 2.0 + 1e-4)
    warm = esc.solve(M["A"] @ x + M["B"] @ res.u, np.roll(goal, -1, axis=1), np.roll(mask, -1), [200.0, 200.0], 50.0)
    assert warm.success and warm.iterations < res.iterations  # warm start pays


def test_esc_without_deadline_tracks_the_goal():
    esc = EscapeController(M["A"], M["B"], 60)
    x, goal, _ = _canned(esc)
    res = esc.solve(x, goal, np.zeros(61), [200.0, 200.0], 50.0)
    assert res.success
    assert np.linalg.norm(res.X[:2, -1] - goal[:2, -1]) < 10.0


def test_solver_failure_falls_back_and_is_counted(monkeypatch):
    env = uav_spoof_v0.parallel_env(r_effect=30.0)
    pol = baselines.make_policy("bilevel", env)

    def failing(self, *a, **k):
        return ESCResult(np.zeros(2), False, "Infeasible_Problem_Detected", 0.001, 3)

    monkeypatch.setattr(EscapeController, "solve", failing)
    res = run_episode(env, pol, seed=0)
    assert pol.failures > 0 and pol.failures == pol.solves
    att = res["attacked"][0]
    assert att["exit_step"] > 0  # the fallback (straight out of the zone) still leaves it


def test_closed_loop_bilevel_r30():
    env = uav_spoof_v0.parallel_env(r_effect=30.0)
    pol = baselines.make_policy("bilevel", env)
    res = run_episode(env, pol, seed=0)
    att = res["attacked"]
    assert len(att) == 1 and att[0]["agent"] == "uav_1"
    a = att[0]
    assert a["k_a"] - a["enter_step"] in (0, -1)  # detected on entry (or one step before by a false alarm)
    assert a["escaped_in_time"] and not a["reentered"]
    assert res["terminated"] and res["arrival_spread_s"] <= 1.0
    assert res["policy_stats"]["esc_failures"] == 0


def test_pd_only_error_grows_to_the_bias():
    env = uav_spoof_v0.parallel_env(r_effect=50.0)
    res = run_episode(env, baselines.make_policy("pd_only", env), seed=0)
    assert res["attacked"][0]["max_error_in_zone_m"] > 0.8 * np.hypot(10, 10)


def test_episode_trace_shapes():
    env = uav_spoof_v0.parallel_env(max_steps=30)
    res = run_episode(env, baselines.make_policy("pd_detect", env), seed=0, trace=True)
    tr = res["trace"]
    assert tr["x"].shape == (30, 3, 4) and tr["d_hat"].shape == (30, 3, 2) and tr["S"].shape == (30, 3)
    # d_hat is the GPS innovation of the estimate: zero-mean noise of a few metres outside the zone
    assert np.all(np.abs(tr["d_hat"]) < 10.0)
