"""The team monitor (``uavspoof_env/core/team.py``) against independent forms: its statistic
against simulated flights with exact distances, its run lengths against Monte Carlo CUSUMs, its
isolation against hand-built link patterns."""

import math

import numba
import numpy as np
import pytest
from scipy import stats

from uavspoof_env.core import team

DT = 0.1
SIGMA_R = 0.1  # m, UWB two-way ranging
ANISO = np.array([[2.0, 0.6], [0.6, 0.5]])  # m^2
ALLOWANCE = 1.0


def _rotated(rng, S):
    a = rng.uniform(0.0, np.pi)
    Q = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    return Q @ S @ Q.T


@numba.njit(cache=False)
def _statistics(Y, Rm, Sig, sigma_r, live):
    """``T (D, N)`` and ``df (N,)`` of every UAV over draws: GPS readings ``Y (D, N, 2)``, measured
    ranges ``Rm (D, N, N)``, GPS covariances ``Sig (N, 2, 2)``, links ``live (N, N)``."""
    D, N = Y.shape[0], Y.shape[1]
    T = np.zeros((D, N))
    dfs = np.zeros(N, np.int64)
    U = np.empty((N - 1, 2))
    e = np.empty(N - 1)
    Sj = np.empty((N - 1, 2, 2))
    lv = np.empty(N - 1, np.bool_)
    for d in range(D):
        for i in range(N):
            a = 0
            for j in range(N):
                if j != i:
                    U[a] = team.unit_vector(Y[d, i], Y[d, j])
                    e[a] = team.link_residual(Y[d, i], Y[d, j], Rm[d, i, j])
                    Sj[a] = Sig[j]
                    lv[a] = live[i, j]
                    a += 1
            T[d, i], dfs[i] = team.team_statistic(e, U, Sig[i], Sj, sigma_r, lv)
    return T, dfs


@numba.njit(cache=False)
def _step_functions(S, T, df, h, live, inconsistent, t, run, alarm, zone, W, u, Si, Sj):
    """The other step-time functions, compiled (the kernel calls them so)."""
    return (
        team.cusum_step(S, T, df, ALLOWANCE, h),
        team.isolate(live, inconsistent, t),
        team.reacquire(run, alarm, zone, W),
        team.link_variance(u, Si, Sj, SIGMA_R),
    )


def _positions(rng, draws, n, box=300.0, min_sep=20.0):
    """Random 2-D formations, every pair at least ``min_sep`` apart (where the linearisation holds)."""
    P = rng.uniform(0.0, box, (draws, n, 2))
    while True:
        d = np.linalg.norm(P[:, :, None] - P[:, None], axis=-1) + np.eye(n) * 1e9
        bad = d.min(axis=(1, 2)) < min_sep
        if not bad.any():
            return P
        P[bad] = rng.uniform(0.0, box, (bad.sum(), n, 2))


def _readings(rng, P, Sig, bias=None):
    """GPS readings (noise from each UAV's ``Sig`` plus ``bias (D, N, 2)``) and two-way ranges
    (one measurement per link, shared by both ends) of true positions ``P (D, N, 2)``."""
    D, n = P.shape[:2]
    noise = np.einsum("nij,dnj->dni", np.linalg.cholesky(Sig), rng.standard_normal((D, n, 2)))
    Y = P + noise + (0.0 if bias is None else bias)
    v = np.triu(rng.normal(0.0, SIGMA_R, (D, n, n)), 1)
    Rm = np.linalg.norm(P[:, :, None] - P[:, None], axis=-1) + v + np.swapaxes(v, 1, 2)
    return Y, Rm


# --- the statistic -------------------------------------------------------------------------------


def test_covariance_and_statistic_against_the_matrix_forms():
    rng = np.random.default_rng(11)
    for L in (1, 2, 4):
        U = rng.normal(size=(L, 2))
        U /= np.linalg.norm(U, axis=1, keepdims=True)
        Si = _rotated(rng, ANISO)
        Sj = np.stack([_rotated(rng, ANISO) * rng.uniform(0.5, 2.0) for _ in range(L)])
        C = team.link_covariance(U, Si, Sj, SIGMA_R)
        C_ref = U @ Si @ U.T + np.diag(np.einsum("ai,aij,aj->a", U, Sj, U) + SIGMA_R**2)
        assert np.allclose(C, C_ref)
        assert team.link_variance(U[0], Si, Sj[0], SIGMA_R) == pytest.approx(C_ref[0, 0])
        e = rng.normal(size=L)
        live = np.ones(L, bool)
        if L > 1:
            live[1] = False
        T, df = team.team_statistic(e, U, Si, Sj, SIGMA_R, live)
        assert df == live.sum()
        assert T == pytest.approx(e[live] @ np.linalg.solve(C_ref[np.ix_(live, live)], e[live]))
    assert team.team_statistic(e, U, Si, Sj, SIGMA_R, np.zeros(L, bool)) == (0.0, 0)
    yi, yj = np.array([3.0, 4.0]), np.array([0.0, 0.0])
    assert team.link_residual(yi, yj, 4.5) == pytest.approx(0.5)
    assert np.allclose(team.unit_vector(yi, yj), [0.6, 0.8])
    assert np.allclose(team.unit_vector(yi, yi), 0.0)


@pytest.mark.parametrize("n, dropped", [(2, None), (3, None), (5, None), (5, (0, 3))])
def test_statistic_is_chi_square_with_the_live_link_count(n, dropped):
    """Simulated formations, exact distances, anisotropic GPS noise: T of a UAV with L live links
    is chi-square(L) (L = 1, 2, 4, and 3 of 4 with a dropped link)."""
    rng = np.random.default_rng(100 + n + (dropped is not None))
    draws = 20_000
    Sig = np.stack([np.eye(2) if i % 2 else _rotated(rng, ANISO) for i in range(n)])
    live = ~np.eye(n, dtype=bool)
    if dropped is not None:
        live[dropped] = live[dropped[::-1]] = False
    Y, Rm = _readings(rng, _positions(rng, draws, n), Sig)
    T, dfs = _statistics(Y, Rm, Sig, SIGMA_R, live)
    assert list(dfs) == list(live.sum(axis=1))
    for i in {0, n - 1}:
        assert stats.kstest(T[:, i], stats.chi2(dfs[i]).cdf).pvalue > 0.01, (i, dfs[i])


def test_sum_of_link_squares_ignores_the_shared_noise():
    """The per-link squares share UAV i's GPS noise: their sum is not chi-square(L), the joint form is."""
    rng = np.random.default_rng(7)
    n, draws = 5, 20_000
    Sig = np.stack([2.0 * ANISO] + [0.2 * np.eye(2)] * (n - 1))  # UAV 0's own noise dominates its links
    P = _positions(rng, draws, n, box=1000.0, min_sep=100.0)
    Y, Rm = _readings(rng, P, Sig)
    z2 = np.zeros(draws)
    for j in range(1, n):
        for d in range(draws):
            u = team.unit_vector(Y[d, 0], Y[d, j])
            z2[d] += team.link_residual(Y[d, 0], Y[d, j], Rm[d, 0, j]) ** 2 / team.link_variance(u, Sig[0], Sig[j], SIGMA_R)
    T, _ = _statistics(Y, Rm, Sig, SIGMA_R, ~np.eye(n, dtype=bool))
    assert stats.kstest(z2, stats.chi2(n - 1).cdf).pvalue < 1e-6
    assert stats.kstest(T[:, 0], stats.chi2(n - 1).cdf).pvalue > 0.01


def test_a_bias_the_whole_neighbourhood_shares_is_invisible():
    rng = np.random.default_rng(3)
    Sig = np.stack([np.eye(2)] * 4)
    P = _positions(rng, 50, 4)
    Y, Rm = _readings(rng, P, Sig)
    live = ~np.eye(4, dtype=bool)
    T0, _ = _statistics(Y, Rm, Sig, SIGMA_R, live)
    T1, _ = _statistics(Y + np.array([25.0, -40.0]), Rm, Sig, SIGMA_R, live)
    assert np.allclose(T0, T1, rtol=1e-9, atol=1e-9)


# --- the CUSUM, its run lengths and threshold ----------------------------------------------------


def test_cusum_step_by_hand():
    assert team.cusum_step(0.0, 1.0, 2, 1.0, 5.0) == (0.0, False)  # floored at 0
    assert team.cusum_step(2.0, 6.0, 2, 1.0, 5.0) == (5.0, False)  # S = 2 + 6 - 3, not above h
    assert team.cusum_step(2.5, 6.0, 2, 1.0, 5.0) == (0.0, True)  # above h: alarm, restart


def _mc_run_lengths(rng, h, df, allowance, runs, noncentrality=0.0):
    """Run lengths of ``S = max(0, S + X - df - a)`` to ``S > h`` with ``X ~ chi2_df(lambda)``."""
    S = np.zeros(runs)
    rl = np.zeros(runs, dtype=np.int64)
    alive = np.arange(runs)
    k = 0
    while alive.size:
        k += 1
        if noncentrality > 0.0:
            X = rng.noncentral_chisquare(df, noncentrality, alive.size)
        else:
            X = rng.chisquare(df, alive.size)
        S[alive] = np.maximum(0.0, S[alive] + X - df - allowance)
        done = S[alive] > h
        rl[alive[done]] = k
        alive = alive[~done]
    return rl


@pytest.mark.parametrize("df", [1, 2, 4])
def test_arl0_of_the_chain_against_monte_carlo(df):
    rng = np.random.default_rng(20 + df)
    target = 400.0  # steps: 90 onsets per UAV-hour at dt = 0.1 s, short enough to simulate
    h = team.threshold_for_budget(3600.0 / (DT * target), DT, df, ALLOWANCE)
    assert team.arl(h, df, ALLOWANCE) == pytest.approx(target, rel=1e-6)
    rl = _mc_run_lengths(rng, h, df, ALLOWANCE, 20_000)
    assert rl.mean() == pytest.approx(target, rel=0.03), rl.mean()  # standard error 0.7 %


def test_arl1_of_the_chain_against_monte_carlo():
    rng = np.random.default_rng(5)
    h = team.threshold_for_budget(1.0, DT, 2, ALLOWANCE)
    chain = team.arl(h, 2, ALLOWANCE, noncentrality=2.2)  # about a 2 m bias on one UAV of a triangle
    rl = _mc_run_lengths(rng, h, 2, ALLOWANCE, 20_000, noncentrality=2.2)
    assert rl.mean() == pytest.approx(chain, rel=0.02), (rl.mean(), chain)


def test_threshold_round_trips_and_the_chain_has_converged():
    for df, allowance in ((1, 1.0), (2, 0.5), (2, 1.0), (2, 2.0), (4, 1.0)):
        h = team.threshold_for_budget(1.0, DT, df, allowance)
        arl0 = team.arl(h, df, allowance)
        assert 3600.0 / (DT * arl0) == pytest.approx(1.0, rel=1e-6)
        if allowance == 1.0:
            assert team.arl(h, df, allowance, states=2400) == pytest.approx(arl0, rel=2e-3)
    h2 = team.threshold_for_budget(1.0, DT, 2, ALLOWANCE)
    assert h2 == pytest.approx(27.78, abs=0.01)  # the 3-UAV triangle's threshold
    # with the same h fewer live links alarm less: the largest degree's threshold keeps the budget
    assert team.arl(h2, 1, ALLOWANCE) > team.arl(h2, 2, ALLOWANCE) > team.arl(h2, 3, ALLOWANCE)
    assert team.arl(0.0, 2, ALLOWANCE) == pytest.approx(1.0 / stats.chi2(2).sf(3.0))


# --- detection power -----------------------------------------------------------------------------

SIDE = 50.0
TRIANGLE = np.array([[0.0, 0.0], [SIDE, 0.0], [SIDE / 2, SIDE * math.sqrt(3) / 2]])


def _first_alarms(rng, bias_of_step, reps, steps):
    """The step ``k`` of UAV 0's first alarm (counting from 0, the first biased reading; -1: none),
    in the triangle with UAV 0 spoofed by ``bias_of_step(k)`` metres in a random direction and the
    threshold for one false-alarm onset per UAV-hour."""
    h = team.threshold_for_budget(1.0, DT, 2, ALLOWANCE)
    Sig = np.stack([np.eye(2)] * 3)
    live = ~np.eye(3, dtype=bool)
    theta = rng.uniform(0.0, 2 * np.pi, reps)
    direction = np.stack([np.cos(theta), np.sin(theta)], axis=-1)
    S = np.zeros(reps)
    first = np.full(reps, -1)
    for k in range(steps):
        bias = np.zeros((reps, 3, 2))
        bias[:, 0] = bias_of_step(k) * direction
        Y, Rm = _readings(rng, np.broadcast_to(TRIANGLE, (reps, 3, 2)), Sig, bias)
        T, dfs = _statistics(Y, Rm, Sig, SIGMA_R, live)
        for r in range(reps):
            S[r], alarm = team.cusum_step(S[r], T[r, 0], dfs[0], ALLOWANCE, h)
            if alarm and first[r] < 0:
                first[r] = k
    return first


def test_a_constant_bias_alarms_within_a_few_steps():
    first = _first_alarms(np.random.default_rng(8), lambda k: 5.0, reps=300, steps=40)
    assert (first >= 0).all()
    # measured (three seeds): the third biased reading alarms (k = 2) in the median, k <= 8 in all
    assert np.median(first) <= 3 and first.max() <= 15


def test_a_slow_ramp_is_detected_before_3_m():
    ramp = lambda k: 10.0 * min(1.0, k * DT / 30.0)  # noqa: E731  to 10 m over 30 s
    first = _first_alarms(np.random.default_rng(9), ramp, reps=300, steps=300)
    assert (first >= 0).all()
    at = np.array([ramp(k) for k in first])
    # measured (three seeds): median 2.30-2.37 m, 90th percentile 2.83-2.90 m, largest 3.4-3.6 m
    assert np.median(at) < 2.6 and np.quantile(at, 0.9) < 3.1 and at.max() < 4.0


# --- isolation -----------------------------------------------------------------------------------

CLR, SPF, AMB = team.CLEAR, team.SPOOFED, team.AMBIGUOUS


def _links(n, inconsistent, dropped=()):
    live = ~np.eye(n, dtype=bool)
    for i, j in dropped:
        live[i, j] = live[j, i] = False
    flags = np.zeros((n, n), bool)
    for i, j in inconsistent:
        flags[i, j] = flags[j, i] = True
    return live, flags


def _by_bias(n, biased):
    """The inconsistent links when the UAVs of each group share one bias (others honest)."""
    group = np.zeros(n, int)
    for g, members in enumerate(biased, start=1):
        group[list(members)] = g
    return [(i, j) for i in range(n) for j in range(i + 1, n) if group[i] != group[j]]


@pytest.mark.parametrize(
    "n, biased, dropped, t, expected",
    [
        (3, [{0}], (), 1, [SPF, CLR, CLR]),  # one of three
        (5, [{2}], (), 2, [CLR, CLR, SPF, CLR, CLR]),  # one of five
        (5, [{0, 1}], (), 2, [SPF, SPF, CLR, CLR, CLR]),  # two of five sharing one bias
        (5, [{0}, {1}], (), 2, [SPF, SPF, CLR, CLR, CLR]),  # two of five, different biases
        (5, [{0}], [(0, 3)], 2, [SPF, CLR, CLR, CLR, CLR]),  # a dropped link
        (3, [{0}], [(0, 2)], 1, [AMB, AMB, CLR]),  # one link left: either end
        (3, [{0, 1}], (), 2, [AMB, AMB, AMB]),  # two of three sharing, or the third: cannot tell
        (3, [{0}, {1}, {2}], (), 1, [AMB, AMB, AMB]),  # more than one spoofer of three explains
        (4, [{0, 1, 2, 3}], (), 1, [CLR, CLR, CLR, CLR]),  # the whole team shares one bias: invisible
    ],
)
def test_isolation(n, biased, dropped, t, expected):
    live, flags = _links(n, _by_bias(n, biased), dropped)
    if dropped:
        flags[dropped[0]] = flags[dropped[0][::-1]] = True  # a dropped link's flag is not read
    assert list(team.isolate(live, flags, t)) == expected


def test_two_of_three_sharing_a_bias_look_like_the_third_spoofed():
    """The blind spot: under a strict-minority bound the same links accuse the honest third."""
    live, flags = _links(3, _by_bias(3, [{0, 1}]))
    assert list(team.isolate(live, flags, 1)) == list(team.isolate(*_links(3, _by_bias(3, [{2}])), 1)) == [CLR, CLR, SPF]


def test_a_missed_link_still_isolates_when_enough_remain():
    live, flags = _links(5, [(0, 2), (0, 3), (0, 4)])  # a bias at right angles to link 0-1
    assert list(team.isolate(live, flags, 2)) == [SPF, CLR, CLR, CLR, CLR]
    live, flags = _links(5, [(0, 2), (0, 3)])  # two inconsistent links of UAV 0 do not exceed t = 2
    assert list(team.isolate(live, flags, 2)) == [AMB, CLR, AMB, AMB, CLR]


def test_isolation_from_simulated_link_cusums():
    """A regular pentagon, UAV 0 spoofed by 5 m outwards: per-link CUSUMs (one onset per link-hour)
    latched over a window isolate UAV 0 and only it."""
    rng = np.random.default_rng(12)
    n, W, steps = 5, 20, 60
    angle = 2 * np.pi * np.arange(n) / n
    P = 40.0 * np.stack([np.cos(angle), np.sin(angle)], axis=-1)
    Sig = np.stack([np.eye(2)] * n)
    h = team.threshold_for_budget(1.0, DT, 1, ALLOWANCE)
    S = np.zeros((n, n))
    run = np.full((n, n), W)
    live = ~np.eye(n, dtype=bool)
    verdicts = []
    for _ in range(steps):
        bias = np.zeros((1, n, 2))
        bias[0, 0] = 5.0 * P[0] / np.linalg.norm(P[0])
        Y, Rm = _readings(rng, P[None], Sig, bias)
        inconsistent = np.zeros((n, n), bool)
        for i in range(n):
            for j in range(i + 1, n):
                u = team.unit_vector(Y[0, i], Y[0, j])
                z2 = team.link_residual(Y[0, i], Y[0, j], Rm[0, i, j]) ** 2 / team.link_variance(u, Sig[i], Sig[j], SIGMA_R)
                S[i, j], alarm = team.cusum_step(S[i, j], z2, 1, ALLOWANCE, h)
                run[i, j], consistent = team.reacquire(run[i, j], alarm, False, W)  # the same window latches the link
                inconsistent[i, j] = inconsistent[j, i] = not consistent
        verdicts.append(list(team.isolate(live, inconsistent, 2)))
    assert verdicts[0] == [CLR] * n
    assert all(v == [SPF, CLR, CLR, CLR, CLR] for v in verdicts[15:]), verdicts


# --- re-acquisition ------------------------------------------------------------------------------


def test_reacquisition_window_by_hand():
    W = 3
    alarm = [0, 1, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0]
    zone = [0, 0, 0, 1, 1, 0, 0, 0, 0, 0, 0, 0, 0]
    want = [1, 0, 0, 0, 0, 0, 0, 1, 1, 0, 0, 0, 1]
    run, got = W, []
    for a, z in zip(alarm, zone):
        run, trusted = team.reacquire(run, bool(a), bool(z), W)
        got.append(int(trusted))
    assert got == want


def test_reacquisition_window_against_monte_carlo():
    rng = np.random.default_rng(14)
    h = team.threshold_for_budget(1.0, DT, 2, ALLOWANCE)
    W = team.reacquisition_window(h, 2, ALLOWANCE, noncentrality=2.2, miss=0.01)
    assert W == 66  # 6.6 s for about a 2 m bias on one UAV of a triangle
    rl = _mc_run_lengths(rng, h, 2, ALLOWANCE, 40_000, noncentrality=2.2)
    assert np.mean(rl > W) == pytest.approx(0.01, abs=0.003)
    assert np.mean(rl > W - 8) > 0.013


def test_the_step_functions_compile():
    live, flags = _links(3, [(0, 1), (0, 2)])
    u = np.array([0.6, 0.8])
    out = _step_functions(2.5, 6.0, 2, 5.0, live, flags, 1, 3, False, False, 3, u, np.eye(2), ANISO)
    assert out[0] == (0.0, True)
    assert list(out[1]) == [SPF, CLR, CLR]
    assert out[2] == (3, True)
    assert out[3] == pytest.approx(1.0 + u @ ANISO @ u + SIGMA_R**2)


# --- bad arguments -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda: team.threshold_for_budget(0.0, DT, 2, 1.0), "onsets_per_uav_hour"),
        (lambda: team.threshold_for_budget(-1.0, DT, 2, 1.0), "onsets_per_uav_hour"),
        (lambda: team.threshold_for_budget(float("nan"), DT, 2, 1.0), "onsets_per_uav_hour"),
        (lambda: team.threshold_for_budget(1e7, DT, 2, 1.0), "onsets_per_uav_hour"),  # beyond h = 0
        (lambda: team.threshold_for_budget(1.0, 0.0, 2, 1.0), "dt"),
        (lambda: team.threshold_for_budget(1.0, DT, 0, 1.0), "df"),
        (lambda: team.threshold_for_budget(1.0, DT, 2.5, 1.0), "df"),
        (lambda: team.threshold_for_budget(1.0, DT, 2, 0.0), "allowance"),
        (lambda: team.threshold_for_budget(1.0, DT, 2, "1"), "allowance"),
        (lambda: team.arl(-1.0, 2, 1.0), "h"),
        (lambda: team.arl(10.0, 2, 1.0, noncentrality=-0.5), "noncentrality"),
        (lambda: team.reacquisition_window(20.0, 2, 1.0, 2.0, miss=1.5), "miss"),
        (lambda: team.reacquisition_window(20.0, 2, 1.0, 0.0), "noncentrality"),
    ],
)
def test_bad_arguments_are_refused_by_name(call, name):
    with pytest.raises(ValueError, match=name):
        call()
