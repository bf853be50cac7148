"""The compiled world step: one pass over worlds and UAVs, in numba.

:func:`step_worlds` is the whole step of :class:`uavspoof_env.world.World` for the worlds
``[e0, e1)``: action mapping, velocity governor, plant, spoofer, sensors, the on-board monitor
(detector, both estimators, covariance, escape time), coordination state, reward, costs, episode
flags and the observations. It is written as calls to the paper's per-axis closed forms in
:mod:`uavspoof_env.core` (``register_jitable`` functions, compiled into this kernel), one line a
stage, so the equations exist once.

Memory layout (agent-major, so one UAV's fields share cache lines): ``X (E, N, NX)`` float64
holds the vectors and scalars of each UAV at the offsets below, ``B (E, N, NB)`` its flags, ``I (E,
N, NI)`` its step counters; ``C (E, N, NC)`` its path (power-basis coefficients, goal) and ``W (E,
NW)`` each world's spoofer and rates; ``Q`` the shared parameters.

Nothing here runs at import: numba compiles on the first step of a process, or loads the compiled
code from its on-disk cache (``cache=True``). numba's cache checks only the timestamp of the file
that holds the cached function, not of the ``core`` files compiled into it, so the cache key below
includes a hash of those sources.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numba
import numpy as np

from uavspoof_env import actions, normals
from uavspoof_env.core import bezier, consensus, detector, escape, estimator, model, spoofer

# X: per-UAV float64 fields (pairs are (x, y))
R, V, RH, VH, RG, VG, U, G, D, DH, PA, PB, PC = range(0, 26, 2)
S, Z, CUSUM, INSIDE, DIS = range(26, 31)
NX = 31
# B: per-UAV flags
ALARM, TRUSTED, IN_ZONE, KNOWN, ARRIVED = range(5)
NB = 5
# I: per-UAV step counters
K_A, K_ESC, ARRIVAL = range(3)
NI = 3
# C: per-UAV path: power-basis coefficients of g_i, x then y (c_0..c_3), then the goal g_i(1)
COEF_X, COEF_Y, GOAL = 0, 4, 8
NC = 10
# W: per-world mission data
XA, R_EFF, R_DENY, BIAS, RAMP, RHO, W_PROGRESS = 0, 2, 3, 4, 6, 7, 8
NW = 9
# Q: shared parameters; pairs are per axis (x, y)
(DT, V_MAX, U_MAX, THRESHOLD, DELTA, ESC_THRESHOLD, ESC_FULL, DENY_KNOWN, ARRIVAL_R2, W_TRACK, W_COORD, W_EFFORT,
 W_ARRIVAL, Z_TOP, K_E, K_S, ENV_COORD, ESC_MAX) = range(18)  # fmt: skip
Q_R, Q_V, SIGMA_G, SIGMA_I, KAPPA, Q_C = range(18, 30, 2)
ZETA = 30  # 4 entries (position test: the first 2)
NOISE_SCALE = 34  # 8 entries: w (4), v^G (2), v^I (2)
NQ = 42
# out: per-UAV step outcome
REWARD, COST_ZONE, COST_ESTIMATION, COST, TRACKING_ERROR = range(5)
OUTCOME_KEYS = ("reward", "cost_zone", "cost_estimation", "cost", "tracking_error")
CHUNK_UAVS = 256  # UAVs per chunk of worlds in step_worlds


def _source_hash() -> str:
    files = [Path(m.__file__) for m in (actions, normals, bezier, consensus, detector, escape, estimator, model, spoofer)]
    return hashlib.sha1(b"".join(f.read_bytes() for f in files)).hexdigest()[:10]


_HASH = _source_hash()


def _compiled(fn):
    """``numba.njit`` with the on-disk cache keyed by this module and the core sources; no GIL,
    so threads can step disjoint worlds at once."""
    fn.__qualname__ = f"{fn.__qualname__}_{_HASH}"
    return numba.njit(cache=True, nogil=True, error_model="numpy")(fn)


@_compiled
def _step_worlds(e0, e1, st, a, noise, X, B, I, k, terminated, C, W, max_steps, Q, K_gps, neighbours, out, truncated):
    """One step of the worlds ``[e0, e1)`` (see the module docstring for the arrays). Each UAV's
    state is read into local variables named after the paper's symbols, advanced, and written back.

    One function body on purpose: numba reference-counts every array passed to a call, even an
    inlined one (atomic counts on 13 arrays per world, and on ``C`` per path evaluation); moving
    the world body here from an inlined function made the kernel 21-27 % faster, bit for bit the
    same. The shared parameters are read once, into locals.

    Noise: with a PCG64 state ``st`` (:mod:`uavspoof_env.normals`) each UAV draws its 8 normals
    in order, the stream of ``standard_normal((E, N, 8))``, and ``st`` is advanced in place; with
    ``st`` empty they are read from ``noise`` (drawn beforehand). Drawing inline saves the pass and
    the buffer (7-10 % of the step); drawing one UAV ahead, to overlap the arithmetic, measured the
    same, since the kernel is bound by instruction throughput, not latency."""
    N = X.shape[1]
    dt, v_max, u_max, delta, threshold = Q[DT], Q[V_MAX], Q[U_MAX], Q[DELTA], Q[THRESHOLD]
    q_r_x, q_r_y, q_v_x, q_v_y = Q[Q_R], Q[Q_R + 1], Q[Q_V], Q[Q_V + 1]
    sigma_G_x, sigma_G_y, sigma_I_x, sigma_I_y = Q[SIGMA_G], Q[SIGMA_G + 1], Q[SIGMA_I], Q[SIGMA_I + 1]
    kappa_x, kappa_y = Q[KAPPA], Q[KAPPA + 1]
    env_coord, deny_known = Q[ENV_COORD] > 0, Q[DENY_KNOWN] > 0
    # standard deviations of the noise: w (r^x, r^y, v^x, v^y), v^G (x, y), v^I (x, y)
    sd_wr_x, sd_wr_y, sd_wv_x, sd_wv_y = Q[NOISE_SCALE], Q[NOISE_SCALE + 1], Q[NOISE_SCALE + 2], Q[NOISE_SCALE + 3]
    sd_G_x, sd_G_y, sd_I_x, sd_I_y = Q[NOISE_SCALE + 4], Q[NOISE_SCALE + 5], Q[NOISE_SCALE + 6], Q[NOISE_SCALE + 7]
    k_e, k_s, z_top, arrival_r2 = Q[K_E], Q[K_S], Q[Z_TOP], Q[ARRIVAL_R2]
    w_track, w_coord, w_effort = Q[W_TRACK], Q[W_COORD], Q[W_EFFORT]
    zeta_x, zeta_y = Q[ZETA], Q[ZETA + 1]
    draw = st.size > 0
    hi, lo, inc_hi, inc_lo = np.uint64(0), np.uint64(0), np.uint64(0), np.uint64(0)
    if draw:
        hi, lo, inc_hi, inc_lo = st[0], st[1], st[2], st[3]
    for e in range(e0, e1):
        k[e] += 1
        kk = k[e]
        g_idx = min(kk - 1, K_gps.shape[0] - 1)  # Est. 1 gains by steps since reset (last: the fixed point)
        kg_r_x, kg_r_y, kg_v_x, kg_v_y = K_gps[g_idx, 0], K_gps[g_idx, 1], K_gps[g_idx, 2], K_gps[g_idx, 3]
        xa_x, xa_y, r_eff, r_deny = W[e, XA], W[e, XA + 1], W[e, R_EFF], W[e, R_DENY]
        any_new = False
        for i in range(N):
            r_x, r_y, v_x, v_y = X[e, i, R], X[e, i, R + 1], X[e, i, V], X[e, i, V + 1]
            rh_x, rh_y, vh_x, vh_y = X[e, i, RH], X[e, i, RH + 1], X[e, i, VH], X[e, i, VH + 1]
            # action mapping (uavspoof_env.actions) and the coordination input
            u_x, u_y = actions.u_from_action(a[e, i, 0], u_max), actions.u_from_action(a[e, i, 1], u_max)
            if env_coord:  # Eq. (5) on what the UAV has on board (disagreement of the last step)
                g_x, g_y = X[e, i, G], X[e, i, G + 1]
                err = np.sqrt((g_x - rh_x) ** 2 + (g_y - rh_y) ** 2)
                attacked = consensus.attacked_indicator(B[e, i, ALARM], B[e, i, KNOWN], g_x, g_y, xa_x, xa_y, r_eff)
                z = consensus.coordination_input(err, X[e, i, DIS], attacked, W[e, RHO], k_e, k_s)
            else:
                z = actions.z_from_action(a[e, i, 2], z_top)
            # plant (Eq. (1a); B has no dt^2/2 position term, as printed) behind the velocity governor
            u_x, u_y = model.velocity_governor(v_x, v_y, u_x, u_y, dt, v_max, u_max)
            v_prev_x, v_prev_y = v_x, v_y
            if draw:  # standard normals: w (4), v^G (2), v^I (2)
                n0, hi, lo = normals.standard_normal(hi, lo, inc_hi, inc_lo)
                n1, hi, lo = normals.standard_normal(hi, lo, inc_hi, inc_lo)
                n2, hi, lo = normals.standard_normal(hi, lo, inc_hi, inc_lo)
                n3, hi, lo = normals.standard_normal(hi, lo, inc_hi, inc_lo)
                n4, hi, lo = normals.standard_normal(hi, lo, inc_hi, inc_lo)
                n5, hi, lo = normals.standard_normal(hi, lo, inc_hi, inc_lo)
                n6, hi, lo = normals.standard_normal(hi, lo, inc_hi, inc_lo)
                n7, hi, lo = normals.standard_normal(hi, lo, inc_hi, inc_lo)
            else:
                n0, n1, n2, n3 = noise[e, i, 0], noise[e, i, 1], noise[e, i, 2], noise[e, i, 3]
                n4, n5, n6, n7 = noise[e, i, 4], noise[e, i, 5], noise[e, i, 6], noise[e, i, 7]
            w_r_x, w_r_y = n0 * sd_wr_x, n1 * sd_wr_y
            w_v_x, w_v_y = n2 * sd_wv_x, n3 * sd_wv_y
            r_x, v_x = model.axis_plant_step(r_x, v_prev_x, u_x, w_r_x, w_v_x, dt)
            r_y, v_y = model.axis_plant_step(r_y, v_prev_y, u_y, w_r_y, w_v_y, dt)
            # coordination state (Eq. (4)) and the virtual target g_i(s_i)
            s_prev = X[e, i, S]
            s = consensus.coordination_step(s_prev, z)
            # spoofer: bias inside the effective range, constant or ramping
            inside = spoofer.in_zone(r_x, r_y, xa_x, xa_y, r_eff)
            if inside:
                steps_inside = X[e, i, INSIDE] + 1.0
                frac = spoofer.bias_fraction(steps_inside, W[e, RAMP])
                d_x, d_y = W[e, BIAS] * frac, W[e, BIAS + 1] * frac
            else:
                steps_inside, d_x, d_y = 0.0, 0.0, 0.0
            # sensors (Eqs. (1b, 1c)); IMU innovation y^I - C^I (A x_hat + B u - x_hat) = y^I - dt u
            y_G_x = model.axis_gps_measurement(r_x, d_x, n4 * sd_G_x)
            y_G_y = model.axis_gps_measurement(r_y, d_y, n5 * sd_G_y)
            innov_I_x = model.axis_imu_measurement(v_x, v_prev_x, n6 * sd_I_x) - dt * u_x
            innov_I_y = model.axis_imu_measurement(v_y, v_prev_y, n7 * sd_I_y) - dt * u_y
            # detector (Eq. (9), Eq. (10), Eq. (11), Eq. (12)) on the estimate that has not fused spoofed GPS
            a_x, b_x, c_x = X[e, i, PA], X[e, i, PB], X[e, i, PC]
            a_y, b_y, c_y = X[e, i, PA + 1], X[e, i, PB + 1], X[e, i, PC + 1]
            alpha_x, beta_x = estimator.axis_prior(a_x, b_x, c_x, dt)
            alpha_y, beta_y = estimator.axis_prior(a_y, b_y, c_y, dt)
            r_prior_x, v_prior_x = estimator.axis_predict(rh_x, vh_x, u_x, dt)
            r_prior_y, v_prior_y = estimator.axis_predict(rh_y, vh_y, u_y, dt)
            d_hat_x = detector.axis_attack_estimate(y_G_x, r_prior_x)
            d_hat_y = detector.axis_attack_estimate(y_G_y, r_prior_y)
            P_d_x = detector.axis_attack_covariance(alpha_x, q_r_x, sigma_G_x)
            P_d_y = detector.axis_attack_covariance(alpha_y, q_r_y, sigma_G_y)
            S_k = detector.cusum_update(X[e, i, CUSUM], detector.axis_chi2_statistic(d_hat_x, d_hat_y, P_d_x, P_d_y), delta)
            alarm = S_k > threshold
            onset = alarm and not B[e, i, ALARM]
            known = B[e, i, KNOWN]
            # GPS fused unless the alarm is up; once the zone is known, exactly outside r_effect + margin
            trusted = not alarm
            if deny_known and known:
                trusted = not spoofer.in_zone(rh_x, rh_y, xa_x, xa_y, r_deny)
            gamma = 1.0 if trusted else 0.0
            # estimator (the K_k law (below Eq. (7)), Eq. (6), Eq. (7)), per axis
            k_r_x, k_v_x = estimator.axis_gain(alpha_x, beta_x, gamma, q_r_x, sigma_G_x)
            k_r_y, k_v_y = estimator.axis_gain(alpha_y, beta_y, gamma, q_r_y, sigma_G_y)
            rh_x, vh_x = estimator.axis_update_estimate(r_prior_x, v_prior_x, d_hat_x, innov_I_x, k_r_x, k_v_x, kappa_x)
            rh_y, vh_y = estimator.axis_update_estimate(r_prior_y, v_prior_y, d_hat_y, innov_I_y, k_r_y, k_v_y, kappa_y)
            a_x, b_x, c_x = estimator.axis_update_covariance(
                alpha_x, beta_x, c_x, k_r_x, k_v_x, kappa_x, q_r_x, q_v_x, sigma_G_x, sigma_I_x
            )
            a_y, b_y, c_y = estimator.axis_update_covariance(
                alpha_y, beta_y, c_y, k_r_y, k_v_y, kappa_y, q_r_y, q_v_y, sigma_G_y, sigma_I_y
            )
            # Est. 1 (always fuses GPS): the same update with the shared gain table
            r_prior_x, v_prior_x = estimator.axis_predict(X[e, i, RG], X[e, i, VG], u_x, dt)
            r_prior_y, v_prior_y = estimator.axis_predict(X[e, i, RG + 1], X[e, i, VG + 1], u_y, dt)
            rg_x, vg_x = estimator.axis_update_estimate(r_prior_x, v_prior_x, y_G_x - r_prior_x, innov_I_x, kg_r_x, kg_v_x, kappa_x)
            rg_y, vg_y = estimator.axis_update_estimate(r_prior_y, v_prior_y, y_G_y - r_prior_y, innov_I_y, kg_r_y, kg_v_y, kappa_y)
            # write the UAV back
            X[e, i, R], X[e, i, R + 1], X[e, i, V], X[e, i, V + 1] = r_x, r_y, v_x, v_y
            X[e, i, RH], X[e, i, RH + 1], X[e, i, VH], X[e, i, VH + 1] = rh_x, rh_y, vh_x, vh_y
            X[e, i, RG], X[e, i, RG + 1], X[e, i, VG], X[e, i, VG + 1] = rg_x, rg_y, vg_x, vg_y
            X[e, i, U], X[e, i, U + 1], X[e, i, D], X[e, i, D + 1] = u_x, u_y, d_x, d_y
            g_x = bezier.horner((C[e, i, COEF_X], C[e, i, COEF_X + 1], C[e, i, COEF_X + 2], C[e, i, COEF_X + 3]), s)
            g_y = bezier.horner((C[e, i, COEF_Y], C[e, i, COEF_Y + 1], C[e, i, COEF_Y + 2], C[e, i, COEF_Y + 3]), s)
            X[e, i, G], X[e, i, G + 1] = g_x, g_y
            X[e, i, DH], X[e, i, DH + 1] = d_hat_x, d_hat_y
            X[e, i, PA], X[e, i, PB], X[e, i, PC] = a_x, b_x, c_x
            X[e, i, PA + 1], X[e, i, PB + 1], X[e, i, PC + 1] = a_y, b_y, c_y
            X[e, i, S], X[e, i, Z], X[e, i, CUSUM], X[e, i, INSIDE] = s, z, S_k, steps_inside
            B[e, i, ALARM], B[e, i, TRUSTED], B[e, i, IN_ZONE] = alarm, trusted, inside
            B[e, i, KNOWN] = known or (alarm and inside)  # SPEC decision 8
            # detection: k^a and the escape time from P_{k^a} (Definition 1)
            if onset:
                I[e, i, K_A] = kk
                I[e, i, K_ESC] = escape.axis_escape_time(
                    X[e, i, PA : PA + 2], X[e, i, PB : PB + 2], X[e, i, PC : PC + 2], Q[ZETA : ZETA + 4], Q[ESC_THRESHOLD],
                    Q[ESC_FULL] > 0, dt, Q[Q_R : Q_R + 2], Q[Q_C : Q_C + 2], int(Q[ESC_MAX]),
                )  # fmt: skip
            # outcome of this UAV: arrival, costs, tracking error, the reward but for its coordination term
            track_err = np.sqrt((g_x - r_x) ** 2 + (g_y - r_y) ** 2)
            if s >= 1.0 and not B[e, i, ARRIVED]:
                dx, dy = r_x - C[e, i, GOAL], r_y - C[e, i, GOAL + 1]
                if dx * dx + dy * dy <= arrival_r2:
                    B[e, i, ARRIVED] = True
                    I[e, i, ARRIVAL] = kk
                    any_new = True
            err = abs(r_x - rh_x) > zeta_x or abs(r_y - rh_y) > zeta_y
            k_a = I[e, i, K_A]
            late = inside and B[e, i, KNOWN] and k_a >= 0 and kk > k_a + I[e, i, K_ESC]
            cost_zone, cost_estimation = 1.0 if late else 0.0, 1.0 if err else 0.0
            out[COST_ZONE, e, i], out[COST_ESTIMATION, e, i] = cost_zone, cost_estimation
            out[COST, e, i] = cost_zone + cost_estimation
            out[TRACKING_ERROR, e, i] = track_err
            # progress (actual, capped at rho) and tracking; the coordination term needs every new s
            out[REWARD, e, i] = W[e, W_PROGRESS] * min(s - s_prev, W[e, RHO]) - w_track * track_err
        # disagreement: needs every UAV's new s
        for i in range(N):
            neighbour_sum, degree = 0.0, 0
            for m in range(neighbours.shape[1]):  # neighbour list, padded with -1
                j = neighbours[i, m]
                if j < 0:
                    break
                neighbour_sum += X[e, j, S]
                degree += 1
            dis = consensus.neighbour_disagreement(X[e, i, S], neighbour_sum, degree)
            X[e, i, DIS] = dis
            u_x, u_y = X[e, i, U], X[e, i, U + 1]
            out[REWARD, e, i] = out[REWARD, e, i] - w_coord * abs(dis) - w_effort * (u_x * u_x + u_y * u_y)
        finished = False  # the last UAV of the world arrived this step
        if any_new:
            all_arrived = True
            for i in range(N):
                all_arrived = all_arrived and B[e, i, ARRIVED]
            finished = all_arrived and not terminated[e]
            terminated[e] = all_arrived
        if finished and Q[W_ARRIVAL] > 0:
            for i in range(N):
                out[REWARD, e, i] += Q[W_ARRIVAL]
        truncated[e] = kk >= max_steps[e] and not terminated[e]
    if draw:
        st[0], st[1] = hi, lo


@_compiled
def write_observations(e0, e1, X, B, I, k, C, W, Q, neighbours, obs):
    """Observations of worlds ``[e0, e1)`` into ``obs (E, N, obs_dim)`` float32, in the layout of
    :data:`uavspoof_env.observation.FIELDS` with ``M = neighbours.shape[1]`` neighbour slots."""
    N, M = X.shape[1], neighbours.shape[1]
    dt = Q[DT]
    for e in range(e0, e1):
        t = k[e] * dt
        for i in range(N):
            obs[e, i, 0], obs[e, i, 1], obs[e, i, 2], obs[e, i, 3] = X[e, i, RH], X[e, i, RH + 1], X[e, i, VH], X[e, i, VH + 1]
            obs[e, i, 4], obs[e, i, 5], obs[e, i, 6], obs[e, i, 7] = X[e, i, RG], X[e, i, RG + 1], X[e, i, VG], X[e, i, VG + 1]
            obs[e, i, 8], obs[e, i, 9] = X[e, i, G], X[e, i, G + 1]
            # target velocity g_i'(s_i) z_{i,k-1} / dt (SPEC decision 2); 0 once s_i = 1, where the
            # target stops at the goal (s is clipped), or a PD that follows it overshoots the goal
            vel = X[e, i, Z] / dt if X[e, i, S] < 1.0 else 0.0
            obs[e, i, 10] = bezier.horner_derivative((C[e, i, COEF_X], C[e, i, COEF_X + 1], C[e, i, COEF_X + 2], C[e, i, COEF_X + 3]), X[e, i, S]) * vel
            obs[e, i, 11] = bezier.horner_derivative((C[e, i, COEF_Y], C[e, i, COEF_Y + 1], C[e, i, COEF_Y + 2], C[e, i, COEF_Y + 3]), X[e, i, S]) * vel
            obs[e, i, 12], obs[e, i, 13] = C[e, i, GOAL], C[e, i, GOAL + 1]
            obs[e, i, 14], obs[e, i, 15], obs[e, i, 16] = X[e, i, S], X[e, i, Z], X[e, i, DIS]
            for m in range(M):  # neighbour slot m: the m-th neighbour in index order, or padding
                j = neighbours[i, m]
                obs[e, i, 17 + m] = X[e, j, S] if j >= 0 else 0.0
                obs[e, i, 17 + M + m] = 1.0 if j >= 0 else 0.0
            p = 17 + 2 * M
            obs[e, i, p], obs[e, i, p + 1], obs[e, i, p + 2], obs[e, i, p + 3] = (
                X[e, i, DH],
                X[e, i, DH + 1],
                X[e, i, CUSUM],
                1.0 if B[e, i, ALARM] else 0.0,
            )
            # upper triangle of the 4x4 P in the order [r^x, r^y, v^x, v^y]; the axes never couple
            p += 4
            obs[e, i, p], obs[e, i, p + 1], obs[e, i, p + 2], obs[e, i, p + 3] = X[e, i, PA], 0.0, X[e, i, PB], 0.0
            obs[e, i, p + 4], obs[e, i, p + 5], obs[e, i, p + 6] = X[e, i, PA + 1], 0.0, X[e, i, PB + 1]
            obs[e, i, p + 7], obs[e, i, p + 8], obs[e, i, p + 9] = X[e, i, PC], 0.0, X[e, i, PC + 1]
            p += 10
            detected = I[e, i, K_A] >= 0
            obs[e, i, p] = (k[e] - I[e, i, K_A]) * dt if detected else -1.0
            obs[e, i, p + 1] = I[e, i, K_ESC] * dt if detected else -1.0
            known = B[e, i, KNOWN]
            obs[e, i, p + 2] = 1.0 if known else 0.0
            obs[e, i, p + 3] = W[e, XA] if known else 0.0
            obs[e, i, p + 4] = W[e, XA + 1] if known else 0.0
            obs[e, i, p + 5] = W[e, R_EFF] if known else 0.0
            obs[e, i, p + 6] = t


@_compiled
def step_worlds(e0, e1, st, a, noise, X, B, I, k, terminated, C, W, max_steps, Q, K_gps, neighbours, out, truncated, obs):
    """The world step for worlds ``[e0, e1)``, then their observations, a chunk of worlds at a time
    (so the observations are written while the chunk's state is still in cache). The noise: drawn
    inline from the PCG64 state ``st`` (advanced in place), or read from ``noise`` (``st`` empty)."""
    chunk = max(1, CHUNK_UAVS // X.shape[1])
    for c0 in range(e0, e1, chunk):
        c1 = min(c0 + chunk, e1)
        _step_worlds(c0, c1, st, a, noise, X, B, I, k, terminated, C, W, max_steps, Q, K_gps, neighbours, out, truncated)
        write_observations(c0, c1, X, B, I, k, C, W, Q, neighbours, obs)


@_compiled
def standard_normals(st, out):
    """Fill ``out`` with standard normals from the PCG64 state ``st`` (advanced in place): the
    numbers of ``rng.standard_normal(out.shape)`` for ``st = normals.get_state(rng)``. For the
    threaded step, which draws each chunk's noise before handing it over."""
    flat = out.reshape(-1)
    hi, lo, inc_hi, inc_lo = st[0], st[1], st[2], st[3]
    for j in range(flat.size):
        flat[j], hi, lo = normals.standard_normal(hi, lo, inc_hi, inc_lo)
    st[0], st[1] = hi, lo


@_compiled
def covariance_matrices(abc):
    """:func:`uavspoof_env.core.estimator.covariance_from_axes`, compiled: ``(n, 6) -> (n, 4, 4)``."""
    return estimator.covariance_from_axes(abc)
