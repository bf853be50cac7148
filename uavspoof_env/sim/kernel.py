"""The compiled world step: one pass over worlds and UAVs, in numba.

:func:`step_worlds` is the whole step of :class:`uavspoof_env.sim.world.World` for the worlds
``[e0, e1)``, a pipeline of named stages on each UAV: action mapping and coordination input,
plant (velocity governor, Eq. (1a)), spoofer, sensors, the on-board monitor (detector, GPS-trust
gate, both estimators and the covariance, escape time), coordination state and virtual target,
the task (arrival, costs, reward, episode flags), then the observations. The stages are
``register_jitable`` functions of scalars: the paper's per-axis closed forms in
:mod:`uavspoof_env.core` composed in :mod:`uavspoof_env.sim.stages`, the task in
:mod:`uavspoof_env.sim.task`, the observation's derived values in :mod:`uavspoof_env.sim.observation`;
numba compiles them into this kernel, so the equations exist once.

State layout (agent-major, so one UAV's values share cache lines), with the offsets below:

- ``fields (E, N, N_FIELDS)`` float64: each UAV's vectors (pairs are ``(x, y)``) and scalars;
- ``flags (E, N, N_FLAGS)`` bool, ``counters (E, N, N_COUNTERS)`` int64 (step numbers, -1 unset);
- ``paths (E, N, N_PATH)``: each UAV's path (power-basis coefficients of ``g_i`` per axis, goal);
- ``mission (E, N_MISSION)``: each world's rates and reward scale;
- ``zones (E, K, N_ZONE)``: each world's spoofers, one zone slot each (unused slots off);
- ``zone_uav (E, N, K)`` int32: each UAV's steps inside each zone and whether it knows it, packed
  as ``2 steps + known`` (4 bytes a zone: the step streams little more than with one spoofer);
- ``params (N_PARAMS,)``: the parameters all worlds share.

Nothing here runs at import: numba compiles on the first step of a process, or loads the compiled
code from its on-disk cache (``cache=True``). numba's cache checks only the timestamp of the file
that holds the cached function, not of the modules compiled into it (nor the module-level ints it
froze, such as the observation offsets from :data:`uavspoof_env.sim.observation.FIELDS`), so the cache
key below includes a hash of those sources.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numba
import numpy as np
from numba.extending import register_jitable

from uavspoof_env.core import bezier, consensus, detector, escape, estimator, model, spoofer, team
from uavspoof_env.sim import actions, normals, observation, stages, task

# fields: per-UAV float64 values; pairs are (x, y). POS/VEL the true state, *_HAT the on-board
# estimate, *_GPS the always-GPS Est. 1, ACCEL the applied acceleration u, TARGET g_i(s_i), BIAS the
# spoofer's d_k, BIAS_HAT the attack estimate d_hat_k, P_RR/P_RV/P_VV the per-axis entries a, b, c of
# P_k; COORD_S/COORD_Z the coordination state s_i and input z_i, CUSUM the detector's S_k (these
# three in this order), STEPS_INSIDE the steps in the zone whose bias the UAV gets, DISAGREEMENT
# sum_j (s_i - s_j)
(POS, VEL, POS_HAT, VEL_HAT, POS_GPS, VEL_GPS, ACCEL, TARGET, BIAS, BIAS_HAT,
 P_RR, P_RV, P_VV) = range(0, 26, 2)  # fmt: skip
COORD_S, COORD_Z, CUSUM, STEPS_INSIDE, DISAGREEMENT = range(26, 31)
N_FIELDS = 31
P_AXES = slice(P_RR, P_VV + 2)  # a, b, c of P_k per axis, adjacent: what covariance_matrices reads
# flags: per-UAV booleans (IN_ZONE: inside any zone; ATTACKER_KNOWN: any zone known)
ALARM, GPS_TRUSTED, IN_ZONE, ATTACKER_KNOWN, ARRIVED = range(5)
N_FLAGS = 5
# counters: per-UAV step numbers: k^a of the latest detection, its escape time k^esc (steps), arrival;
# with GPS re-acquisition on (reacquire_window > 0) a fourth, the consistent alarmed steps so far
DETECTION_STEP, ESCAPE_STEPS, ARRIVAL_STEP, REACQUIRE_RUN = range(4)
N_COUNTERS = 3
# paths: per-UAV power-basis coefficients of g_i, x then y (c_0..c_3), then the goal g_i(1)
COEF_X, COEF_Y, GOAL = 0, 4, 8
N_PATH = 10
# mission: per-world rho, the progress weight w_p / rho and the top z_top of the coordination action
RHO, W_PROGRESS, Z_TOP = 0, 1, 2
N_MISSION = 3
# zones: per world and zone slot, in the order the step reads them (what each step of a world reads
# first, then what each UAV reads, then the rest: fewer cache lines a world): the attacker x^a at
# step 0 and its velocity v^a (m/s): the zone's centre at step k is x^a_k = x^a + v^a k dt (a
# static spoofer: v^a = 0, and x^a_k = x^a exactly; docs/decisions.md#moving-spoofer), the number
# of waypoints of its route, whether the slot holds a spoofer (docs/decisions.md#spoofer-list) and
# the first step it transmits; the centre at the world's current step and whether the zone
# transmits then (set once a step, so each UAV reads them); the effective and GPS-deny radii, the
# full bias d, the bias ramp (steps), the bias law (0 offset, 1 capture, 2 stealthy, 3 meaconing:
# core.spoofer.BIAS_LAWS), the capture point p, the stealthy law's CUSUM level (1 - eps) h, the
# meaconing law's delay tau (steps, >= 1); the on-board estimate of the centre, its radius widened
# by the estimate's uncertainty, the deny radius on it and whether there is one yet
# (attacker_location="estimated", kept by the world); and the route, up to W_MAX rows (t, x, y)
Z_CENTRE, Z_VEL, Z_N_WAYPOINTS, Z_ON, Z_START, Z_NOW, Z_ACTIVE = 0, 2, 4, 5, 6, 7, 9
Z_R_EFFECT, Z_R_DENY, Z_BIAS, Z_RAMP, Z_LAW, Z_CAPTURE, Z_STEALTH, Z_DELAY = 10, 11, 12, 14, 15, 16, 18, 19
Z_EST, Z_EST_R, Z_EST_DENY, Z_EST_OK = 20, 22, 23, 24
Z_WAYPOINTS, W_MAX = 25, 8
N_ZONE = Z_WAYPOINTS + 3 * W_MAX
# zone_uav: per UAV and zone slot, 2 * (the steps inside it, 0 outside) + (1 if the UAV knows it)
KNOWN_BIT = 1
# params: shared by all worlds; pairs are per axis (x, y)
(DT, V_MAX, U_MAX, THRESHOLD, DELTA, ESC_THRESHOLD, ESC_FULL, DENY_KNOWN, ARRIVAL_R2, W_TRACK, W_COORD, W_EFFORT,
 W_ARRIVAL, K_E, K_S, ENV_COORD, ESC_MAX) = range(17)  # fmt: skip
Q_R, Q_V, SIGMA_G, SIGMA_I, KAPPA, Q_C = range(17, 29, 2)
ZETA = 29  # 4 entries (position test: the first 2)
NOISE_SCALE = 33  # 8 entries: w (4), v^G (2), v^I (2)
LOCATE = 41  # 1: the zones' centres are estimated (the zones table's estimate columns), 0: revealed
# ranging: its settings, and where its observation fields start (0 with ranging off, unread)
RANGE_NOISE, RANGE_MAX, RANGE_DROP, O_GPS, O_RANGE, O_NEIGHBOUR_GPS, O_RANGE_MASK = range(42, 49)
# the team monitor: its per-link threshold, allowance, window (steps), the most UAVs it explains as
# spoofed, and where its observation fields start
TEAM_H_LINK, TEAM_ALLOWANCE, TEAM_WINDOW, TEAM_MAX_SPOOFED, O_TEAM = range(49, 54)
TEAM_GATE = 54  # 1: the team monitor's verdict gates GPS (gps_monitor="team")
# GPS re-acquisition by the paper's monitor: the window (steps, 0: off), the threshold of Est. 1's
# innovation test, that innovation's variance per axis and Est. 1's P at its fixed point (a, b, c
# per axis), which the estimate takes on re-acquisition (docs/decisions.md#gps-re-acquisition)
REACQ_WINDOW, REACQ_THRESHOLD, REACQ_VAR, REACQ_P = 55, 56, 57, 59
N_PARAMS = 65
# team_state: per UAV, from the end: the verdict (1: it gates GPS), whether this step fused GPS, and
# the estimate and P without this step's reading (x_hat 4, then a, b, c per axis); before them the
# steps the links have cleared the UAV in a row, each link's CUSUM and the step of its last alarm (M
# each), first the UAV's CUSUM
TS_CLEAR_RUN, TS_VERDICT, TS_FUSED, TS_DENIED = -13, -12, -11, -10
# out: per-UAV step outcome
REWARD, COST_ZONE, COST_ESTIMATION, COST, TRACKING_ERROR = range(5)
OUTCOME_KEYS = ("reward", "cost_zone", "cost_estimation", "cost", "tracking_error")
CHUNK_UAVS = 256  # UAVs per chunk of worlds in step_worlds


# what write_observations writes: observation field -> (its size, the neighbour-slot fields before it)
_OBS_WRITTEN = {
    "x_hat": (4, 0), "x_hat_gps": (4, 0), "target": (2, 0), "target_velocity": (2, 0), "goal": (2, 0), "s": (1, 0),
    "z_prev": (1, 0), "disagreement": (1, 0), "neighbour_s": ("M", 0), "neighbour_mask": ("M", 1), "d_hat": (2, 2),
    "S": (1, 2), "alarm": (1, 2), "P": (10, 2), "time_since_detection": (1, 2), "escape_time": (1, 2),
    "attacker_known": (1, 2), "attacker": (2, 2), "r_effect": (1, 2), "time": (1, 2), "zones": ("Z", 2),
}  # fmt: skip


def _obs_offsets() -> dict[str, int]:
    """Start of each observation field with no neighbour slots (the writer adds ``M`` per
    neighbour-slot field before it), from :data:`uavspoof_env.sim.observation.FIELDS`, checked against
    what :func:`write_observations` writes."""
    declared = {name: (size, observation.field_offset(name)[1]) for name, size, _ in observation.FIELDS}
    if declared != _OBS_WRITTEN:
        raise ImportError(
            "uavspoof_env.sim.observation.FIELDS differs from what kernel.write_observations writes (field: (size, "
            f"neighbour-slot fields before it)): FIELDS {declared}, the writer {_OBS_WRITTEN}; update write_observations"
        )
    return {name: observation.field_offset(name)[0] for name in declared}


_OBS = _obs_offsets()
OBS_X_HAT, OBS_X_HAT_GPS, OBS_TARGET = _OBS["x_hat"], _OBS["x_hat_gps"], _OBS["target"]
OBS_TARGET_VELOCITY, OBS_GOAL, OBS_S = _OBS["target_velocity"], _OBS["goal"], _OBS["s"]
OBS_Z_PREV, OBS_DISAGREEMENT = _OBS["z_prev"], _OBS["disagreement"]
OBS_NEIGHBOUR_S, OBS_NEIGHBOUR_MASK = _OBS["neighbour_s"], _OBS["neighbour_mask"]  # + 0 and + M
# after the neighbour slots (+ 2 M)
OBS_D_HAT, OBS_CUSUM, OBS_ALARM, OBS_P = _OBS["d_hat"], _OBS["S"], _OBS["alarm"], _OBS["P"]
OBS_SINCE_DETECTION, OBS_ESCAPE_TIME, OBS_KNOWN = _OBS["time_since_detection"], _OBS["escape_time"], _OBS["attacker_known"]
OBS_ATTACKER, OBS_R_EFFECT, OBS_TIME, OBS_ZONES = _OBS["attacker"], _OBS["r_effect"], _OBS["time"], _OBS["zones"]


def _source_hash() -> str:
    modules = (actions, normals, observation, stages, task, bezier, consensus, detector, escape, estimator, model, spoofer, team)
    return hashlib.sha1(b"".join(Path(str(m.__file__)).read_bytes() for m in modules)).hexdigest()[:10]


_HASH = _source_hash()


def _compiled(fn):
    """``numba.njit`` with the on-disk cache keyed by this module and the sources compiled into it;
    no GIL, so threads can step disjoint worlds at once."""
    fn.__qualname__ = f"{fn.__qualname__}_{_HASH}"
    return numba.njit(cache=True, nogil=True, error_model="numpy")(fn)


@register_jitable
def _centre(zones, e, j, kk, dt):
    """Where zone ``j`` of world ``e`` is at step ``kk``: ``x^a_k = x^a + v^a k dt``, or on its route
    (:func:`uavspoof_env.core.spoofer.route_point`)."""
    n = int(zones[e, j, Z_N_WAYPOINTS])
    if n == 0:
        return zones[e, j, Z_CENTRE] + zones[e, j, Z_VEL] * (kk * dt), zones[e, j, Z_CENTRE + 1] + zones[e, j, Z_VEL + 1] * (
            kk * dt
        )
    return spoofer.route_point(zones[e, j], Z_CENTRE, Z_WAYPOINTS, n, kk * dt)


@register_jitable
def _in_known_zone(zones, zone_uav, e, i, kk, dt, px, py, radius_col, locate, unplaced):
    """Whether the point ``(px, py)`` is inside a zone UAV ``i`` knows (radius column ``radius_col``);
    with ``locate``, where the UAV's team estimates it (``radius_col`` + the estimate's offset),
    ``unplaced`` for a zone known but not yet placed."""
    for j in range(zones.shape[1]):
        if zone_uav[e, i, j] & KNOWN_BIT:
            if locate:
                if zones[e, j, Z_EST_OK] <= 0:
                    if unplaced:
                        return True
                    continue
                cx, cy = zones[e, j, Z_EST], zones[e, j, Z_EST + 1]
                radius = zones[e, j, Z_EST_R] if radius_col == Z_R_EFFECT else zones[e, j, Z_EST_DENY]
            else:
                cx, cy = zones[e, j, Z_NOW], zones[e, j, Z_NOW + 1]
                radius = zones[e, j, radius_col]
            if spoofer.in_zone(px, py, cx, cy, radius):
                return True
    return False


@_compiled
def _step_worlds(e0, e1, st, a, noise, fields, flags, counters, k, terminated, paths, mission, zones, zone_uav, history,
                 max_steps, params, K_gps, neighbours, gps, team_state, out, truncated):  # fmt: skip
    """One step of the worlds ``[e0, e1)`` (see the module docstring for the arrays). Each UAV's
    state is read from the arrays into local values named after the paper's symbols, passed
    through the stages, and written back.

    One function body, with every array access in it, on purpose: numba reference-counts every
    array passed to a call, even an inlined one (atomic counts on each array, per world and per
    UAV), so the stages take and return scalars. The shared parameters are read once, into locals.

    Noise: with a PCG64 state ``st`` (:mod:`uavspoof_env.sim.normals`) each UAV draws its 8 normals
    in order, the stream of ``standard_normal((E, N, 8))``, and ``st`` is advanced in place; with
    ``st`` empty they are read from ``noise`` (drawn beforehand). Drawing inline saves a pass over
    memory and the buffer (drawing one UAV ahead, to overlap the arithmetic, does not pay).

    Spoofers (docs/decisions.md#spoofer-list): each zone slot in use transmits from its start step;
    a UAV inside several zones gets the bias of the nearest centre (its receiver locks onto the
    strongest signal); an alarm reveals every zone the UAV is inside; GPS is distrusted inside any
    known zone's deny radius, and the zone cost counts a step inside any known zone. ``history (E,
    N, H, 2)`` is a ring of each UAV's true positions (step ``k`` at ``k % H``) for the meaconing
    law, empty (``H = 0``) where no zone replays. ``gps (E, N, 2)`` receives each UAV's GPS position
    reading ``y^G_k`` with ranging on (what it broadcasts), and is empty (``E = 0``) otherwise."""
    N, K, H = fields.shape[1], zones.shape[1], history.shape[2]
    keep_gps = gps.shape[0] > 0
    team_gate = params[TEAM_GATE] > 0  # the alarm is the team monitor's verdict of the last step
    reacq_w, reacq_thr = int(params[REACQ_WINDOW]), params[REACQ_THRESHOLD]
    dt, v_max, u_max, delta, threshold = params[DT], params[V_MAX], params[U_MAX], params[DELTA], params[THRESHOLD]
    q_r, q_v = (params[Q_R], params[Q_R + 1]), (params[Q_V], params[Q_V + 1])
    sigma_G, sigma_I = (params[SIGMA_G], params[SIGMA_G + 1]), (params[SIGMA_I], params[SIGMA_I + 1])
    kappa, zeta = (params[KAPPA], params[KAPPA + 1]), (params[ZETA], params[ZETA + 1])
    sd = (params[NOISE_SCALE], params[NOISE_SCALE + 1], params[NOISE_SCALE + 2], params[NOISE_SCALE + 3],
          params[NOISE_SCALE + 4], params[NOISE_SCALE + 5], params[NOISE_SCALE + 6], params[NOISE_SCALE + 7])  # fmt: skip
    env_coord, deny_known, locate = params[ENV_COORD] > 0, params[DENY_KNOWN] > 0, params[LOCATE] > 0
    k_e, k_s, arrival_r2 = params[K_E], params[K_S], params[ARRIVAL_R2]
    w_track, w_coord, w_effort, w_arrival = params[W_TRACK], params[W_COORD], params[W_EFFORT], params[W_ARRIVAL]
    draw = st.size > 0
    hi, lo, inc_hi, inc_lo = np.uint64(0), np.uint64(0), np.uint64(0), np.uint64(0)
    if draw:
        hi, lo, inc_hi, inc_lo = st[0], st[1], st[2], st[3]
    for e in range(e0, e1):
        k[e] += 1
        kk = k[e]
        row = min(kk - 1, K_gps.shape[0] - 1)  # Est. 1's gain by steps since reset (the last: its fixed point)
        K_k = (K_gps[row, 0], K_gps[row, 1], K_gps[row, 2], K_gps[row, 3])
        rho, w_progress, z_top = mission[e, RHO], mission[e, W_PROGRESS], mission[e, Z_TOP]
        for j in range(K):  # where each zone is at this step, and whether it transmits
            if zones[e, j, Z_N_WAYPOINTS] > 0:  # on a route (a call with an array: only here, numba counts its references)
                zones[e, j, Z_NOW], zones[e, j, Z_NOW + 1] = _centre(zones, e, j, kk, dt)
            else:  # x^a_k = x^a + v^a k dt, inline
                zones[e, j, Z_NOW] = zones[e, j, Z_CENTRE] + zones[e, j, Z_VEL] * (kk * dt)
                zones[e, j, Z_NOW + 1] = zones[e, j, Z_CENTRE + 1] + zones[e, j, Z_VEL + 1] * (kk * dt)
            zones[e, j, Z_ACTIVE] = 1.0 if zones[e, j, Z_ON] > 0 and kk >= zones[e, j, Z_START] else 0.0
        any_arrival = False
        for i in range(N):
            x = (fields[e, i, POS], fields[e, i, POS + 1], fields[e, i, VEL], fields[e, i, VEL + 1])
            x_hat = (fields[e, i, POS_HAT], fields[e, i, POS_HAT + 1], fields[e, i, VEL_HAT], fields[e, i, VEL_HAT + 1])
            alarm_prev, known = flags[e, i, ALARM], flags[e, i, ATTACKER_KNOWN]  # known: any zone
            # actions: the commanded acceleration, and z from the policy or from Eq. (5) on board
            u = (actions.u_from_action(a[e, i, 0], u_max), actions.u_from_action(a[e, i, 1], u_max))
            if env_coord:
                target_prev = (fields[e, i, TARGET], fields[e, i, TARGET + 1])
                dis_prev = fields[e, i, DISAGREEMENT]
                hit = known and _in_known_zone(
                    zones, zone_uav, e, i, kk, dt, target_prev[0], target_prev[1], Z_R_EFFECT, locate, False
                )
                z = stages.coordination_input(target_prev, x_hat, dis_prev, alarm_prev, hit, rho, k_e, k_s)
            else:
                z = actions.z_from_action(a[e, i, 2], z_top)
            # noise: 8 standard normals, w (4), v^G (2), v^I (2)
            if draw:
                n0, hi, lo = normals.standard_normal(hi, lo, inc_hi, inc_lo)
                n1, hi, lo = normals.standard_normal(hi, lo, inc_hi, inc_lo)
                n2, hi, lo = normals.standard_normal(hi, lo, inc_hi, inc_lo)
                n3, hi, lo = normals.standard_normal(hi, lo, inc_hi, inc_lo)
                n4, hi, lo = normals.standard_normal(hi, lo, inc_hi, inc_lo)
                n5, hi, lo = normals.standard_normal(hi, lo, inc_hi, inc_lo)
                n6, hi, lo = normals.standard_normal(hi, lo, inc_hi, inc_lo)
                n7, hi, lo = normals.standard_normal(hi, lo, inc_hi, inc_lo)
                n = (n0, n1, n2, n3, n4, n5, n6, n7)
            else:
                n = (noise[e, i, 0], noise[e, i, 1], noise[e, i, 2], noise[e, i, 3],
                     noise[e, i, 4], noise[e, i, 5], noise[e, i, 6], noise[e, i, 7])  # fmt: skip
            w, v_G, v_I = stages.scaled_noise(n, sd)
            # plant, behind the velocity governor: the estimators get the applied u
            # (docs/decisions.md#clipped-s-and-applied-acceleration)
            x_prev = x
            u, x = stages.plant(x_prev, u, w, dt, v_max, u_max)
            if H > 0:  # the true positions a replayed signal reports
                history[e, i, kk % H, 0], history[e, i, kk % H, 1] = x[0], x[1]
            # coordination state (Eq. (4)), kept in [0, 1]
            s_prev = fields[e, i, COORD_S]
            s = consensus.coordination_step(s_prev, z)
            # spoofers and sensors: the bias of the nearest zone that holds the UAV
            best, best_d2, steps_inside, d = -1, np.inf, 0.0, (0.0, 0.0)
            for j in range(K):
                packed = zone_uav[e, i, j]
                steps_was, steps_j = float(packed >> 1), 0.0
                cx, cy, r_j = zones[e, j, Z_NOW], zones[e, j, Z_NOW + 1], zones[e, j, Z_R_EFFECT]
                if zones[e, j, Z_ACTIVE] > 0 and spoofer.in_zone(x[0], x[1], cx, cy, r_j):  # the zone's law, inside only
                    bias_j, law_j = (zones[e, j, Z_BIAS], zones[e, j, Z_BIAS + 1]), int(zones[e, j, Z_LAW])
                    p_j = (zones[e, j, Z_CAPTURE], zones[e, j, Z_CAPTURE + 1])
                    if law_j == spoofer.LAW_MEACONING:  # the capture law towards the UAV's own position tau ago
                        back = (kk - int(zones[e, j, Z_DELAY])) % H
                        law_j, p_j = spoofer.LAW_CAPTURE, (history[e, i, back, 0], history[e, i, back, 1])
                    _, steps_j, d_j = stages.spoof(x, (cx, cy, r_j), steps_was, bias_j, zones[e, j, Z_RAMP], law_j, p_j)
                    d2 = (x[0] - cx) * (x[0] - cx) + (x[1] - cy) * (x[1] - cy)
                    if d2 < best_d2:
                        best, best_d2, steps_inside, d = j, d2, steps_j, d_j
                if steps_j != steps_was:
                    zone_uav[e, i, j] = (int(steps_j) << 1) | (packed & KNOWN_BIT)
            inside = best >= 0
            P = (fields[e, i, P_RR], fields[e, i, P_RR + 1], fields[e, i, P_RV], fields[e, i, P_RV + 1],
                 fields[e, i, P_VV], fields[e, i, P_VV + 1])  # fmt: skip
            if inside and int(zones[e, best, Z_LAW]) == spoofer.LAW_STEALTHY:  # bounded by the monitor's own statistic
                d = stages.stealthy(x, d, v_G, x_hat, u, P, fields[e, i, CUSUM], q_r, sigma_G, dt, delta,
                                    zones[e, best, Z_STEALTH])  # fmt: skip
            y_G, innov_I = stages.sensors(x, x_prev, d, u, v_G, v_I, dt)
            if keep_gps:  # ranging on: the reading each UAV broadcasts to its neighbours
                gps[e, i, 0], gps[e, i, 1] = y_G
            # monitor: detector, GPS-trust gate, the resilient estimator and Est. 1
            prior, AP, d_hat, S = stages.detect(x_hat, u, y_G, P, fields[e, i, CUSUM], q_r, sigma_G, dt, delta)
            alarm = S > threshold
            if team_gate:
                alarm = team_state[e, i, team_state.shape[2] + TS_VERDICT] == 1.0
            # a zone known but not yet placed by the estimate: no GPS (the UAV cannot tell whether it is out)
            in_deny = (
                deny_known and known and _in_known_zone(zones, zone_uav, e, i, kk, dt, x_hat[0], x_hat[1], Z_R_DENY, locate, True)
            )
            trusted = task.gps_trusted(alarm, known, deny_known, in_deny)
            # with the team gate the estimate's drift cannot hold GPS off: a reading the links have cleared
            # for team_window steps, itself outside every known zone, is fused (docs/decisions.md#gps-re-acquisition)
            if (team_gate and in_deny and not alarm
                    and team_state[e, i, team_state.shape[2] + TS_CLEAR_RUN] >= params[TEAM_WINDOW]
                    and not _in_known_zone(zones, zone_uav, e, i, kk, dt, y_G[0], y_G[1], Z_R_EFFECT, locate, True)):  # fmt: skip
                trusted = True
            x_gps = (fields[e, i, POS_GPS], fields[e, i, POS_GPS + 1], fields[e, i, VEL_GPS], fields[e, i, VEL_GPS + 1])
            reacquired = False
            if reacq_w > 0:  # GPS re-acquisition (docs/decisions.md#gps-re-acquisition): only where the alarm gates GPS
                run = 0
                if alarm and not (deny_known and known):
                    # consistent: the reading agrees with Est. 1's prediction, the GPS-only track under the IMU
                    g_x, _ = estimator.axis_predict(x_gps[0], x_gps[2], u[0], dt)
                    g_y, _ = estimator.axis_predict(x_gps[1], x_gps[3], u[1], dt)
                    t_gps = detector.axis_chi2_statistic(y_G[0] - g_x, y_G[1] - g_y, params[REACQ_VAR], params[REACQ_VAR + 1])
                    in_known = known and (
                        _in_known_zone(zones, zone_uav, e, i, kk, dt, x_hat[0], x_hat[1], Z_R_DENY, locate, True)
                        or _in_known_zone(zones, zone_uav, e, i, kk, dt, y_G[0], y_G[1], Z_R_DENY, locate, True)
                    )
                    run, reacquired = team.reacquire(max(counters[e, i, REACQUIRE_RUN], 0), t_gps > reacq_thr, in_known, reacq_w)
                    if reacquired:  # GPS back: the estimate restarts from Est. 1's (below), the alarm down
                        alarm, trusted, run = False, True, 0
                counters[e, i, REACQUIRE_RUN] = run
            if team_gate:  # the estimate without this reading, should the team monitor reject it after the step
                x_d, P_d = stages.estimate(prior, AP, P, d_hat, innov_I, False, kappa, q_r, q_v, sigma_G, sigma_I)
                cd = team_state.shape[2] + TS_DENIED
                team_state[e, i, cd], team_state[e, i, cd + 1], team_state[e, i, cd + 2], team_state[e, i, cd + 3] = x_d
                for q in range(6):
                    team_state[e, i, cd + 4 + q] = P_d[q]
                team_state[e, i, team_state.shape[2] + TS_FUSED] = 1.0 if trusted else 0.0
            x_hat, P = stages.estimate(prior, AP, P, d_hat, innov_I, trusted, kappa, q_r, q_v, sigma_G, sigma_I)
            x_gps = stages.estimate_gps(x_gps, u, y_G, innov_I, K_k, kappa, dt)
            if reacquired:  # the filter re-initialised from the GPS-only track, which fused every reading; the CUSUM restarts
                x_hat, S = x_gps, 0.0
                P = (params[REACQ_P], params[REACQ_P + 1], params[REACQ_P + 2], params[REACQ_P + 3], params[REACQ_P + 4],
                     params[REACQ_P + 5])  # fmt: skip
            # an alarm reveals the zones the UAV is inside (docs/decisions.md#attacker-knowledge)
            known_before, inside_known, revealed = known, False, False
            if alarm or known:  # (no alarm and nothing known: nothing to reveal or to count)
                known = False
                for j in range(K):
                    packed = zone_uav[e, i, j]
                    in_j, was_j = packed > 1, (packed & KNOWN_BIT) > 0
                    known_j = task.attacker_known(was_j, alarm, in_j)
                    if known_j and not was_j:  # (once known, it stays known: write only the change)
                        zone_uav[e, i, j] = packed | KNOWN_BIT
                    known, revealed = known or known_j, revealed or (known_j and not was_j)
                    inside_known = inside_known or (in_j and known_j)
            # virtual target g_i(s_i)
            coef_x = (paths[e, i, COEF_X], paths[e, i, COEF_X + 1], paths[e, i, COEF_X + 2], paths[e, i, COEF_X + 3])
            coef_y = (paths[e, i, COEF_Y], paths[e, i, COEF_Y + 1], paths[e, i, COEF_Y + 2], paths[e, i, COEF_Y + 3])
            g = stages.target(coef_x, coef_y, s)
            # write the UAV back
            fields[e, i, POS], fields[e, i, POS + 1], fields[e, i, VEL], fields[e, i, VEL + 1] = x
            fields[e, i, POS_HAT], fields[e, i, POS_HAT + 1], fields[e, i, VEL_HAT], fields[e, i, VEL_HAT + 1] = x_hat
            fields[e, i, POS_GPS], fields[e, i, POS_GPS + 1], fields[e, i, VEL_GPS], fields[e, i, VEL_GPS + 1] = x_gps
            fields[e, i, ACCEL], fields[e, i, ACCEL + 1] = u
            fields[e, i, BIAS], fields[e, i, BIAS + 1] = d
            fields[e, i, TARGET], fields[e, i, TARGET + 1] = g
            fields[e, i, BIAS_HAT], fields[e, i, BIAS_HAT + 1] = d_hat
            fields[e, i, P_RR], fields[e, i, P_RR + 1], fields[e, i, P_RV], fields[e, i, P_RV + 1] = P[0], P[1], P[2], P[3]
            fields[e, i, P_VV], fields[e, i, P_VV + 1] = P[4], P[5]
            fields[e, i, COORD_S], fields[e, i, COORD_Z], fields[e, i, CUSUM], fields[e, i, STEPS_INSIDE] = s, z, S, steps_inside
            flags[e, i, ALARM], flags[e, i, GPS_TRUSTED], flags[e, i, IN_ZONE] = alarm, trusted, inside
            flags[e, i, ATTACKER_KNOWN] = known
            # detection: k^a and the escape time from P_{k^a} (Definition 1; docs/decisions.md#escape-time);
            # a further zone revealed under an alarm that stayed up is a detection too (its own deadline)
            if (alarm and not alarm_prev) or (revealed and known_before):
                counters[e, i, DETECTION_STEP] = kk
                counters[e, i, ESCAPE_STEPS] = escape.axis_escape_time(
                    fields[e, i, P_RR : P_RR + 2], fields[e, i, P_RV : P_RV + 2], fields[e, i, P_VV : P_VV + 2],
                    params[ZETA : ZETA + 4], params[ESC_THRESHOLD], params[ESC_FULL] > 0, dt, params[Q_R : Q_R + 2],
                    params[Q_C : Q_C + 2], int(params[ESC_MAX]),
                )  # fmt: skip
            # the task: arrival, costs, tracking error and the reward but for its terms that need every new s
            if not flags[e, i, ARRIVED] and task.arrived(s, x, (paths[e, i, GOAL], paths[e, i, GOAL + 1]), arrival_r2):
                flags[e, i, ARRIVED] = True
                counters[e, i, ARRIVAL_STEP] = kk
                any_arrival = True
            track_err = task.tracking_error(g, x)
            k_a, k_esc = counters[e, i, DETECTION_STEP], counters[e, i, ESCAPE_STEPS]
            cost_zone, cost_estimation = task.costs(x, x_hat, zeta, inside_known, known, kk, k_a, k_esc)
            out[COST_ZONE, e, i], out[COST_ESTIMATION, e, i] = cost_zone, cost_estimation
            out[COST, e, i] = cost_zone + cost_estimation
            out[TRACKING_ERROR, e, i] = track_err
            out[REWARD, e, i] = task.reward_own(s - s_prev, rho, w_progress, w_track, track_err)
        # disagreement and the rest of the reward: they need every UAV's new s
        for i in range(N):
            neighbour_sum, degree = 0.0, 0
            for m in range(neighbours.shape[1]):  # neighbour list, padded with -1
                j = neighbours[i, m]
                if j < 0:
                    break
                neighbour_sum += fields[e, j, COORD_S]
                degree += 1
            dis = consensus.neighbour_disagreement(fields[e, i, COORD_S], neighbour_sum, degree)
            fields[e, i, DISAGREEMENT] = dis
            u = (fields[e, i, ACCEL], fields[e, i, ACCEL + 1])
            out[REWARD, e, i] = task.reward(out[REWARD, e, i], dis, u, w_coord, w_effort)
        # episode flags, and the arrival bonus at the step the last UAV arrived
        all_arrived = True
        if any_arrival:
            for i in range(N):
                all_arrived = all_arrived and flags[e, i, ARRIVED]
        finished, terminated[e], truncated[e] = task.episode_end(any_arrival, all_arrived, terminated[e], kk, max_steps[e])
        if finished and w_arrival > 0:
            for i in range(N):
                out[REWARD, e, i] += w_arrival
    if draw:
        st[0], st[1] = hi, lo


@_compiled
def write_observations(e0, e1, fields, flags, counters, k, paths, zones, zone_uav, params, neighbours, obs):
    """Observations of worlds ``[e0, e1)`` into ``obs (E, N, obs_dim)`` float32, in the layout of
    :data:`uavspoof_env.sim.observation.FIELDS` with ``M = neighbours.shape[1]`` neighbour slots (the
    ``OBS_*`` offsets, plus ``2 M`` after the slots) and ``K = zones.shape[1]`` zone slots."""
    N, M, K = fields.shape[1], neighbours.shape[1], zones.shape[1]
    tail = 2 * M  # shift of the fields after the neighbour slots
    dt, locate = params[DT], params[LOCATE] > 0
    for e in range(e0, e1):
        t = k[e] * dt
        for i in range(N):
            s = fields[e, i, COORD_S]
            obs[e, i, OBS_X_HAT], obs[e, i, OBS_X_HAT + 1] = fields[e, i, POS_HAT], fields[e, i, POS_HAT + 1]
            obs[e, i, OBS_X_HAT + 2], obs[e, i, OBS_X_HAT + 3] = fields[e, i, VEL_HAT], fields[e, i, VEL_HAT + 1]
            obs[e, i, OBS_X_HAT_GPS], obs[e, i, OBS_X_HAT_GPS + 1] = fields[e, i, POS_GPS], fields[e, i, POS_GPS + 1]
            obs[e, i, OBS_X_HAT_GPS + 2], obs[e, i, OBS_X_HAT_GPS + 3] = fields[e, i, VEL_GPS], fields[e, i, VEL_GPS + 1]
            obs[e, i, OBS_TARGET], obs[e, i, OBS_TARGET + 1] = fields[e, i, TARGET], fields[e, i, TARGET + 1]
            coef_x = (paths[e, i, COEF_X], paths[e, i, COEF_X + 1], paths[e, i, COEF_X + 2], paths[e, i, COEF_X + 3])
            coef_y = (paths[e, i, COEF_Y], paths[e, i, COEF_Y + 1], paths[e, i, COEF_Y + 2], paths[e, i, COEF_Y + 3])
            g_dot = observation.target_velocity(coef_x, coef_y, s, fields[e, i, COORD_Z], dt)
            obs[e, i, OBS_TARGET_VELOCITY], obs[e, i, OBS_TARGET_VELOCITY + 1] = g_dot
            obs[e, i, OBS_GOAL], obs[e, i, OBS_GOAL + 1] = paths[e, i, GOAL], paths[e, i, GOAL + 1]
            obs[e, i, OBS_S], obs[e, i, OBS_Z_PREV] = s, fields[e, i, COORD_Z]
            obs[e, i, OBS_DISAGREEMENT] = fields[e, i, DISAGREEMENT]
            for m in range(M):  # neighbour slot m: the m-th neighbour in index order, or padding
                j = neighbours[i, m]
                obs[e, i, OBS_NEIGHBOUR_S + m] = fields[e, j, COORD_S] if j >= 0 else 0.0
                obs[e, i, OBS_NEIGHBOUR_MASK + M + m] = 1.0 if j >= 0 else 0.0
            obs[e, i, OBS_D_HAT + tail], obs[e, i, OBS_D_HAT + 1 + tail] = fields[e, i, BIAS_HAT], fields[e, i, BIAS_HAT + 1]
            obs[e, i, OBS_CUSUM + tail], obs[e, i, OBS_ALARM + tail] = fields[e, i, CUSUM], 1.0 if flags[e, i, ALARM] else 0.0
            # upper triangle of the 4x4 P in the order [r^x, r^y, v^x, v^y]; the axes never couple
            p = OBS_P + tail
            obs[e, i, p], obs[e, i, p + 1], obs[e, i, p + 2], obs[e, i, p + 3] = fields[e, i, P_RR], 0.0, fields[e, i, P_RV], 0.0
            obs[e, i, p + 4], obs[e, i, p + 5], obs[e, i, p + 6] = fields[e, i, P_RR + 1], 0.0, fields[e, i, P_RV + 1]
            obs[e, i, p + 7], obs[e, i, p + 8], obs[e, i, p + 9] = fields[e, i, P_VV], 0.0, fields[e, i, P_VV + 1]
            k_a, k_esc = counters[e, i, DETECTION_STEP], counters[e, i, ESCAPE_STEPS]
            since, escape_time = observation.detection_times(k[e], k_a, k_esc, dt)
            obs[e, i, OBS_SINCE_DETECTION + tail], obs[e, i, OBS_ESCAPE_TIME + tail] = since, escape_time
            # zone slot 0 in the attacker fields, the others in `zones`: where each zone is now, once known
            for j in range(K):
                if j == 0 and not flags[e, i, ATTACKER_KNOWN]:  # no zone known (the usual case): zeros
                    obs[e, i, OBS_KNOWN + tail], obs[e, i, OBS_ATTACKER + tail] = 0.0, 0.0
                    obs[e, i, OBS_ATTACKER + 1 + tail], obs[e, i, OBS_R_EFFECT + tail] = 0.0, 0.0
                    for m in range(4 * (K - 1)):
                        obs[e, i, OBS_ZONES + tail + m] = 0.0
                    break
                seen, x_a, y_a, r_effect = (zone_uav[e, i, j] & KNOWN_BIT) > 0, 0.0, 0.0, 0.0
                if seen and locate:  # where the team estimates it, once it can, the radius widened
                    x_a, y_a, r_effect = zones[e, j, Z_EST], zones[e, j, Z_EST + 1], zones[e, j, Z_EST_R]
                    seen = zones[e, j, Z_EST_OK] > 0
                elif seen:  # x^a_k, set by the step (or the reset)
                    x_a, y_a, r_effect = zones[e, j, Z_NOW], zones[e, j, Z_NOW + 1], zones[e, j, Z_R_EFFECT]
                known, x_a, y_a, r_effect = observation.attacker_seen(seen, x_a, y_a, r_effect)
                if j == 0:
                    obs[e, i, OBS_KNOWN + tail], obs[e, i, OBS_ATTACKER + tail] = known, x_a
                    obs[e, i, OBS_ATTACKER + 1 + tail], obs[e, i, OBS_R_EFFECT + tail] = y_a, r_effect
                else:
                    z0 = OBS_ZONES + tail + 4 * (j - 1)
                    obs[e, i, z0], obs[e, i, z0 + 1], obs[e, i, z0 + 2], obs[e, i, z0 + 3] = known, x_a, y_a, r_effect
            obs[e, i, OBS_TIME + tail] = t


@_compiled
def step_worlds(e0, e1, st, a, noise, fields, flags, counters, k, terminated, paths, mission, zones, zone_uav, history,
                max_steps, params, K_gps, neighbours, gps, reverse, range_st, team_state, team_h, team_res, team_U, team_links,
                out, truncated, obs):  # fmt: skip
    """The world step for worlds ``[e0, e1)``, then their observations, a chunk of worlds at a time
    (so the observations are written while the chunk's state is still in cache). The noise: drawn
    inline from the PCG64 state ``st`` (advanced in place), or read from ``noise`` (``st`` empty).
    With ranging on, the ranging fields too, from the states ``range_st`` (none: not written here)."""
    chunk = max(1, CHUNK_UAVS // fields.shape[1])
    for c0 in range(e0, e1, chunk):
        c1 = min(c0 + chunk, e1)
        _step_worlds(c0, c1, st, a, noise, fields, flags, counters, k, terminated, paths, mission, zones, zone_uav, history,
                     max_steps, params, K_gps, neighbours, gps, team_state, out, truncated)  # fmt: skip
        if range_st.shape[0] > 0:  # first: the team monitor may take a rejected reading back out of the estimate
            write_ranging(c0, c1, range_st, fields, gps, neighbours, reverse, params, obs, k, team_state, team_h, team_res,
                          team_U, team_links, flags)  # fmt: skip
        write_observations(c0, c1, fields, flags, counters, k, paths, zones, zone_uav, params, neighbours, obs)


@_compiled
def write_ranging(e0, e1, range_st, fields, gps, neighbours, reverse, params, obs, k, team_state, team_h, team_res, team_U,
                  team_links, flags):  # fmt: skip
    """Inter-UAV ranging of worlds ``[e0, e1)`` into ``obs``: each UAV's GPS reading (``gps``, what it
    broadcasts), and for each neighbour slot ``m`` the range of the pair's two-way exchange, ``|r_i -
    r_j| + range_noise n`` (one exchange per pair: both ends get the same range, ``reverse[i, m]``
    being ``i``'s slot at ``j``), the neighbour's broadcast and 1 in the mask; a link longer than
    ``range_max`` or lost (``u < range_drop``, for both ends) gives zeros (offsets and settings in
    ``params``). The numbers ``n ~ N(0, 1)`` and ``u ~ U[0, 1)`` (drawn only when ``range_drop >
    0``) come from the PCG64 states ``range_st``: one row for all worlds, or one per world (``(E,
    4)``), advanced in place, pair by pair in world order and by the lower index's slot order.

    With the team monitor (``team_state (E, N, 1 + 2 M)`` not empty: each UAV's CUSUM, each link's
    CUSUM and the step of its last alarm; ``team_h`` the UAV threshold by live-link count; the
    step's residuals, unit vectors and live links in ``team_res``, ``team_U``, ``team_links``), each
    world's links then go through :mod:`uavspoof_env.core.team`: the UAV's statistic ``T_i`` over
    its live links and its CUSUM, each link's test on ``z^2 = e^2 / var``, and the verdict of
    :func:`~uavspoof_env.core.team.isolate` on the links inconsistent within the window; written
    at ``O_TEAM`` (the CUSUM, its alarm, the verdict). Nothing is judged at a world's step 0: the
    broadcast there is the initial estimate, not a GPS reading."""
    N, M = fields.shape[1], neighbours.shape[1]
    monitor = team_state.shape[0] > 0

    noise_sd, range_max, drop = params[RANGE_NOISE], params[RANGE_MAX], params[RANGE_DROP]
    o_gps, o_range, o_ngps, o_mask = (
        int(params[O_GPS]),
        int(params[O_RANGE]),
        int(params[O_NEIGHBOUR_GPS]),
        int(params[O_RANGE_MASK]),
    )
    per_world = range_st.shape[0] > 1
    r = 0
    hi, lo, inc_hi, inc_lo = range_st[0, 0], range_st[0, 1], range_st[0, 2], range_st[0, 3]
    for e in range(e0, e1):
        if per_world:
            r = e
            hi, lo, inc_hi, inc_lo = range_st[r, 0], range_st[r, 1], range_st[r, 2], range_st[r, 3]
        for i in range(N):
            obs[e, i, o_gps], obs[e, i, o_gps + 1] = gps[e, i, 0], gps[e, i, 1]
            for m in range(M):
                j = neighbours[i, m]
                if j >= 0 and j < i:  # the pair's exchange was written from j's side
                    continue
                live, measured = False, 0.0
                if j >= 0:  # one exchange per pair: both ends get its range
                    n, hi, lo = normals.standard_normal(hi, lo, inc_hi, inc_lo)
                    u = 1.0
                    if drop > 0.0:
                        u, hi, lo = normals.next_double(hi, lo, inc_hi, inc_lo)
                    dx, dy = fields[e, i, POS] - fields[e, j, POS], fields[e, i, POS + 1] - fields[e, j, POS + 1]
                    distance = np.sqrt(dx * dx + dy * dy)
                    live = distance <= range_max and u >= drop
                    measured = distance + noise_sd * n
                # both ends of the exchange (padding: this end only); inline, since a call would
                # reference-count every array it is passed, per link
                for end in range(2 if j >= 0 else 1):
                    a, s, b = (i, m, j) if end == 0 else (j, reverse[i, m], i)
                    if live:
                        obs[e, a, o_range + s], obs[e, a, o_mask + s] = measured, 1.0
                        obs[e, a, o_ngps + 2 * s], obs[e, a, o_ngps + 2 * s + 1] = gps[e, b, 0], gps[e, b, 1]
                    else:
                        obs[e, a, o_range + s], obs[e, a, o_mask + s] = 0.0, 0.0
                        obs[e, a, o_ngps + 2 * s], obs[e, a, o_ngps + 2 * s + 1] = 0.0, 0.0
                    if monitor:
                        team_links[e, a, s] = live
                        if live:
                            team_res[e, a, s] = team.link_residual(gps[e, a], gps[e, b], measured)
                            team_U[e, a, s] = team.unit_vector(gps[e, a], gps[e, b])
        if per_world:
            range_st[r, 0], range_st[r, 1] = hi, lo
        if monitor:
            _team_monitor(e, k[e], neighbours, team_res[e], team_U[e], team_links[e], params, team_state, team_h, obs, fields,
                          flags)  # fmt: skip
    if not per_world:
        range_st[0, 0], range_st[0, 1] = hi, lo


@register_jitable
def _team_monitor(e, k, neighbours, res, U, links, params, team_state, team_h, obs, fields, flags):
    """The team monitor on world ``e``'s links of this step: residuals ``res (N, M)``, unit vectors
    ``U (N, M, 2)`` and which links are live (:func:`write_ranging`). With the team gate, a UAV
    newly found spoofed or ambiguous has this step's reading taken back out of its estimate (the
    estimate and P the step kept without it), so that no rejected reading stays fused."""
    N, M = neighbours.shape
    sigma_G = np.zeros((2, 2))
    sigma_G[0, 0], sigma_G[1, 1] = params[SIGMA_G], params[SIGMA_G + 1]
    sigma_Gj = np.empty((M, 2, 2))
    for m in range(M):
        sigma_Gj[m] = sigma_G
    live_nn, inconsistent_nn = np.zeros((N, N), np.bool_), np.zeros((N, N), np.bool_)
    sigma_r, a = params[RANGE_NOISE], params[TEAM_ALLOWANCE]
    h_link, window, o = params[TEAM_H_LINK], params[TEAM_WINDOW], int(params[O_TEAM])
    if k == 0:  # no GPS reading yet: nothing judged, the tests start afresh
        for i in range(N):
            team_state[e, i, 0] = 0.0
            for m in range(M):
                team_state[e, i, 1 + m], team_state[e, i, 1 + M + m] = 0.0, -1e18
            obs[e, i, o], obs[e, i, o + 1], obs[e, i, o + 2] = 0.0, 0.0, 0.0
            team_state[e, i, team_state.shape[2] + TS_VERDICT] = 0.0
            team_state[e, i, team_state.shape[2] + TS_CLEAR_RUN] = 0.0
        return
    for i in range(N):
        T, df = team.team_statistic(res[i], U[i], sigma_G, sigma_Gj, sigma_r, links[i])
        S, alarm = team_state[e, i, 0], False
        if df > 0:
            S, alarm = team.cusum_step(S, T, df, a, team_h[df])
        team_state[e, i, 0] = S
        obs[e, i, o], obs[e, i, o + 1] = S, 1.0 if alarm else 0.0
        for m in range(M):
            j = neighbours[i, m]
            if not links[i, m]:
                continue
            z2 = res[i, m] * res[i, m] / team.link_variance(U[i, m], sigma_G, sigma_G, sigma_r)
            S_link, link_alarm = team.cusum_step(team_state[e, i, 1 + m], z2, 1, a, h_link)
            team_state[e, i, 1 + m] = S_link
            if link_alarm:
                team_state[e, i, 1 + M + m] = k
            live_nn[i, j] = live_nn[j, i] = True
            if k - team_state[e, i, 1 + M + m] <= window:
                inconsistent_nn[i, j] = inconsistent_nn[j, i] = True
    codes = team.isolate(live_nn, inconsistent_nn, int(params[TEAM_MAX_SPOOFED]))
    W = team_state.shape[2]
    for i in range(N):
        obs[e, i, o + 2] = codes[i]
        # the gate: a UAV in any explanation, spoofed or ambiguous (docs/decisions.md#gps-re-acquisition)
        spoofed = codes[i] != team.CLEAR
        if params[TEAM_GATE] > 0 and spoofed and team_state[e, i, W + TS_VERDICT] != 1.0 and team_state[e, i, W + TS_FUSED] > 0:
            c = W + TS_DENIED
            fields[e, i, POS_HAT], fields[e, i, POS_HAT + 1] = team_state[e, i, c], team_state[e, i, c + 1]
            fields[e, i, VEL_HAT], fields[e, i, VEL_HAT + 1] = team_state[e, i, c + 2], team_state[e, i, c + 3]
            fields[e, i, P_RR], fields[e, i, P_RR + 1] = team_state[e, i, c + 4], team_state[e, i, c + 5]
            fields[e, i, P_RV], fields[e, i, P_RV + 1] = team_state[e, i, c + 6], team_state[e, i, c + 7]
            fields[e, i, P_VV], fields[e, i, P_VV + 1] = team_state[e, i, c + 8], team_state[e, i, c + 9]
            flags[e, i, GPS_TRUSTED] = False
        team_state[e, i, W + TS_VERDICT] = 1.0 if spoofed else 0.0
        team_state[e, i, W + TS_CLEAR_RUN] = 0.0 if spoofed else team_state[e, i, W + TS_CLEAR_RUN] + 1.0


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
