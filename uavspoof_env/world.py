"""One batched simulation of ``num_envs`` missions of ``num_agents`` UAVs.

The PettingZoo env is this world with one env in it, the vector envs are the same world with
many: the physics, sensors, spoofer and on-board monitor exist only here, as a pipeline of
:mod:`uavspoof_env.core` calls (:meth:`World.step`).

The on-board monitor (estimator, detector, escape time) is part of the environment: a policy sees
its outputs in the observation, never the true state (which is in the infos, for evaluation).

Layout: component-first. Vectors (positions, velocities, inputs, targets, biases) are ``(2, E, N)``
arrays, so every operation runs over contiguous planes of ``E * N`` numbers; scalars per UAV are
``(E, N)``. The estimate covariance is kept as its per-axis entries ``(a, b, c)`` (see
:mod:`uavspoof_env.core.estimator`), each ``(n_ax, E, N)`` with ``n_ax = 1`` when the noise is the
same on both axes (the paper's case) and 2 otherwise. The familiar ``(E, N, 4)`` states and
``(E, N, 4, 4)`` covariance are assembled on request (:attr:`World.x`, :attr:`World.P`, ...).
A step is about two hundred elementwise numpy calls whatever ``E``.
"""

from __future__ import annotations

import numpy as np

from uavspoof_env.config import ScenarioConfig
from uavspoof_env.core import bezier, consensus, detector, escape, estimator, model, spoofer
from uavspoof_env.core.estimator import axis_gain, axis_predict, axis_prior, axis_update_covariance, axis_update_estimate

VECTORS = ("r", "v", "r_hat", "v_hat", "r_gps", "v_gps", "u", "g", "d", "d_hat")  # (2, E, N)


class World:
    """Batched state and dynamics. Shared settings come from ``config``; per-env mission data
    (paths, spoofer, ``rho``, step limit) can differ between envs (:meth:`set_mission`)."""

    def __init__(self, config: ScenarioConfig, num_envs: int = 1):
        if not (isinstance(num_envs, int) and num_envs >= 1):
            raise ValueError(f"num_envs: must be a positive int, got {num_envs!r}")
        self.config = c = config
        self.E, self.N = E, N = num_envs, c.num_agents
        self.dt = c.dt
        self.Sigma_w, self.Sigma_y, self.P0 = c.array("Sigma_w"), c.Sigma_y, c.array("P0")
        # per-axis parameters, shaped (n_ax, 1, 1): (x, y), or one value when both axes agree
        q, p0 = np.diag(self.Sigma_w), np.diag(self.P0)
        per_axis = np.stack([q[:2], q[2:], np.diag(c.array("Sigma_G")), np.diag(c.array("Sigma_I")), p0[:2], p0[2:]])
        if np.all(per_axis[:, 0] == per_axis[:, 1]):
            per_axis = per_axis[:, :1]
        self.n_ax = per_axis.shape[1]
        self.q_r, self.q_v, self.sigma_G, self.sigma_I, self.a0, self.c0 = per_axis[:, :, None, None]
        self.kappa = estimator.axis_imu_gain(self.q_v, self.sigma_I)
        self.noise_scale = np.sqrt(np.concatenate([q, np.diag(self.Sigma_y)]))[:, None, None]  # w (4), v^G, v^I
        self.P0_scale = np.sqrt(p0)[:, None, None]
        self.threshold = detector.cusum_threshold(c.alpha, c.delta, df=2)
        self.zeta = np.asarray(c.zeta)
        self.zeta_r = self.zeta[:2, None, None]
        self.adjacency = c.adjacency
        self.degree = self.adjacency.sum(axis=-1)
        self.others = np.array([[j for j in range(N) if j != i] for i in range(N)], dtype=int).reshape(N, N - 1)
        self.neighbour_mask = self.adjacency[np.arange(N)[:, None], self.others]
        self.K_gps = self._gps_gain_table()
        self.q_c = (1.0 - self.kappa) ** 2 * self.q_v + self.kappa**2 * self.sigma_I  # GPS-denied growth of c
        self.rng = np.random.default_rng()
        # mission data: per env, and broadcast per UAV for the step
        self.ctrl = np.empty((E, N, 4, 2))
        self.coef = np.empty((4, 2, E, N))  # power-basis coefficients of the paths, component-first
        self.goal = np.empty((2, E, N))
        self.attacker = np.empty((E, 2))
        self.r_effect = np.empty(E)
        self.bias = np.empty((E, 2))
        self.ramp_steps = np.empty(E)
        self.rho = np.empty(E)
        self.max_steps = np.empty(E, dtype=np.int64)
        self._x_a = np.empty((2, E, N))
        self._bias = np.empty((2, E, N))
        self._r_effect, self._r_deny, self._ramp, self._rho = (np.empty((E, N)) for _ in range(4))
        self._allocate()
        self.set_mission(c)

    def _gps_gain_table(self, max_len: int = 5000) -> np.ndarray:
        """Gains ``(k_r, k_v)`` of the always-GPS filter (the paper's Est. 1) from ``P0``, shape
        ``(L, 2, n_ax)``: its covariance does not depend on the data, so every UAV shares this table,
        indexed by steps since reset (the last entry is the fixed point)."""
        a, b, c = self.a0, np.zeros_like(self.a0), self.c0
        gains = []
        for _ in range(max_len):
            alpha, beta = axis_prior(a, b, c, self.dt)
            k_r, k_v = axis_gain(alpha, beta, 1.0, self.q_r, self.sigma_G)
            gains.append((k_r[:, 0, 0], k_v[:, 0, 0]))
            nxt = axis_update_covariance(alpha, beta, c, k_r, k_v, self.kappa, self.q_r, self.q_v, self.sigma_G, self.sigma_I)
            if all(np.array_equal(x, y) for x, y in zip(nxt, (a, b, c))):
                break
            a, b, c = nxt
        return np.array(gains)

    # mission data --------------------------------------------------------------------------------
    def set_mission(self, config: ScenarioConfig, env_ids=slice(None)) -> None:
        """Load the paths, spoofer, ``rho`` and step limit of ``config`` into the envs ``env_ids``."""
        if config.num_agents != self.N:
            raise ValueError(f"num_agents: world has {self.N} agents, mission has {config.num_agents}")
        ids = env_ids
        ctrl = np.asarray(config.control_points)
        self.ctrl[ids] = ctrl
        self.coef[:, :, ids] = bezier.power_basis(ctrl).transpose(1, 2, 0)[:, :, None]
        self.goal[:, ids] = ctrl[:, 3].T[:, None]
        self.attacker[ids] = config.attacker
        self.r_effect[ids] = config.r_effect
        self.bias[ids] = config.bias
        self.ramp_steps[ids] = config.bias_ramp_time / config.dt
        self.rho[ids] = config.rho
        self.max_steps[ids] = config.max_steps
        self._x_a[:, ids] = np.asarray(config.attacker)[:, None, None]
        self._bias[:, ids] = np.asarray(config.bias)[:, None, None]
        self._r_effect[ids] = config.r_effect
        self._r_deny[ids] = config.r_effect + self.config.known_zone_margin
        self._ramp[ids] = config.bias_ramp_time / config.dt
        self._rho[ids] = config.rho
        self._w_progress = self.config.reward.progress / self._rho
        self.g[:, ids] = bezier.horner(self.coef[:, :, ids], self.s[ids])  # keep the virtual target on the new paths

    def _allocate(self) -> None:
        E, N, n = self.E, self.N, self.n_ax
        self.k = np.zeros(E, dtype=np.int64)
        self._k_synced = True
        for name in VECTORS:
            setattr(self, name, np.zeros((2, E, N)))
        self.Pa, self.Pb, self.Pc = np.zeros((n, E, N)), np.zeros((n, E, N)), np.zeros((n, E, N))
        self.s = np.zeros((E, N))
        self.z = np.zeros((E, N))
        self.S = np.zeros((E, N))
        self.alarm = np.zeros((E, N), dtype=bool)
        self.gps_trusted = np.ones((E, N), dtype=bool)
        self.in_zone = np.zeros((E, N), dtype=bool)
        self.steps_inside = np.zeros((E, N))
        self.k_a = np.full((E, N), -1, dtype=np.int64)
        self.k_esc = np.full((E, N), -1, dtype=np.int64)
        self.attacker_known = np.zeros((E, N), dtype=bool)
        self.arrived = np.zeros((E, N), dtype=bool)
        self.arrival_step = np.full((E, N), -1, dtype=np.int64)
        self.disagreement = np.zeros((E, N))
        self.terminated = np.zeros(E, dtype=bool)  # all UAVs of the env arrived

    # (E, N, ...) views for evaluation, rendering and tests ---------------------------------------------
    @staticmethod
    def _agent_major(*vectors: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(np.concatenate(vectors).transpose(1, 2, 0))

    @property
    def x(self) -> np.ndarray:
        """True state ``[r^x, r^y, v^x, v^y]``, ``(E, N, 4)``."""
        return self._agent_major(self.r, self.v)

    @property
    def x_hat(self) -> np.ndarray:
        """On-board estimate, ``(E, N, 4)``."""
        return self._agent_major(self.r_hat, self.v_hat)

    @property
    def x_hat_gps(self) -> np.ndarray:
        """Estimate of the always-GPS filter (Est. 1), ``(E, N, 4)``."""
        return self._agent_major(self.r_gps, self.v_gps)

    @property
    def P(self) -> np.ndarray:
        """``P_k`` as ``(E, N, 4, 4)`` in the state order ``[r^x, r^y, v^x, v^y]``."""
        return self._P_matrix(self.Pa, self.Pb, self.Pc)

    @staticmethod
    def _P_matrix(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
        """4x4 covariances ``(..., 4, 4)`` from per-axis entries shaped ``(n_ax, ...)`` (index -1
        is the y axis, or the entry both axes share)."""
        P = np.zeros(a.shape[1:] + (4, 4))
        for ax in (0, 1):  # position ax, velocity ax + 2; no coupling between the axes
            P[..., ax, ax] = a[-ax]
            P[..., ax + 2, ax + 2] = c[-ax]
            P[..., ax, ax + 2] = P[..., ax + 2, ax] = b[-ax]
        return P

    # reset / step --------------------------------------------------------------------------------
    def seed(self, seed: int | None) -> None:
        self.rng = np.random.default_rng(seed)

    def reset(self, env_ids=slice(None)) -> None:
        """Put the envs ``env_ids`` at the start of their mission: UAVs at rest on ``P^(0)``,
        estimate drawn from ``N(x_0, P0)``, detector cleared, coordination states at 0."""
        ids = np.arange(self.E)[env_ids]
        self._k_synced = len(ids) == self.E  # every env at the same step: one Est. 1 gain
        start = self.ctrl[ids, :, 0].transpose(2, 0, 1)  # (2, n, N)
        e = self.rng.standard_normal((len(ids), self.N, 4)).transpose(2, 0, 1) * self.P0_scale
        self.k[ids] = 0
        self.r[:, ids] = start
        self.r_hat[:, ids] = self.r_gps[:, ids] = start + e[:2]
        self.v_hat[:, ids] = self.v_gps[:, ids] = e[2:]
        self.g[:, ids] = start  # g_i(0)
        for name in ("v", "u", "d", "d_hat"):
            getattr(self, name)[:, ids] = 0.0
        self.Pa[:, ids], self.Pb[:, ids], self.Pc[:, ids] = self.a0, 0.0, self.c0
        for arr, value in (
            (self.s, 0.0),
            (self.z, 0.0),
            (self.S, 0.0),
            (self.alarm, False),
            (self.gps_trusted, True),
            (self.in_zone, False),
            (self.steps_inside, 0.0),
            (self.k_a, -1),
            (self.k_esc, -1),
            (self.attacker_known, False),
            (self.arrived, False),
            (self.arrival_step, -1),
            (self.disagreement, 0.0),
            (self.terminated, False),
        ):
            arr[ids] = value

    def step(self, u_cmd: np.ndarray, z: np.ndarray) -> dict[str, np.ndarray]:
        """Advance every env one step with accelerations ``u_cmd`` (E, N, 2) and coordination
        inputs ``z`` (E, N). Returns the step's reward terms, costs and episode flags."""
        c, dt = self.config, self.dt
        self.k += 1
        # one draw per step, (E, N, 8) as [w (4), v^G (2), v^I (2)] per UAV, scaled into (8, E, N)
        noise = np.multiply(self.rng.standard_normal((self.E, self.N, 8)).transpose(2, 0, 1), self.noise_scale, order="C")
        # plant (eq1 sys a per axis; B has no dt^2/2 position term, as printed) and coordination state
        u = model.velocity_governor(self.v, np.asarray(u_cmd).transpose(2, 0, 1), dt, c.v_max, c.u_max, axis=0)
        v_prev = self.v
        self.r, self.v = model.axis_plant_step(self.r, v_prev, u, noise[0:2], noise[2:4], dt)
        s_prev = self.s
        self.s = consensus.coordination_step(self.s, z)
        self.g = bezier.horner(self.coef, self.s)
        self.z = z
        # spoofer and sensors (eq1 sys b, c)
        self.in_zone = spoofer.in_zone(self.r, self._x_a, self._r_effect, axis=0)
        if self.in_zone.any() or self.steps_inside.any():
            self.steps_inside = np.where(self.in_zone, self.steps_inside + 1.0, 0.0)
            self.d = spoofer.injected_bias(self.in_zone, self.steps_inside, self._bias, self._ramp, axis=0)
        else:  # nobody inside: no bias to compute
            self.d = np.zeros_like(self.r)
        y_G = model.axis_gps_measurement(self.r, self.d, noise[4:6])
        innov_I = model.axis_imu_measurement(self.v, v_prev, noise[6:8]) - dt * u  # y^I - C^I (A x_hat + B u - x_hat)
        # on-board monitor: detector on the estimate that has not fused spoofed GPS, then estimator
        alpha, beta = axis_prior(self.Pa, self.Pb, self.Pc, dt)
        r_prior, v_prior = axis_predict(self.r_hat, self.v_hat, u, dt)
        self.d_hat = detector.axis_attack_estimate(y_G, r_prior)
        P_d = detector.axis_attack_covariance(alpha, self.q_r, self.sigma_G)
        self.S = detector.cusum_update(self.S, detector.chi2_statistic_diagonal(self.d_hat, P_d, axis=0), c.delta)
        alarm = self.S > self.threshold
        onset = alarm & ~self.alarm
        self.alarm = alarm
        self.gps_trusted = self._gps_trusted()
        k_r, k_v = axis_gain(alpha, beta, self.gps_trusted.astype(float), self.q_r, self.sigma_G)
        self.r_hat, self.v_hat = axis_update_estimate(r_prior, v_prior, self.d_hat, innov_I, k_r, k_v, self.kappa)
        self.Pa, self.Pb, self.Pc = axis_update_covariance(
            alpha, beta, self.Pc, k_r, k_v, self.kappa, self.q_r, self.q_v, self.sigma_G, self.sigma_I
        )
        self._step_gps_filter(u, y_G, innov_I)
        self.u = u
        if onset.any():
            self._detect(onset)
        self.attacker_known |= alarm & self.in_zone  # SPEC decision 8
        return self._outcome(self.s - s_prev)

    def _step_gps_filter(self, u: np.ndarray, y_G: np.ndarray, innov_I: np.ndarray) -> None:
        """Est. 1 (always fuses GPS): the same update with the shared gain table."""
        L = len(self.K_gps)
        k_min = int(self.k[0]) if self._k_synced else int(self.k.min())
        if self._k_synced or k_min >= L:  # one gain for all (after the table: the fixed point)
            k_r, k_v = self.K_gps[min(k_min, L) - 1][:, :, None, None]  # (n_ax, 1, 1) each
        else:
            K = self.K_gps[np.minimum(self.k - 1, L - 1)]  # (E, 2, n_ax)
            k_r, k_v = K.transpose(1, 2, 0)[..., None]
        r_prior, v_prior = axis_predict(self.r_gps, self.v_gps, u, self.dt)
        self.r_gps, self.v_gps = axis_update_estimate(r_prior, v_prior, y_G - r_prior, innov_I, k_r, k_v, self.kappa)

    def _gps_trusted(self) -> np.ndarray:
        """Whether GPS is fused this step (``K^G != 0``). The paper's rule: unless the alarm is up.

        With ``deny_gps_in_known_zone``, once a UAV knows the zone (SPEC decision 8) the decision is
        geometric: GPS is fused exactly when the estimate is beyond ``r_effect + known_zone_margin``
        of the attacker. Inside, the CUSUM loses power as ``P`` grows, so the alarm can clear before
        the UAV is out and the spoofed GPS would be absorbed; outside, the spoofer's bounded reach
        makes the GPS genuine, while a drifted IMU-only estimate can keep the alarm up forever.
        """
        trusted = ~self.alarm
        if self.config.deny_gps_in_known_zone and self.attacker_known.any():
            outside = ~spoofer.in_zone(self.r_hat, self._x_a, self._r_deny, axis=0)
            trusted = np.where(self.attacker_known, outside, trusted)
        return trusted

    def _detect(self, onset: np.ndarray) -> None:
        """Record ``k^a`` and the escape time ``k^esc`` computed from ``P_{k^a}`` (Definition 1)."""
        c = self.config
        self.k_a = np.where(onset, self.k[:, None], self.k_a)
        flat = np.flatnonzero(onset)
        a, b, c0 = (np.take(p.reshape(self.n_ax, -1), flat, axis=1) for p in (self.Pa, self.Pb, self.Pc))
        k_esc = escape.axis_escape_time(a, b, c0, self.zeta, c.alpha, self.dt, self.q_r[..., 0], self.q_c[..., 0], c.escape_test)
        self.k_esc.reshape(-1)[flat] = k_esc

    def _outcome(self, progress: np.ndarray) -> dict[str, np.ndarray]:
        c, wgt = self.config, self.config.reward
        r, k = self.r, self.k[:, None]
        track_err = model.norm(self.g - r, axis=0)
        self.disagreement = dis = consensus.disagreement(self.s, self.adjacency, self.degree)
        at_goal = self.s >= 1.0
        finished = None  # envs whose last UAV arrives now
        if at_goal.any():
            newly = at_goal & (model.norm2(r - self.goal, axis=0) <= c.arrival_radius**2) & ~self.arrived
            if newly.any():
                self.arrival_step = np.where(newly, k, self.arrival_step)
                self.arrived = self.arrived | newly
                self.terminated = self.arrived.all(axis=1)
                finished = self.terminated & newly.any(axis=1)
        terminated = self.terminated.copy()  # reset() clears the state in place
        truncated = (self.k >= self.max_steps) & ~terminated
        err = np.abs(r - self.r_hat) > self.zeta_r
        cost_estimation = (err[0] | err[1]).astype(float)
        if self.attacker_known.any():
            cost_zone = (self.in_zone & self.attacker_known & (self.k_a >= 0) & (k > self.k_a + self.k_esc)).astype(float)
        else:
            cost_zone = np.zeros_like(cost_estimation)
        reward = (
            self._w_progress * np.minimum(progress, self._rho)  # actual progress, capped at rho
            - wgt.track * track_err
            - wgt.coord * np.abs(dis)
            - (wgt.effort / c.u_max**2) * model.norm2(self.u, axis=0)
        )
        if finished is not None and wgt.arrival and finished.any():
            reward = reward + wgt.arrival * finished[:, None]
        return {
            "reward": reward,
            "cost_zone": cost_zone,
            "cost_estimation": cost_estimation,
            "cost": cost_zone + cost_estimation,
            "tracking_error": track_err,
            "terminated": terminated,
            "truncated": truncated,
        }

    # what the UAV has on board -------------------------------------------------------------------
    def target(self) -> tuple[np.ndarray, np.ndarray]:
        """Virtual target ``g_i(s_i)`` and its velocity ``g_i'(s_i) z_{i,k-1} / dt`` (SPEC decision 2),
        component-first ``(2, E, N)``."""
        return self.g, bezier.horner_derivative(self.coef, self.s) * (self.z / self.dt)

    def observations(self) -> np.ndarray:
        """Observation of every agent, ``(E, N, obs_dim)`` float32, layout :data:`observation.FIELDS`."""
        from uavspoof_env.observation import build

        return build(self)
