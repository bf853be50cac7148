"""One batched simulation of ``num_envs`` missions of ``num_agents`` UAVs.

Every array is shaped ``(num_envs, num_agents, ...)``. The PettingZoo env is this world with one
env in it, the vector env is the same world with many: the physics, sensors, spoofer and on-board
monitor exist only here, as a pipeline of :mod:`uavspoof_env.core` calls (:meth:`World.step`).

The on-board monitor (estimator, detector, escape time) is part of the environment: a policy sees
its outputs in the observation, never the true state (which is in the infos, for evaluation).
"""

from __future__ import annotations

import numpy as np

from uavspoof_env.config import ScenarioConfig
from uavspoof_env.core import bezier, consensus, detector, escape, estimator, model, spoofer


class World:
    """Batched state and dynamics. Shared settings come from ``config``; per-env mission data
    (paths, spoofer, ``rho``, step limit) can differ between envs (:meth:`set_mission`)."""

    def __init__(self, config: ScenarioConfig, num_envs: int = 1):
        if not (isinstance(num_envs, int) and num_envs >= 1):
            raise ValueError(f"num_envs: must be a positive int, got {num_envs!r}")
        self.config = c = config
        self.E, self.N = num_envs, c.num_agents
        m = model.system_matrices(c.dt)
        self.A, self.B, self.C_G, self.C_I, self.C, self.D = (m[k] for k in ("A", "B", "C_G", "C_I", "C", "D"))
        self.Sigma_w = c.array("Sigma_w")
        self.Sigma_G = c.array("Sigma_G")
        self.Sigma_I = c.array("Sigma_I")
        self.Sigma_y = c.Sigma_y
        self.P0 = c.array("P0")
        # noise factors: w = L_w e, (v^G, v^I) = L_y e; Sigma_w may be singular, so eigen-factor it
        ew, Vw = np.linalg.eigh(self.Sigma_w)
        self.L_w = Vw * np.sqrt(np.clip(ew, 0, None))
        self.L_y = np.linalg.cholesky(self.Sigma_y)
        self.L_P0 = np.linalg.cholesky(self.P0)
        self.threshold = detector.cusum_threshold(c.alpha, c.delta, df=2)
        self.zeta = np.asarray(c.zeta)
        self.adjacency = c.adjacency
        self.others = np.array([[j for j in range(self.N) if j != i] for i in range(self.N)], dtype=int).reshape(
            self.N, self.N - 1
        )
        self.neighbour_mask = self.adjacency[np.arange(self.N)[:, None], self.others]
        self.K_gps = self._gps_gain_table()
        self.escape_table = escape.EscapeTimeTable(
            self.zeta, c.alpha, self.A, self.C, self.D, self.Sigma_w, self.Sigma_y, test=c.escape_test
        )
        self.rng = np.random.default_rng()
        E, N = self.E, self.N
        self.ctrl = np.empty((E, N, 4, 2))
        self.attacker = np.empty((E, 2))
        self.r_effect = np.empty(E)
        self.bias = np.empty((E, 2))
        self.ramp_steps = np.empty(E)
        self.rho = np.empty(E)
        self.max_steps = np.empty(E, dtype=np.int64)
        self.set_mission(c)
        self._allocate()

    def _gps_gain_table(self, max_len: int = 5000) -> np.ndarray:
        """Gains ``K_k`` of the always-GPS filter (the paper's Est. 1) from ``P0``: its covariance
        does not depend on the data, so every UAV shares this table, indexed by steps since reset."""
        P, gains = self.P0, []
        for _ in range(max_len):
            K = estimator.gain(P, np.array(True), self.A, self.C, self.D, self.Sigma_w, self.Sigma_y)
            gains.append(K)
            P_next = estimator.update_covariance(P, K, self.A, self.C, self.D, self.Sigma_w, self.Sigma_y)
            if np.array_equal(P_next, P):
                break
            P = P_next
        return np.array(gains)

    # mission data --------------------------------------------------------------------------------
    def set_mission(self, config: ScenarioConfig, env_ids=slice(None)) -> None:
        """Load the paths, spoofer, ``rho`` and step limit of ``config`` into the envs ``env_ids``."""
        if config.num_agents != self.N:
            raise ValueError(f"num_agents: world has {self.N} agents, mission has {config.num_agents}")
        self.ctrl[env_ids] = config.control_points
        self.goal = bezier.point(self.ctrl, 1.0)
        self.attacker[env_ids] = config.attacker
        self.r_effect[env_ids] = config.r_effect
        self.bias[env_ids] = config.bias
        self.ramp_steps[env_ids] = config.bias_ramp_time / config.dt
        self.rho[env_ids] = config.rho
        self.max_steps[env_ids] = config.max_steps
        if hasattr(self, "s"):  # keep the cached virtual target on the new paths
            self.g = bezier.point(self.ctrl, self.s)

    def _allocate(self) -> None:
        E, N = self.E, self.N
        self.k = np.zeros(E, dtype=np.int64)
        self.x = np.zeros((E, N, 4))
        self.x_hat = np.zeros((E, N, 4))
        self.x_hat_gps = np.zeros((E, N, 4))
        self.P = np.broadcast_to(self.P0, (E, N, 4, 4)).copy()
        self.u = np.zeros((E, N, 2))
        self.s = np.zeros((E, N))
        self.g = np.zeros((E, N, 2))  # virtual target g_i(s_i), kept in step with s
        self.z = np.zeros((E, N))
        self.S = np.zeros((E, N))
        self.d = np.zeros((E, N, 2))
        self.d_hat = np.zeros((E, N, 2))
        self.alarm = np.zeros((E, N), dtype=bool)
        self.gps_trusted = np.ones((E, N), dtype=bool)
        self.in_zone = np.zeros((E, N), dtype=bool)
        self.steps_inside = np.zeros((E, N))
        self.k_a = np.full((E, N), -1, dtype=np.int64)
        self.k_esc = np.full((E, N), -1, dtype=np.int64)
        self.attacker_known = np.zeros((E, N), dtype=bool)
        self.arrived = np.zeros((E, N), dtype=bool)
        self.arrival_step = np.full((E, N), -1, dtype=np.int64)

    # reset / step --------------------------------------------------------------------------------
    def seed(self, seed: int | None) -> None:
        self.rng = np.random.default_rng(seed)

    def reset(self, env_ids=slice(None)) -> None:
        """Put the envs ``env_ids`` at the start of their mission: UAVs at rest on ``P^(0)``,
        estimate drawn from ``N(x_0, P0)``, detector cleared, coordination states at 0."""
        ids = np.arange(self.E)[env_ids]
        n = len(ids)
        x0 = np.zeros((n, self.N, 4))
        x0[..., :2] = self.ctrl[ids, :, 0]
        self.k[ids] = 0
        self.x[ids] = x0
        self.x_hat[ids] = x0 + self.rng.standard_normal((n, self.N, 4)) @ self.L_P0.T
        self.x_hat_gps[ids] = self.x_hat[ids]
        self.P[ids] = self.P0
        for arr, value in (
            (self.u, 0.0),
            (self.s, 0.0),
            (self.z, 0.0),
            (self.S, 0.0),
            (self.d, 0.0),
            (self.d_hat, 0.0),
            (self.alarm, False),
            (self.gps_trusted, True),
            (self.in_zone, False),
            (self.steps_inside, 0.0),
            (self.k_a, -1),
            (self.k_esc, -1),
            (self.attacker_known, False),
            (self.arrived, False),
            (self.arrival_step, -1),
        ):
            arr[ids] = value
        self.g[ids] = self.ctrl[ids, :, 0]  # g_i(0)

    def step(self, u_cmd: np.ndarray, z: np.ndarray) -> dict[str, np.ndarray]:
        """Advance every env one step with accelerations ``u_cmd`` (E, N, 2) and coordination
        inputs ``z`` (E, N). Returns the step's reward terms, costs and episode flags."""
        c = self.config
        A, B = self.A, self.B
        self.k += 1
        noise = self.rng.standard_normal((self.E, self.N, 8))
        w, v = noise[..., :4] @ self.L_w.T, noise[..., 4:] @ self.L_y.T
        # plant and coordination state
        u = model.velocity_governor(self.x[..., 2:], u_cmd, c.dt, c.v_max, c.u_max)
        x_prev = self.x
        self.x = model.plant_step(x_prev, u, w, A, B)
        s_prev = self.s
        self.s = consensus.coordination_step(self.s, z)
        self.g = bezier.point(self.ctrl, self.s)
        self.z = z
        # spoofer and sensors
        self.in_zone = spoofer.in_zone(self.x[..., :2], self.attacker[:, None], self.r_effect[:, None])
        self.steps_inside = np.where(self.in_zone, self.steps_inside + 1.0, 0.0)
        self.d = spoofer.injected_bias(self.in_zone, self.steps_inside, self.bias[:, None], self.ramp_steps[:, None])
        y_G = model.gps_measurement(self.x, self.d, v[..., :2], self.C_G)
        y_I = model.imu_measurement(self.x, x_prev, v[..., 2:], self.C_I)
        # on-board monitor: detector on the estimate that has not fused spoofed GPS, then estimator
        x_prior = estimator.predict(self.x_hat, u, A, B)
        self.d_hat = detector.attack_estimate(y_G, x_prior, self.C_G)
        P_d = detector.attack_covariance(self.P, A, self.C_G, self.Sigma_w, self.Sigma_G)
        self.S = detector.cusum_update(self.S, detector.chi2_statistic(self.d_hat, P_d), c.delta)
        onset = (self.S > self.threshold) & ~self.alarm
        self.alarm = self.S > self.threshold
        self.gps_trusted = self._gps_trusted()
        K = estimator.gain(self.P, self.gps_trusted, A, self.C, self.D, self.Sigma_w, self.Sigma_y)
        self.x_hat = estimator.update_estimate(self.x_hat, u, y_G, y_I, K, A, B, self.C_G, self.C_I)
        self.P = estimator.update_covariance(self.P, K, A, self.C, self.D, self.Sigma_w, self.Sigma_y)
        K_G = self.K_gps[np.minimum(self.k - 1, len(self.K_gps) - 1)][:, None]
        self.x_hat_gps = estimator.update_estimate(self.x_hat_gps, u, y_G, y_I, K_G, A, B, self.C_G, self.C_I)
        self.u = u
        if onset.any():
            self._detect(onset)
        self.attacker_known |= self.alarm & self.in_zone  # SPEC decision 8
        return self._outcome(self.s - s_prev)

    def _gps_trusted(self) -> np.ndarray:
        """Whether GPS is fused this step (``K^G != 0``). The paper's rule: unless the alarm is up.

        With ``deny_gps_in_known_zone``, once a UAV knows the zone (SPEC decision 8) the decision is
        geometric: GPS is fused exactly when the estimate is beyond ``r_effect + known_zone_margin``
        of the attacker. Inside, the CUSUM loses power as ``P`` grows, so the alarm can clear before
        the UAV is out and the spoofed GPS would be absorbed; outside, the spoofer's bounded reach
        makes the GPS genuine, while a drifted IMU-only estimate can keep the alarm up forever.
        """
        trusted = ~self.alarm
        c = self.config
        if c.deny_gps_in_known_zone and self.attacker_known.any():
            r = self.r_effect[:, None] + c.known_zone_margin
            outside = ~spoofer.in_zone(self.x_hat[..., :2], self.attacker[:, None], r)
            trusted = np.where(self.attacker_known, outside, trusted)
        return trusted

    def _detect(self, onset: np.ndarray) -> None:
        """Record ``k^a`` and the escape time ``k^esc`` computed from ``P_{k^a}`` (Definition 1)."""
        self.k_a[onset] = np.broadcast_to(self.k[:, None], onset.shape)[onset]
        self.k_esc[onset] = self.escape_table(self.P[onset])

    def _outcome(self, progress: np.ndarray) -> dict[str, np.ndarray]:
        c, wgt = self.config, self.config.reward
        r = self.x[..., :2]
        track_err = np.linalg.norm(self.g - r, axis=-1)
        dis = consensus.disagreement(self.s, self.adjacency)
        at_goal = (self.s >= 1.0) & (np.linalg.norm(r - self.goal, axis=-1) <= c.arrival_radius)
        newly = at_goal & ~self.arrived
        self.arrival_step[newly] = np.broadcast_to(self.k[:, None], newly.shape)[newly]
        self.arrived |= at_goal
        terminated = self.arrived.all(axis=1)
        truncated = (self.k >= self.max_steps) & ~terminated
        e = np.abs(self.x[..., :2] - self.x_hat[..., :2])
        cost_estimation = np.any(e > self.zeta[:2], axis=-1)
        deadline = self.k_a + self.k_esc
        cost_zone = self.in_zone & self.attacker_known & (self.k_a >= 0) & (self.k[:, None] > deadline)
        u_norm2 = np.einsum("...i,...i->...", self.u, self.u) / c.u_max**2
        finished = terminated[:, None] & newly.any(axis=1, keepdims=True)
        reward = (
            -wgt.track * track_err
            - wgt.coord * np.abs(dis)
            + wgt.progress * np.minimum(progress, self.rho[:, None]) / self.rho[:, None]  # actual progress, capped at rho
            - wgt.effort * u_norm2
            + wgt.arrival * finished
        )
        return {
            "reward": reward,
            "cost_zone": cost_zone.astype(float),
            "cost_estimation": cost_estimation.astype(float),
            "cost": cost_zone.astype(float) + cost_estimation,
            "tracking_error": track_err,
            "terminated": terminated,
            "truncated": truncated,
        }

    # what the UAV has on board -------------------------------------------------------------------
    def target(self) -> tuple[np.ndarray, np.ndarray]:
        """Virtual target ``g_i(s_i)`` and its velocity ``g_i'(s_i) z_{i,k-1} / dt`` (SPEC decision 2)."""
        return self.g, bezier.derivative(self.ctrl, self.s) * (self.z / self.config.dt)[..., None]

    def observations(self) -> np.ndarray:
        """Observation of every agent, ``(E, N, obs_dim)`` float32, layout :data:`observation.FIELDS`."""
        from uavspoof_env.observation import build

        return build(self)
