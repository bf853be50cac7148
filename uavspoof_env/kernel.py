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

from uavspoof_env import actions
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
# observation layout (uavspoof_env.observation.FIELDS), M = number of neighbour slots
OBS_FIXED = 38


def _source_hash() -> str:
    files = [Path(m.__file__) for m in (actions, bezier, consensus, detector, escape, estimator, model, spoofer)]
    return hashlib.sha1(b"".join(f.read_bytes() for f in files)).hexdigest()[:10]


_HASH = _source_hash()


def _compiled(fn):
    """``numba.njit`` with the on-disk cache keyed by this module and the core sources; no GIL,
    so threads can step disjoint worlds at once."""
    fn.__qualname__ = f"{fn.__qualname__}_{_HASH}"
    return numba.njit(cache=True, nogil=True, error_model="numpy")(fn)


@_compiled
def _step_world(e, a, noise, X, B, I, k, terminated, C, W, max_steps, Q, K_gps, neighbours, out, truncated):
    """One step of world ``e`` (see the module docstring for the arrays)."""
    N = X.shape[1]
    dt, u_max = Q[DT], Q[U_MAX]
    k[e] += 1
    kk = k[e]
    g_idx = min(kk - 1, K_gps.shape[0] - 1)  # Est. 1 gains by steps since reset (last: the fixed point)
    xa_x, xa_y, r_eff, r_deny = W[e, XA], W[e, XA + 1], W[e, R_EFF], W[e, R_DENY]
    any_new = False
    for i in range(N):
        x, b, n = X[e, i], B[e, i], noise[e, i]
        # action mapping (uavspoof_env.actions) and the coordination input
        u_x, u_y = actions.u_from_action(a[e, i, 0], u_max), actions.u_from_action(a[e, i, 1], u_max)
        if Q[ENV_COORD] > 0:  # eq rb control on what the UAV has on board (disagreement of the last step)
            err = np.sqrt((x[G] - x[RH]) ** 2 + (x[G + 1] - x[RH + 1]) ** 2)
            attacked = consensus.attacked_indicator(b[ALARM], b[KNOWN], x[G], x[G + 1], xa_x, xa_y, r_eff)
            z = consensus.coordination_input(err, x[DIS], attacked, W[e, RHO], Q[K_E], Q[K_S])
        else:
            z = actions.z_from_action(a[e, i, 2], Q[Z_TOP])
        # plant (eq1 sys a; B has no dt^2/2 position term, as printed) behind the velocity governor
        u_x, u_y = model.velocity_governor(x[V], x[V + 1], u_x, u_y, dt, Q[V_MAX], u_max)
        v_prev_x, v_prev_y = x[V], x[V + 1]
        w = n[0:4] * Q[NOISE_SCALE : NOISE_SCALE + 4]
        x[R], x[V] = model.axis_plant_step(x[R], v_prev_x, u_x, w[0], w[2], dt)
        x[R + 1], x[V + 1] = model.axis_plant_step(x[R + 1], v_prev_y, u_y, w[1], w[3], dt)
        # coordination state (eq consensus network) and the virtual target g_i(s_i)
        s_prev = x[S]
        x[S] = consensus.coordination_step(s_prev, z)
        x[Z] = z
        x[G] = bezier.horner(C[e, i, COEF_X : COEF_X + 4], x[S])
        x[G + 1] = bezier.horner(C[e, i, COEF_Y : COEF_Y + 4], x[S])
        # spoofer: bias inside the effective range, constant or ramping
        inside = spoofer.in_zone(x[R], x[R + 1], xa_x, xa_y, r_eff)
        b[IN_ZONE] = inside
        x[INSIDE] = x[INSIDE] + 1.0 if inside else 0.0
        frac = spoofer.bias_fraction(x[INSIDE], W[e, RAMP]) if inside else 0.0
        x[D], x[D + 1] = (W[e, BIAS] * frac, W[e, BIAS + 1] * frac) if inside else (0.0, 0.0)
        # sensors (eq1 sys b, c); IMU innovation y^I - C^I (A x_hat + B u - x_hat) = y^I - dt u
        v_G_x, v_G_y = n[4] * Q[NOISE_SCALE + 4], n[5] * Q[NOISE_SCALE + 5]
        v_I_x, v_I_y = n[6] * Q[NOISE_SCALE + 6], n[7] * Q[NOISE_SCALE + 7]
        y_G_x = model.axis_gps_measurement(x[R], x[D], v_G_x)
        y_G_y = model.axis_gps_measurement(x[R + 1], x[D + 1], v_G_y)
        innov_I_x = model.axis_imu_measurement(x[V], v_prev_x, v_I_x) - dt * u_x
        innov_I_y = model.axis_imu_measurement(x[V + 1], v_prev_y, v_I_y) - dt * u_y
        # detector (est d_k, e003, e003.1, e003.2) on the estimate that has not fused spoofed GPS
        alpha_x, beta_x = estimator.axis_prior(x[PA], x[PB], x[PC], dt)
        alpha_y, beta_y = estimator.axis_prior(x[PA + 1], x[PB + 1], x[PC + 1], dt)
        r_prior_x, v_prior_x = estimator.axis_predict(x[RH], x[VH], u_x, dt)
        r_prior_y, v_prior_y = estimator.axis_predict(x[RH + 1], x[VH + 1], u_y, dt)
        x[DH] = detector.axis_attack_estimate(y_G_x, r_prior_x)
        x[DH + 1] = detector.axis_attack_estimate(y_G_y, r_prior_y)
        P_d_x = detector.axis_attack_covariance(alpha_x, Q[Q_R], Q[SIGMA_G])
        P_d_y = detector.axis_attack_covariance(alpha_y, Q[Q_R + 1], Q[SIGMA_G + 1])
        x[CUSUM] = detector.cusum_update(x[CUSUM], detector.axis_chi2_statistic(x[DH], x[DH + 1], P_d_x, P_d_y), Q[DELTA])
        alarm = x[CUSUM] > Q[THRESHOLD]
        onset = alarm and not b[ALARM]
        b[ALARM] = alarm
        # GPS fused unless the alarm is up; once the zone is known, exactly outside r_effect + margin
        trusted = not alarm
        if Q[DENY_KNOWN] > 0 and b[KNOWN]:
            trusted = not spoofer.in_zone(x[RH], x[RH + 1], xa_x, xa_y, r_deny)
        b[TRUSTED] = trusted
        gamma = 1.0 if trusted else 0.0
        # estimator (eq:K_law, eq x estim, eq P_update), per axis
        k_r_x, k_v_x = estimator.axis_gain(alpha_x, beta_x, gamma, Q[Q_R], Q[SIGMA_G])
        k_r_y, k_v_y = estimator.axis_gain(alpha_y, beta_y, gamma, Q[Q_R + 1], Q[SIGMA_G + 1])
        x[RH], x[VH] = estimator.axis_update_estimate(r_prior_x, v_prior_x, x[DH], innov_I_x, k_r_x, k_v_x, Q[KAPPA])
        x[RH + 1], x[VH + 1] = estimator.axis_update_estimate(
            r_prior_y, v_prior_y, x[DH + 1], innov_I_y, k_r_y, k_v_y, Q[KAPPA + 1]
        )
        x[PA], x[PB], x[PC] = estimator.axis_update_covariance(
            alpha_x, beta_x, x[PC], k_r_x, k_v_x, Q[KAPPA], Q[Q_R], Q[Q_V], Q[SIGMA_G], Q[SIGMA_I]
        )
        x[PA + 1], x[PB + 1], x[PC + 1] = estimator.axis_update_covariance(
            alpha_y, beta_y, x[PC + 1], k_r_y, k_v_y, Q[KAPPA + 1], Q[Q_R + 1], Q[Q_V + 1], Q[SIGMA_G + 1], Q[SIGMA_I + 1]
        )
        # Est. 1 (always fuses GPS): the same update with the shared gain table
        r_prior_x, v_prior_x = estimator.axis_predict(x[RG], x[VG], u_x, dt)
        r_prior_y, v_prior_y = estimator.axis_predict(x[RG + 1], x[VG + 1], u_y, dt)
        x[RG], x[VG] = estimator.axis_update_estimate(
            r_prior_x, v_prior_x, y_G_x - r_prior_x, innov_I_x, K_gps[g_idx, 0], K_gps[g_idx, 2], Q[KAPPA]
        )
        x[RG + 1], x[VG + 1] = estimator.axis_update_estimate(
            r_prior_y, v_prior_y, y_G_y - r_prior_y, innov_I_y, K_gps[g_idx, 1], K_gps[g_idx, 3], Q[KAPPA + 1]
        )
        x[U], x[U + 1] = u_x, u_y
        # detection: k^a and the escape time from P_{k^a} (Definition 1)
        if onset:
            I[e, i, K_A] = kk
            I[e, i, K_ESC] = escape.axis_escape_time(
                x[PA : PA + 2], x[PB : PB + 2], x[PC : PC + 2], Q[ZETA : ZETA + 4], Q[ESC_THRESHOLD],
                Q[ESC_FULL] > 0, dt, Q[Q_R : Q_R + 2], Q[Q_C : Q_C + 2], int(Q[ESC_MAX]),
            )  # fmt: skip
        b[KNOWN] = b[KNOWN] or (alarm and inside)  # SPEC decision 8
        out[TRACKING_ERROR, e, i] = s_prev  # progress needs s_{k}; overwritten below
    # outcome: needs every UAV's new s (disagreement) and arrivals
    s = X[e, :, S]
    for i in range(N):
        x, b = X[e, i], B[e, i]
        progress = x[S] - out[TRACKING_ERROR, e, i]
        track_err = np.sqrt((x[G] - x[R]) ** 2 + (x[G + 1] - x[R + 1]) ** 2)
        x[DIS] = consensus.neighbour_disagreement(s, neighbours, i)
        if x[S] >= 1.0 and not b[ARRIVED]:
            dx, dy = x[R] - C[e, i, GOAL], x[R + 1] - C[e, i, GOAL + 1]
            if dx * dx + dy * dy <= Q[ARRIVAL_R2]:
                b[ARRIVED] = True
                I[e, i, ARRIVAL] = kk
                any_new = True
        err = abs(x[R] - x[RH]) > Q[ZETA] or abs(x[R + 1] - x[RH + 1]) > Q[ZETA + 1]
        late = b[IN_ZONE] and b[KNOWN] and I[e, i, K_A] >= 0 and kk > I[e, i, K_A] + I[e, i, K_ESC]
        out[COST_ZONE, e, i] = 1.0 if late else 0.0
        out[COST_ESTIMATION, e, i] = 1.0 if err else 0.0
        out[COST, e, i] = out[COST_ZONE, e, i] + out[COST_ESTIMATION, e, i]
        out[TRACKING_ERROR, e, i] = track_err
        out[REWARD, e, i] = (
            W[e, W_PROGRESS] * min(progress, W[e, RHO])  # actual progress, capped at rho
            - Q[W_TRACK] * track_err
            - Q[W_COORD] * abs(x[DIS])
            - Q[W_EFFORT] * (x[U] * x[U] + x[U + 1] * x[U + 1])
        )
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


@_compiled
def write_observations(e0, e1, X, B, I, k, C, W, Q, neighbours, obs):
    """Observations of worlds ``[e0, e1)`` into ``obs (E, N, obs_dim)`` float32, in the layout of
    :data:`uavspoof_env.observation.FIELDS` with ``M = neighbours.shape[1]`` neighbour slots."""
    N, M = X.shape[1], neighbours.shape[1]
    dt = Q[DT]
    for e in range(e0, e1):
        t = k[e] * dt
        for i in range(N):
            x, b, o = X[e, i], B[e, i], obs[e, i]
            for j in range(8):  # x_hat, x_hat_gps: [r^x, r^y, v^x, v^y]
                o[j] = x[(RH, RH + 1, VH, VH + 1, RG, RG + 1, VG, VG + 1)[j]]
            o[8], o[9] = x[G], x[G + 1]
            vel = x[Z] / dt  # target velocity g_i'(s_i) z_{i,k-1} / dt (SPEC decision 2)
            o[10] = bezier.horner_derivative(C[e, i, COEF_X : COEF_X + 4], x[S]) * vel
            o[11] = bezier.horner_derivative(C[e, i, COEF_Y : COEF_Y + 4], x[S]) * vel
            o[12], o[13] = C[e, i, GOAL], C[e, i, GOAL + 1]
            o[14], o[15], o[16] = x[S], x[Z], x[DIS]
            for m in range(M):  # neighbour slot m: the m-th neighbour in index order, or padding
                j = neighbours[i, m]
                o[17 + m] = X[e, j, S] if j >= 0 else 0.0
                o[17 + M + m] = 1.0 if j >= 0 else 0.0
            p = 17 + 2 * M
            o[p], o[p + 1], o[p + 2], o[p + 3] = x[DH], x[DH + 1], x[CUSUM], 1.0 if b[ALARM] else 0.0
            # upper triangle of the 4x4 P in the order [r^x, r^y, v^x, v^y]; the axes never couple
            p += 4
            o[p], o[p + 1], o[p + 2], o[p + 3] = x[PA], 0.0, x[PB], 0.0
            o[p + 4], o[p + 5], o[p + 6] = x[PA + 1], 0.0, x[PB + 1]
            o[p + 7], o[p + 8], o[p + 9] = x[PC], 0.0, x[PC + 1]
            p += 10
            detected = I[e, i, K_A] >= 0
            o[p] = (k[e] - I[e, i, K_A]) * dt if detected else -1.0
            o[p + 1] = I[e, i, K_ESC] * dt if detected else -1.0
            known = b[KNOWN]
            o[p + 2] = 1.0 if known else 0.0
            o[p + 3] = W[e, XA] if known else 0.0
            o[p + 4] = W[e, XA + 1] if known else 0.0
            o[p + 5] = W[e, R_EFF] if known else 0.0
            o[p + 6] = t


@_compiled
def step_worlds(e0, e1, a, noise, X, B, I, k, terminated, C, W, max_steps, Q, K_gps, neighbours, out, truncated, obs):
    """The world step for worlds ``[e0, e1)``, then their observations (while the worlds are in cache)."""
    for e in range(e0, e1):
        _step_world(e, a, noise, X, B, I, k, terminated, C, W, max_steps, Q, K_gps, neighbours, out, truncated)
    write_observations(e0, e1, X, B, I, k, C, W, Q, neighbours, obs)


@_compiled
def standard_normal(rng, out):
    """Fill ``out`` with ``rng``'s standard normals: the stream of ``rng.standard_normal(out.shape)``,
    drawn in compiled code (about 3x numpy's call for thousands of UAVs; numpy's call is cheaper for a few)."""
    flat = out.reshape(-1)
    for j in range(flat.size):
        flat[j] = rng.standard_normal()


def first_non_finite(a: np.ndarray) -> int:
    """Flat index of the first non-finite entry of ``a``, or -1."""
    return int(_first_non_finite(a.reshape(-1)))


@_compiled
def _first_non_finite(flat):
    for j in range(flat.size):
        if not np.isfinite(flat[j]):
            return j
    return -1
