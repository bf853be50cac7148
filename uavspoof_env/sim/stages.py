r"""One UAV's step, stage by stage: the paper's per-axis closed forms (:mod:`uavspoof_env.core`)
on both axes, as the compiled step (:mod:`uavspoof_env.sim.kernel`) runs them.

Stages, in the order of the step: :func:`coordination_input` (Eq. (5) on board), :func:`plant`
(velocity governor and Eq. (1a)), :func:`spoof` (the spoofer's bias), :func:`sensors`
(Eqs. (1b, 1c)), the on-board monitor :func:`detect` (Eqs. (9)-(11)), :func:`estimate` (the
resilient estimator: the gain law below Eq. (7), Eqs. (6, 7)) and :func:`estimate_gps` (the paper's
Est. 1), and :func:`target` (the virtual target ``g_i(s_i)``). The task's stages (GPS trust,
reward, costs, arrival) are in :mod:`uavspoof_env.sim.task`.

Every stage takes and returns scalars or tuples of scalars, never arrays: numba
reference-counts every array passed to a call, even an inlined one, so the kernel reads a UAV's
state from its arrays once, passes the values through the stages and writes them back once.
Called from Python they are plain functions (``register_jitable``), which the tests check
against the matrix forms.

Tuples:

- a state ``x = (r^x, r^y, v^x, v^y)`` (true, estimated, or the prior ``A x_hat + B u``);
- a 2-vector ``(x, y)``: an acceleration ``u``, a measurement, a bias, a per-axis parameter;
- a covariance ``P = (a^x, a^y, b^x, b^y, c^x, c^y)``, the per-axis entries of ``P_k``
  (:mod:`uavspoof_env.core.estimator`), and ``AP = (alpha^x, alpha^y, beta^x, beta^y)``, those
  of ``A P_{k-1} A'``;
- a zone ``(x^a_x, x^a_y, radius)``.
"""

from __future__ import annotations

import numpy as np
from numba.extending import register_jitable

from uavspoof_env.core import bezier, consensus, detector, estimator, model, spoofer


@register_jitable
def coordination_input(target, r_hat, disagreement, alarm, target_in_known_zone, rho, k_e, k_s):
    """``z_{i,k}`` of Eq. (5) on what the UAV has on board: the tracking error of its estimate
    ``||g_i(s_i) - r_hat||``, the disagreement of the last step and the indicator ``1_attacked``
    (:func:`uavspoof_env.core.consensus.attacked_indicator`: the alarm, or a zone the UAV knows
    holds its target, ``target_in_known_zone``)."""
    err = np.sqrt((target[0] - r_hat[0]) ** 2 + (target[1] - r_hat[1]) ** 2)
    attacked = alarm or target_in_known_zone  # attacked_indicator over the zones: the kernel tests each known zone
    return consensus.coordination_input(err, disagreement, attacked, rho, k_e, k_s)


@register_jitable
def scaled_noise(n, sd):
    """The step's noise from 8 standard normals ``n`` and their standard deviations ``sd``:
    ``w = (n_0 sd_0, ..., n_3 sd_3)`` on ``(r^x, r^y, v^x, v^y)``, ``v^G = (n_4 sd_4, n_5 sd_5)``,
    ``v^I = (n_6 sd_6, n_7 sd_7)``."""
    w = (n[0] * sd[0], n[1] * sd[1], n[2] * sd[2], n[3] * sd[3])
    return w, (n[4] * sd[4], n[5] * sd[5]), (n[6] * sd[6], n[7] * sd[7])


@register_jitable
def plant(x, u, w, dt, v_max, u_max):
    """The acceleration applied and the next state: ``u`` through the velocity governor
    (:func:`uavspoof_env.core.model.velocity_governor`: ``||u|| <= u_max``, ``||v + dt u|| <=
    v_max``), then ``x_{k+1} = A x_k + B u_k + w_k`` (Eq. (1a); ``B`` has no ``dt^2/2`` position
    term, as printed). Returns ``(u, x_next)``."""
    r_x, r_y, v_x, v_y = x
    u_x, u_y = model.velocity_governor(v_x, v_y, u[0], u[1], dt, v_max, u_max)
    r_x, v_x = model.axis_plant_step(r_x, v_x, u_x, w[0], w[2], dt)
    r_y, v_y = model.axis_plant_step(r_y, v_y, u_y, w[1], w[3], dt)
    return (u_x, u_y), (r_x, r_y, v_x, v_y)


@register_jitable
def spoof(x, zone, steps_inside, full_bias, ramp_steps, law=0, capture=(0.0, 0.0)):
    """The spoofer's bias on the GPS of a UAV at ``x`` inside ``zone``, 0 outside: ``d_k = d
    min(1, t_in / T_ramp)`` (``law`` 0, the offset: the paper's constant bias with ``ramp_steps =
    0``; ``t_in`` in steps, counting this one) or the capture law towards the point ``capture``
    (``law`` 1, :func:`uavspoof_env.core.spoofer.capture_bias`; the codes of ``BIAS_LAWS``); the stealthy law (2) starts from
    the offset and is bounded by :func:`stealthy` once the monitor's prior is known. Returns
    ``(inside, steps_inside, d_k)``."""
    inside = spoofer.in_zone(x[0], x[1], zone[0], zone[1], zone[2])
    if inside:
        steps_inside = steps_inside + 1.0
        frac = spoofer.bias_fraction(steps_inside, ramp_steps)
        if law == spoofer.LAW_CAPTURE:
            return inside, steps_inside, spoofer.capture_bias(x[0], x[1], capture[0], capture[1], frac)
        return inside, steps_inside, (full_bias[0] * frac, full_bias[1] * frac)
    return inside, 0.0, (0.0, 0.0)


@register_jitable
def stealthy(x, d, v_G, x_hat, u, P, S_prev, q_r, sigma_G, dt, delta, level):
    """The stealthy law's bias: the reading the offset ``d`` would give, ``t = r_k + d + v^G``,
    moved towards the monitor's prior ``r^-`` until the detector's statistic keeps ``S_k <=
    level`` (``(1 - eps) h``; :func:`uavspoof_env.core.spoofer.stealthy_reading`), with the prior
    and ``P^d`` computed as :func:`detect` computes them. Returns ``d_k`` such that the GPS reading
    ``r_k + d_k + v^G`` is that reading."""
    alpha_x, _ = estimator.axis_prior(P[0], P[2], P[4], dt)
    alpha_y, _ = estimator.axis_prior(P[1], P[3], P[5], dt)
    r_prior_x, _ = estimator.axis_predict(x_hat[0], x_hat[2], u[0], dt)
    r_prior_y, _ = estimator.axis_predict(x_hat[1], x_hat[3], u[1], dt)
    P_d_x = detector.axis_attack_covariance(alpha_x, q_r[0], sigma_G[0])
    P_d_y = detector.axis_attack_covariance(alpha_y, q_r[1], sigma_G[1])
    t_x, t_y = x[0] + d[0] + v_G[0], x[1] + d[1] + v_G[1]
    y_x, y_y = spoofer.stealthy_reading(r_prior_x, r_prior_y, t_x, t_y, P_d_x, P_d_y, level - delta * S_prev)
    return y_x - x[0] - v_G[0], y_y - x[1] - v_G[1]


@register_jitable
def sensors(x, x_prev, d, u, v_G, v_I, dt):
    """GPS ``y^G = C^G x_k + d_k + v^G`` (Eq. (1b)) and the IMU innovation ``y^I - C^I (A x_hat +
    B u - x_hat) = y^I - dt u`` with ``y^I = C^I (x_k - x_{k-1}) + v^I`` (Eq. (1c)); ``u`` the
    applied acceleration. Returns ``(y_G, innov_I)``."""
    y_G = (model.axis_gps_measurement(x[0], d[0], v_G[0]), model.axis_gps_measurement(x[1], d[1], v_G[1]))
    innov_I_x = model.axis_imu_measurement(x[2], x_prev[2], v_I[0]) - dt * u[0]
    innov_I_y = model.axis_imu_measurement(x[3], x_prev[3], v_I[1]) - dt * u[1]
    return y_G, (innov_I_x, innov_I_y)


@register_jitable
def detect(x_hat, u, y_G, P, S_prev, q_r, sigma_G, dt, delta):
    """The chi-square CUSUM detector on the estimate ``x_hat_{k-1}`` that has not fused spoofed
    GPS (docs/decisions.md#detector-innovation): the prior ``A x_hat + B u``, the attack estimate
    ``d_hat = y^G - r^-`` (Eq. (9)), ``P^d = [A P A']_rr + q_r + sigma_G`` per axis, and ``S_k =
    delta S_{k-1} + d_hat' (P^d)^-1 d_hat`` (Eqs. (10, 11)). Returns ``(prior, AP, d_hat, S_k)``;
    the alarm is ``S_k`` above the threshold of Eq. (12)."""
    a_x, a_y, b_x, b_y, c_x, c_y = P
    alpha_x, beta_x = estimator.axis_prior(a_x, b_x, c_x, dt)
    alpha_y, beta_y = estimator.axis_prior(a_y, b_y, c_y, dt)
    r_prior_x, v_prior_x = estimator.axis_predict(x_hat[0], x_hat[2], u[0], dt)
    r_prior_y, v_prior_y = estimator.axis_predict(x_hat[1], x_hat[3], u[1], dt)
    d_hat_x = detector.axis_attack_estimate(y_G[0], r_prior_x)
    d_hat_y = detector.axis_attack_estimate(y_G[1], r_prior_y)
    P_d_x = detector.axis_attack_covariance(alpha_x, q_r[0], sigma_G[0])
    P_d_y = detector.axis_attack_covariance(alpha_y, q_r[1], sigma_G[1])
    S = detector.cusum_update(S_prev, detector.axis_chi2_statistic(d_hat_x, d_hat_y, P_d_x, P_d_y), delta)
    return (r_prior_x, r_prior_y, v_prior_x, v_prior_y), (alpha_x, alpha_y, beta_x, beta_y), (d_hat_x, d_hat_y), S


@register_jitable
def estimate(prior, AP, P, d_hat, innov_I, gps_trusted, kappa, q_r, q_v, sigma_G, sigma_I):
    """The resilient estimator's update from :func:`detect`'s prior: the gain ``K_k`` (the law below
    Eq. (7); ``K^G = 0`` unless ``gps_trusted``, :func:`uavspoof_env.sim.task.gps_trusted`), the
    estimate ``x_hat_k`` (Eq. (6)) and its covariance ``P_k`` (Eq. (7), Joseph form). ``P`` is
    ``P_{k-1}`` (its ``c`` entries enter Eq. (7)). Returns ``(x_hat, P)``.

    The gain is computed in a branch on ``gps_trusted`` (``gamma`` 1 or 0 as a constant), not
    with ``gamma`` as a value: the branch is predictable, so the gain's divisions need not wait
    for the detector's result (as a value, the compiler turns it into a select they depend on)."""
    alpha_x, alpha_y, beta_x, beta_y = AP
    if gps_trusted:
        k_r_x, k_v_x = estimator.axis_gain(alpha_x, beta_x, 1.0, q_r[0], sigma_G[0])
        k_r_y, k_v_y = estimator.axis_gain(alpha_y, beta_y, 1.0, q_r[1], sigma_G[1])
    else:
        k_r_x, k_v_x = estimator.axis_gain(alpha_x, beta_x, 0.0, q_r[0], sigma_G[0])
        k_r_y, k_v_y = estimator.axis_gain(alpha_y, beta_y, 0.0, q_r[1], sigma_G[1])
    rh_x, vh_x = estimator.axis_update_estimate(prior[0], prior[2], d_hat[0], innov_I[0], k_r_x, k_v_x, kappa[0])
    rh_y, vh_y = estimator.axis_update_estimate(prior[1], prior[3], d_hat[1], innov_I[1], k_r_y, k_v_y, kappa[1])
    a_x, b_x, c_x = estimator.axis_update_covariance(
        alpha_x, beta_x, P[4], k_r_x, k_v_x, kappa[0], q_r[0], q_v[0], sigma_G[0], sigma_I[0]
    )
    a_y, b_y, c_y = estimator.axis_update_covariance(
        alpha_y, beta_y, P[5], k_r_y, k_v_y, kappa[1], q_r[1], q_v[1], sigma_G[1], sigma_I[1]
    )
    return (rh_x, rh_y, vh_x, vh_y), (a_x, a_y, b_x, b_y, c_x, c_y)


@register_jitable
def estimate_gps(x_gps, u, y_G, innov_I, K_gps, kappa, dt):
    """The paper's Est. 1, which always fuses GPS: Eq. (6) with the gain ``K_gps = (k_r^x, k_r^y,
    k_v^x, k_v^y)`` of its data-independent covariance (the world's shared table). Returns ``x_gps``."""
    r_prior_x, v_prior_x = estimator.axis_predict(x_gps[0], x_gps[2], u[0], dt)
    r_prior_y, v_prior_y = estimator.axis_predict(x_gps[1], x_gps[3], u[1], dt)
    r_x, v_x = estimator.axis_update_estimate(r_prior_x, v_prior_x, y_G[0] - r_prior_x, innov_I[0], K_gps[0], K_gps[2], kappa[0])
    r_y, v_y = estimator.axis_update_estimate(r_prior_y, v_prior_y, y_G[1] - r_prior_y, innov_I[1], K_gps[1], K_gps[3], kappa[1])
    return r_x, r_y, v_x, v_y


@register_jitable
def target(coef_x, coef_y, s):
    """The virtual target ``g_i(s)``, from the power-basis coefficients ``(c_0, .., c_3)`` of the
    path per axis (:func:`uavspoof_env.core.bezier.power_basis`)."""
    return bezier.horner(coef_x, s), bezier.horner(coef_y, s)
