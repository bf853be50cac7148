"""Scripted policies built on the paper's two levels.

- ``pd_only``: coordination law + PD on the estimate that always fuses GPS (trusts GPS; no
  detection in the loop).
- ``pd_detect``: coordination law with the attack term + PD on the resilient estimate (GPS
  dropped on alarm), no ESC.
- ``bilevel`` (:mod:`uavspoof_env.baselines.bilevel`): adds the escape controller and zone avoidance.
"""

from __future__ import annotations

import numpy as np

from uavspoof_env.baselines.pd import K_D, K_P, pd_law
from uavspoof_env.core import consensus
from uavspoof_env.policy import Policy
from uavspoof_env.sim.actions import u_to_action, z_to_action


class CoordinatedPD(Policy):
    """Coordination level (Eq. (5)) + robust PD, on the estimate named ``estimate``."""

    name = "pd_detect"
    estimate = "x_hat"
    use_attack_term = True
    stateless = True  # each row from its own observation: one call can fly many worlds
    batched = True

    def __init__(self, env, k_p: float = K_P, k_d: float = K_D):
        super().__init__(env)
        self.k_p, self.k_d = k_p, k_d
        self.set_missions([env.config])

    def set_missions(self, missions: list) -> None:
        """Fly one world per mission; Eq. (5)'s ``rho``, ``k_e``, ``k_s`` and the action scale
        ``z_top`` are kept per row (per UAV of each world), the rest is the worlds' common config.
        With one mission they stay numbers, so any stack of its worlds' rows flies on them."""
        self.missions = list(missions)
        self.config = self.missions[0]
        self.rows = len(self.missions) * len(self.agents)
        self.rho, self.k_e, self.k_s, self.z_top = (self.per_row(name) for name in ("rho", "k_e", "k_s", "z_top"))

    # the two levels ---------------------------------------------------------------------------------
    def coordination(self, obs: np.ndarray, x_hat: np.ndarray) -> np.ndarray:
        """``z_i`` from the paper's law on the UAV's own estimate and its neighbours' ``s``."""
        g = self.field(obs, "target")
        err = np.linalg.norm(g - x_hat[:, :2], axis=-1)
        attacked = self.attacked(obs, g) if self.use_attack_term else np.zeros(len(obs), dtype=bool)
        return consensus.coordination_input(err, self.field(obs, "disagreement")[:, 0], attacked, self.rho, self.k_e, self.k_s)

    def attacked(self, obs: np.ndarray, g: np.ndarray) -> np.ndarray:
        """Eq. (5)'s indicator ``1_attacked`` per UAV: the alarm, or a zone the UAV knows holds its
        target ``g``."""
        known, x_a, r_eff = self.zones(obs)
        return consensus.attacked_indicator(
            self.field(obs, "alarm")[:, :1] > 0.5, known, g[:, :1], g[:, 1:], x_a[..., 0], x_a[..., 1], r_eff
        ).any(axis=1)

    def reference(self, obs: np.ndarray, x_hat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.field(obs, "target"), self.field(obs, "target_velocity")

    def control(self, obs: np.ndarray, x_hat: np.ndarray) -> np.ndarray:
        g, g_dot = self.reference(obs, x_hat)
        return pd_law(g, g_dot, x_hat[:, :2], x_hat[:, 2:], self.k_p, self.k_d, self.config.u_max)

    def act_array(self, obs: np.ndarray) -> np.ndarray:
        x_hat = self.field(obs, self.estimate)
        u = self.control(obs, x_hat)
        cols = [u_to_action(u, self.config.u_max)]
        if self.config.coordination == "policy":
            cols.append(z_to_action(self.coordination(obs, x_hat), self.z_top)[:, None])
        return np.concatenate(cols, axis=1)


class PDOnly(CoordinatedPD):
    """Trusts GPS: flies on the always-GPS estimate, ignores the detector."""

    name = "pd_only"
    estimate = "x_hat_gps"
    use_attack_term = False


class PDDetect(CoordinatedPD):
    """Drops GPS on alarm (the env's resilient estimate), no escape controller."""

    name = "pd_detect"
