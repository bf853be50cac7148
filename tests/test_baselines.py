"""The bi-level baseline: coordination law, PD, ESC on canned states, fallback, closed loop."""

import pickle

import casadi as ca
import numpy as np
import pytest

from uavspoof_env import baselines, make_scenario, uav_spoof_v0
from uavspoof_env.baselines.avoid import avoid_reference
from uavspoof_env.baselines.esc import EscapeController, ESCResult, expand_plan, stage_grid
from uavspoof_env.baselines.pd import pd_law
from uavspoof_env.core import bezier, model
from uavspoof_env.harness.rollout import run_episode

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


def _canned(esc, r_effect=50.0, steps_left=60, N=None, speed=None, turn=0.0):
    """A UAV entering the zone around [200, 200] on a path, its goal trajectory and deadline mask;
    ``speed`` rescales its velocity, ``turn`` (rad) rotates it."""
    N = esc.N if N is None else N
    ctrl = np.array([[200, 0], [100, 100], [250, 200], [200, 400]], float)
    s = np.linspace(0, 1, 10001)
    pts = bezier.point(ctrl, s)
    i = np.argmax(np.linalg.norm(pts - [200, 200], axis=1) < r_effect)
    rho = 1 / 1500
    v = bezier.derivative(ctrl, s[i]) * rho / 0.1
    v = v if speed is None else v * speed / np.linalg.norm(v)
    v = np.array([[np.cos(turn), -np.sin(turn)], [np.sin(turn), np.cos(turn)]]) @ v
    x = np.r_[pts[i], v]
    ss = np.minimum(s[i] + rho * np.arange(N + 1), 1)
    goal = np.vstack([bezier.point(ctrl, ss).T, (bezier.derivative(ctrl, ss) * rho / 0.1).T])
    mask = (np.arange(N + 1) >= steps_left).astype(float)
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


@pytest.mark.parametrize("solver", ["fatrop", "ipopt"])
def test_closed_loop_bilevel_r30(solver):
    env = uav_spoof_v0.parallel_env(r_effect=30.0)
    pol = baselines.make_policy("bilevel", env, solver=solver)
    res = run_episode(env, pol, seed=0)
    assert all(esc.solver == solver for esc in pol._esc.values()) and pol._esc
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


# --- the real-time ESC: blocked horizon, always feasible, FATROP with Ipopt as reference ---


@pytest.mark.parametrize(
    "N, M, deadline",
    [
        (177, 40, 127),
        (177, 40, 5),
        (177, 40, 11),
        (177, 40, 176),
        (177, 40, 0),
        (177, 40, 178),
        (51, 40, 30),
        (30125, 40, 30075),
        (33778, 40, 200),
        (60, 60, 20),
        (177, 177, 100),
        (41, 40, 40),
    ],
)
def test_stage_grid_covers_the_horizon_with_the_deadline_on_it(N, M, deadline):
    t = stage_grid(N, M, deadline)
    assert t.shape == (M + 1,) and t[0] == 0 and t[-1] == N and np.all(np.diff(t) >= 1)
    assert np.array_equal(t[:11], np.arange(11))  # the first 10 stages are single steps
    if 0 < deadline < N:
        assert deadline in t  # U_rep starts exactly at k_a + k_esc
    with pytest.raises(ValueError, match="stages"):
        stage_grid(10, 11, 5)


def test_stage_grid_edge_cases():
    for N in [*range(1, 25), 51, 177, 1000, 30125]:
        for M in sorted({1, 2, 3, 4, 11, 12, 40, N} & set(range(1, N + 1))):
            for d in sorted({-1, 0, 1, 2, 5, 10, 11, 12, N // 2, N - 2, N - 1, N, N + 7}):
                t = stage_grid(N, M, d)
                assert len(t) == M + 1 and t[0] == 0 and t[-1] == N and np.all(np.diff(t) >= 1), (N, M, d)
                assert not (M >= 3 and 0 < d < N) or d in t, (N, M, d)


def test_move_blocking_is_exact():
    """The planned states at the stage ends are the double integrator stepped with each u_j held."""
    esc = EscapeController(M["A"], M["B"], 177)
    x, goal, mask = _canned(esc, steps_left=127)
    res = esc.solve(x, goal, mask, [200.0, 200.0], 50.0)
    assert res.success and len(res.t) == 41 and res.X.shape == (4, 178)
    X, xk = [x], x.copy()
    for j in range(40):
        for _ in range(res.t[j + 1] - res.t[j]):
            xk = M["A"] @ xk + M["B"] @ res.U_stages[:, j]
            X.append(xk)
    assert np.allclose(np.array(X).T, res.X, atol=1e-9)
    assert np.allclose(res.X[:, res.t], res.X_stages, atol=1e-6)
    assert np.allclose(expand_plan(x, res.U_stages, res.t, M["A"] - np.eye(4), M["B"]), res.X)


# problems FATROP solves by itself (no Ipopt finishing): N, r_effect, steps left, speed, turn (rad)
AGREE = [
    (110, 50.0, 60, None, 0.0),
    (177, 50.0, 127, None, 0.0),
    (177, 70.0, 100, None, 0.5),
    (177, 15.0, 127, None, 0.0),
    (30125, 50.0, 30075, None, 0.0),
]
U_TOL = 5e-3  # m/s^2: FATROP (tol 1e-4) against Ipopt (tol 1e-4) on the same program


@pytest.mark.parametrize("N, r, steps_left, speed, turn", AGREE)
def test_fatrop_and_ipopt_agree_on_the_first_control(N, r, steps_left, speed, turn):
    f = EscapeController(M["A"], M["B"], N)
    i = EscapeController(M["A"], M["B"], N, solver="ipopt")
    x, goal, mask = _canned(f, r, steps_left, speed=speed, turn=turn)
    for step in range(4):  # the cold solve, then warm ones along the plan
        a, b = f.solve(x, goal, mask, [200.0, 200.0], r), i.solve(x, goal, mask, [200.0, 200.0], r)
        assert a.success and b.success and not a.fallback
        assert np.linalg.norm(a.u - b.u) < U_TOL, step
        x, goal, mask = M["A"] @ x + M["B"] @ a.u, np.roll(goal, -1, axis=1), np.roll(mask, -1)


def test_ipopt_finishes_a_solve_fatrop_fails():
    """FATROP stopped after 3 iterations: Ipopt finishes from its last iterate, in the same call."""
    f = EscapeController(M["A"], M["B"], 177, solver_options={"max_iter": 3})
    x, goal, mask = _canned(f, 50.0, 127)
    a = f.solve(x, goal, mask, [200.0, 200.0], 50.0)
    b = EscapeController(M["A"], M["B"], 177, solver="ipopt").solve(x, goal, mask, [200.0, 200.0], 50.0)
    assert a.success and a.fallback and a.iterations > 3
    assert np.linalg.norm(a.u - b.u) < U_TOL


def test_unit_stages_are_the_printed_program():
    """With stages >= N every stage is one step: Program III.1 as printed; both solvers agree."""
    f = EscapeController(M["A"], M["B"], 110, stages=1000)
    i = EscapeController(M["A"], M["B"], 110, stages=1000, solver="ipopt")
    x, goal, mask = _canned(f)
    a, b = f.solve(x, goal, mask, [200.0, 200.0], 50.0), i.solve(x, goal, mask, [200.0, 200.0], 50.0)
    assert f.M == 110 and np.array_equal(a.t, np.arange(111))
    assert a.success and b.success and np.linalg.norm(a.u - b.u) < U_TOL


@pytest.mark.parametrize("speed", [5.33, 6.32, 8.0, 12.0, 30.0])
def test_the_program_is_feasible_from_any_estimate(speed):
    """The speed bound tightens from the estimate's speed, v_bar(t) = max(v_max, |v_0| - u_max dt t / 2):
    braking at 3/4 u_max meets every constraint strictly, however fast the estimate."""
    esc = EscapeController(M["A"], M["B"], 177)
    x, goal, mask = _canned(esc, 50.0, 127, speed=speed, turn=1.0)
    t = stage_grid(177, 40, 127)
    s = np.maximum(5.0 - 0.01, speed - 0.75 * 2.0 * 0.1 * t)  # speed along the plan
    direction = x[2:] / np.linalg.norm(x[2:])
    U = -np.outer(direction, (s[:-1] - s[1:]) / (np.diff(t) * 0.1))
    E, B = M["A"] - np.eye(4), M["B"]
    X = [x]
    for j in range(40):  # x_{j+1} = (I + L E) x_j + (L B + L (L - 1) / 2 E B) u_j
        L = t[j + 1] - t[j]
        X.append(X[-1] + L * E @ X[-1] + (L * B + 0.5 * L * (L - 1) * E @ B) @ U[:, j])
    w = esc._pack(np.array(X).T, U)
    prog = esc.program
    g_of = ca.Function("g", [prog.nlp["x"], prog.nlp["p"]], [prog.nlp["g"]])
    cm = np.cumsum(mask)
    v_bar = np.maximum(5.0, speed - 0.5 * 2.0 * 0.1 * t[1:])
    p = np.concatenate([x, np.diff(t), goal[:, t[1:]].ravel(order="F"), cm[t[1:]] - cm[t[:-1]], v_bar**2, [200.0, 200.0], [60.0]])
    g = np.asarray(g_of(w, p)).ravel()
    eq = prog.lbg == prog.ubg
    assert np.all(np.abs(g[eq]) < 1e-9)
    assert np.all(g[~eq] < prog.ubg[~eq] - 1e-3)  # strictly inside: an interior for the solvers


@pytest.mark.parametrize("solver", ["fatrop", "ipopt"])
@pytest.mark.parametrize("speed, turn", [(5.33, 0.0), (6.32, 0.0), (6.32, 2.0), (8.0, 1.0)])
def test_solves_from_an_estimate_above_v_max(solver, speed, turn):
    """The estimate can exceed v_max by noise (5.33-6.32 m/s in a recorded fault case, where the hard
    bound made Ipopt report Infeasible_Problem_Detected in 32 solves)."""
    esc = EscapeController(M["A"], M["B"], 177, solver=solver)
    x, goal, mask = _canned(esc, 50.0, 127, speed=speed, turn=turn)
    res = esc.solve(x, goal, mask, [200.0, 200.0], 50.0)
    assert res.success, res.status
    v = np.linalg.norm(res.X[2:], axis=0)
    v_bar = np.maximum(5.0, speed - 0.5 * 2.0 * 0.1 * np.arange(178))
    assert np.all(v <= v_bar + 1e-4)
    assert np.all(np.linalg.norm(res.U_stages, axis=0) <= 2.0 + 1e-4)


def test_a_solver_error_never_raises():
    esc = EscapeController(M["A"], M["B"], 60)
    x, goal, mask = _canned(esc)
    res = esc.solve(np.full(4, np.nan), goal, mask, [200.0, 200.0], 50.0)
    assert not res.success and res.u.shape == (2,)
    assert esc.solve(x, goal, mask, [200.0, 200.0], 50.0).success  # and the next solve starts afresh


def test_a_long_horizon_costs_no_more_and_keeps_the_deadline():
    """k_esc = 30,075 (escape_test="full"): the same 40 stages; a deadline 60 steps ahead holds."""
    esc = EscapeController(M["A"], M["B"], 30125)
    x, goal, mask = _canned(esc, steps_left=60)
    res = esc.solve(x, goal, mask, [200.0, 200.0], 50.0)
    assert res.success and esc.M == 40 and 60 in res.t
    D = np.linalg.norm(res.X_stages[:2].T - [200.0, 200.0], axis=1)
    assert np.all(D[res.t >= 60] > 50.0)
    # the built program is shared: another controller with the same settings builds nothing
    assert EscapeController(M["A"], M["B"], 177).program is esc.program


@pytest.mark.parametrize(
    "overrides",
    [{"escape_test": "full", "zeta": (10.0,) * 4}, {"zeta": (1e4, 1e4)}, {"Sigma_w": (0.0,) * 4}],
    ids=["full_test", "zeta_1e4", "Sigma_w_0"],
)
def test_long_escape_times_fly_a_whole_episode(overrides):
    """Escape times of 14,800 to 33,700 steps (horizons that took seconds per step to build before)."""
    env = uav_spoof_v0.parallel_env(scenario="paper", **overrides)
    pol = baselines.make_policy("bilevel", env)
    res = run_episode(env, pol, seed=0)
    assert res["terminated"] and res["policy_stats"]["esc_failures"] == 0
    (a,) = res["attacked"]
    assert a["k_esc"] > 14000 and a["escaped_in_time"] and not a["reentered"]
    assert res["policy_stats"]["esc_solves"] > 0  # step rate: benchmarks/esc_speed.py (tests time nothing)


def test_fault_case_of_the_solver_benchmark_has_no_solver_failure():
    """Random mission 565731050, 5 UAVs, seed 13: 47 of 302 Ipopt solves failed (estimated speeds
    above v_max + u_max dt). Now none fails (FATROP, with Ipopt finishing the few it stalls on)."""
    env = uav_spoof_v0.parallel_env(scenario="random", scenario_seed=565731050, num_agents=5)
    pol = baselines.make_policy("bilevel", env)
    res = run_episode(env, pol, seed=13)
    st = res["policy_stats"]
    assert st["esc_solves"] > 100 and st["esc_failures"] == 0
    assert res["terminated"]
    late = {a["agent"]: a["exit_step"] - a["deadline_step"] for a in res["attacked"] if a["k_a"] >= 0}
    assert set(late) == {"uav_0", "uav_1", "uav_3"}
    # uav_1's ramped bias is absorbed for 113 steps before the CUSUM fires (16 m off at k_a, 14
    # steps late before): rolled back to its zone entry and dashing out, it now leaves in time too
    assert all(v <= 0 for v in late.values()), late
    assert not any(a["reentered"] for a in res["attacked"] if a["k_a"] >= 0)


def test_bilevel_state_round_trip_continues_an_escape_exactly():
    """get_state/set_state (what training checkpoints save): a fresh policy given the state of one
    in the middle of an escape acts exactly as the original from there on."""
    env = uav_spoof_v0.parallel_env(scenario="paper", r_effect=50.0)
    pol = baselines.make_policy("bilevel", env)
    obs, _ = env.reset(seed=0)
    pol.reset(0)
    while not pol._escaping.any():
        obs, *_ = env.step(pol.act(obs))
    for _ in range(3):  # into the escape: the ESC holds a warm start
        obs, *_ = env.step(pol.act(obs))
    state = pickle.loads(pickle.dumps(pol.get_state()))
    twin = baselines.make_policy("bilevel", env)
    twin.set_state(state)
    for _ in range(20):
        a, b = pol.act(obs), twin.act(obs)
        assert all(np.array_equal(a[k], b[k]) for k in a)
        obs, *_ = env.step(a)


def _straight_run(cfg, steps, u=(0.0, 0.3)):
    """Noise-free flight from (0, 0) north at 2 m/s with a constant command: states and commands."""
    A, B = M["A"], M["B"]
    x, xs, us = np.array([0.0, 0.0, 0.0, 2.0]), [], []
    for _ in range(steps):
        xs.append(x.copy())
        us.append(np.array(u))
        ux, uy = model.velocity_governor(x[2], x[3], u[0], u[1], cfg.dt, cfg.v_max, cfg.u_max)
        x = A @ x + B @ np.array([ux, uy])
    return np.array(xs), np.array(us), x


def test_rollback_dead_reckons_from_the_zone_entry_after_a_late_detection():
    """Detected 120 steps after entering: the monitor's estimate is the plant propagated from the
    last estimate outside the zone with the commanded accelerations (exact without noise), not
    the corrupted one it is given."""
    from uavspoof_env.baselines.rollback import RollbackMonitor

    cfg = make_scenario("paper")
    mon = RollbackMonitor(1, cfg, M["A"], M["B"])
    x_a, r = np.array([[0.0, 105.0]]), np.array([50.0])
    xs, us, x_now = _straight_run(cfg, 250)  # in the zone from about step 130 on
    entry = int(np.argmax(np.linalg.norm(xs[:, :2] - x_a, axis=1) < r[0] + mon.entry_margin))
    assert 80 < len(xs) - entry <= mon.max_back  # a late detection, within the dead-reckoning window
    for x, u in zip(xs, us):
        mon.correct(x[None], np.array([False]), x_a, r)
        mon.record(x[None], u[None])
    corrupted = x_now + [16.0, -12.0, 1.5, -1.0]
    out = mon.correct(corrupted[None], np.array([True]), x_a, r)
    assert mon.rolled[0] and np.allclose(out[0], x_now, atol=1e-9)


def test_rollback_leaves_a_prompt_detection_alone():
    from uavspoof_env.baselines.rollback import RollbackMonitor

    cfg = make_scenario("paper")
    mon = RollbackMonitor(1, cfg, M["A"], M["B"])
    x_a, r = np.array([[0.0, 60.0]]), np.array([50.0])
    xs, us, x_now = _straight_run(cfg, 60)  # inside for about 55 steps, fewer than `late`
    inside = np.linalg.norm(xs[:, :2] - x_a, axis=1) < r[0] + mon.entry_margin
    assert 20 < inside.sum() <= mon.late
    for x, u in zip(xs, us):
        mon.correct(x[None], np.array([False]), x_a, r)
        mon.record(x[None], u[None])
    given = x_now + [3.0, 0.0, 0.0, 0.0]
    out = mon.correct(given[None], np.array([True]), x_a, r)
    assert not mon.rolled[0] and np.array_equal(out[0], given)


def test_rollback_window_is_where_dead_reckoning_stays_within_its_tolerance():
    """max_back from P_n = A P_{n-1} A' + Sigma_w, P_0 = 0, against the closed form of a random walk
    in velocity integrated into position (per axis, q_r and q_v the diagonal of Sigma_w)."""
    from uavspoof_env.baselines.rollback import RollbackMonitor

    cfg = make_scenario("paper")
    mon = RollbackMonitor(1, cfg, M["A"], M["B"])
    q_r, q_v, dt = cfg.Sigma_w[0][0], cfg.Sigma_w[2][2], cfg.dt
    var = lambda n: n * q_r + q_v * dt**2 * (n - 1) * n * (2 * n - 1) / 6  # noqa: E731  (sum of (k dt)^2 q_v)
    n = mon.max_back
    assert var(n - 1) <= 25.0 < var(n) or n == mon.H


def test_bilevel_builds_its_escape_program_when_it_is_made(monkeypatch):
    """The escape program exists before the first detection, so the first escape's act() only
    solves: no program is built inside the closed loop."""
    from uavspoof_env.baselines import esc

    monkeypatch.setattr(esc, "_PROGRAMS", {})
    env = uav_spoof_v0.parallel_env(scenario="paper", r_effect=50)
    pol = baselines.make_policy("bilevel", env)
    assert len(esc._PROGRAMS) == 1 and sorted(pol._esc) == [0, 1, 2]
    built = []
    monkeypatch.setattr(esc, "_Program", lambda *a, **k: built.append(a))
    res = run_episode(env, pol, seed=0)
    assert res["policy_stats"]["esc_solves"] > 0 and not built


def test_keep_out_stops_a_uav_flying_at_a_circle_outside_it():
    """The braking barrier against the plant of Eq. (1a) without noise: UAVs anywhere outside the
    circle, flying at it at any speed they could still stop from, pushed at it by full acceleration,
    never enter it; the commands stay within u_max."""
    from uavspoof_env.baselines.avoid import keep_out
    from uavspoof_env.core import model

    rng = np.random.default_rng(7)
    dt, u_max, radius, n = 0.1, 2.0, 40.0, 200
    m = model.system_matrices(dt)
    h = rng.uniform(0.0, 60.0, n)
    bearing = rng.uniform(0, 2 * np.pi, n)
    out = np.stack([np.cos(bearing), np.sin(bearing)], 1)
    speed = rng.uniform(0.0, 1.0, n) * np.sqrt(2 * 0.5 * u_max * h)  # inward, within what can stop
    tangent = rng.normal(0.0, 2.0, (n, 1)) * np.stack([-out[:, 1], out[:, 0]], 1)
    x = np.hstack([(radius + h)[:, None] * out, -speed[:, None] * out + tangent])
    centres, radii, active = np.zeros((n, 1, 2)), np.full((n, 1), radius), np.ones((n, 1), bool)
    closest = np.full(n, np.inf)
    for _ in range(600):
        u = keep_out(x, -u_max * out, centres, radii, active, dt, u_max)
        assert (np.linalg.norm(u, axis=1) <= u_max + 1e-9).all()
        x = x @ m["A"].T + u @ m["B"].T
        closest = np.minimum(closest, np.linalg.norm(x[:, :2], axis=1))
    assert closest.min() > radius - 0.2  # the first-order bound leaves at most one step's overshoot


def test_keep_out_leaves_uavs_moving_away_or_with_the_circle_inactive_alone():
    from uavspoof_env.baselines.avoid import keep_out

    x = np.array([[50.0, 0.0, 3.0, 0.0], [50.0, 0.0, 0.0, 4.0], [45.0, 0.0, -5.0, 0.0]])
    u = np.array([[0.5, 0.0], [0.0, -1.0], [-2.0, 0.0]])
    active = np.array([[True], [True], [False]])
    out = keep_out(x, u, np.zeros((3, 1, 2)), np.full((3, 1), 40.0), active, 0.1, 2.0)
    np.testing.assert_array_equal(out, u)
    # the same third row with the circle active is turned round
    fixed = keep_out(x[2:], u[2:], np.zeros((1, 1, 2)), np.full((1, 1), 40.0), np.ones((1, 1), bool), 0.1, 2.0)
    assert fixed[0, 0] > u[2, 0]


def test_a_walk_round_keeps_its_side_across_the_circle():
    """A target straight across the circle: the shortest side flips with every small step, the
    kept side does not, so the reference keeps moving the UAV round one way."""
    center, R = np.zeros((1, 2)), np.array([50.0])
    g, g_dot = np.array([[0.0, 60.0]]), np.zeros((1, 2))
    turn = np.zeros(1, dtype=int)
    sides = []
    for x in (0.1, -0.1, 0.1, -0.1):
        ref, _ = avoid_reference(np.array([[x, -60.0]]), g, g_dot, center, R, np.array([True]), turn=turn)
        sides.append(np.sign(ref[0, 0]))
    assert len(set(sides)) == 1 and turn[0] != 0
    shortest = [
        np.sign(avoid_reference(np.array([[x, -60.0]]), g, g_dot, center, R, np.array([True]))[0][0, 0]) for x in (0.1, -0.1)
    ]
    assert shortest[0] != shortest[1]
    avoid_reference(np.array([[60.0, 0.0]]), np.array([[120.0, 0.0]]), g_dot, center, R, np.array([True]), turn=turn)
    assert turn[0] == 0  # the line clears: the side is forgotten
