r"""Roll the estimate back to the zone entry when an attack is detected long after it (bi-level baseline).

Before the first detection the on-board filter fuses GPS, so a slowly ramped bias is absorbed into
the estimate (position *and* velocity) until the CUSUM alarm fires, sometimes 100+ steps after the
UAV entered the zone (docs/decisions.md#late-detections). The env's estimator then runs on the IMU
from that corrupted state: its velocity error makes the position error grow (to 36 m in one such
mission), and the alarm, tested on the same corrupted estimate, clears while the UAV is still deep
inside.

At the first detection the attacker's zone becomes known (docs/decisions.md#attacker-knowledge),
which bounds when the spoofing can have started: GPS is clean outside the zone. If the policy's
estimate had been inside ``r_effect + entry_margin`` for more than ``late`` steps, the monitor takes the last step ``j`` at
which it was outside and dead-reckons from there with the accelerations it commanded,
``\hat x_{k+1} = A \hat x_k + B u_k`` behind the velocity governor. From then on it keeps its own
estimate: positions from its own velocity, velocities from the increments of the env's
(IMU-informed) estimate, except where they jump (the env's filter switching mode or fusing GPS
again), where it dead-reckons instead. It hands back to the env's estimate once both have been
outside ``r_effect + known_zone_margin`` for ``settle`` steps: the env's filter fuses GPS exactly
there (the monitor, docs/decisions.md#gps-trust-in-a-known-zone), GPS is clean outside the zone,
and 20 steps re-converge it. Not sooner: the env's estimate, still far off, could put the UAV back
inside.

A prompt detection (every ``paper`` episode: a few steps after entry) changes nothing: the
absorbed error is then small, and dead-reckoning would only add its own drift.
"""

from __future__ import annotations

import copy

import numpy as np

from uavspoof_env.core import model


class RollbackMonitor:
    def __init__(self, n, config, A, B, known_zone_margin=None, history=600, entry_margin=5.0, late=80, max_std=5.0, settle=20):
        self.c, self.A, self.B, self.H = config, A, B, history
        # the monitor's deny margin per UAV (its mission's), or the config's for every UAV
        self.margin = config.known_zone_margin if known_zone_margin is None else np.asarray(known_zone_margin, float)
        self.entry_margin, self.late, self.settle = entry_margin, late, settle
        # dead-reckoning covariance P_n = A P_{n-1} A^T + Sigma_w from P_0 = 0: the longest roll
        # back whose position std per axis stays within max_std (130 steps in the late-detection mission: 4.3 m)
        W = np.asarray(config.Sigma_w, float)
        P, W = np.zeros((4, 4)), (W if W.ndim == 2 else np.diag(W))
        self.max_back = 0
        while self.max_back < history and np.sqrt(P[:2, :2].diagonal().max()) <= max_std:
            P, self.max_back = A @ P @ A.T + W, self.max_back + 1
        self.x = np.zeros((history, n, 4))  # the estimate the policy used, per step
        self.u = np.zeros((history, n, 2))  # the acceleration it commanded, per step
        self.x_env_prev = np.zeros((n, 4))
        self.own = np.zeros((n, 4))
        self.active = np.zeros(n, dtype=bool)  # flying on the own estimate
        self.rolled = np.zeros(n, dtype=bool)  # rolled back in this episode
        self.known = np.zeros(n, dtype=bool)
        self.clean = np.zeros(n, dtype=int)  # steps both estimates have been out of the denied zone
        self.k = 0

    def reset(self) -> None:
        self.active[:] = self.rolled[:] = self.known[:] = False
        self.clean[:] = 0
        self.k = 0

    def get_state(self) -> dict:
        """Everything that changes while flying (history, own estimate, flags), for checkpoints."""
        return copy.deepcopy({k: v for k, v in vars(self).items() if k not in ("c", "A", "B", "margin")})

    def set_state(self, state: dict) -> None:
        """Restore :meth:`get_state` on a monitor built for the same mission."""
        vars(self).update(copy.deepcopy(state))

    def record(self, x_used: np.ndarray, u: np.ndarray) -> None:
        self.x[self.k % self.H] = x_used
        self.u[self.k % self.H] = u
        self.k += 1

    def _predict(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        c = self.c
        u = model.velocity_governor(x[2], x[3], u[0], u[1], c.dt, c.v_max, c.u_max)
        return self.A @ x + self.B @ np.asarray(u)

    def correct(self, x_hat, known, x_a, r_eff) -> np.ndarray:
        """The estimate to fly on this step: the own one where active, else the env's ``x_hat``."""
        newly = known & ~self.known
        self.known = known.copy()
        if not (newly.any() or self.active.any()):  # the usual step: nothing to do
            self.x_env_prev = x_hat.copy()
            self.clean[:] = 0
            return x_hat
        if self.k:
            u_prev = self.u[(self.k - 1) % self.H]
            for i in np.flatnonzero(self.active):
                step = self._predict(self.own[i], u_prev[i]) - self.own[i]
                dv = x_hat[i, 2:] - self.x_env_prev[i, 2:]
                if np.all(np.abs(dv - step[2:]) < 0.5):  # ~10 sigma of one step's noise
                    step[2:] = dv
                self.own[i] += step
        self.x_env_prev = x_hat.copy()
        for i in np.flatnonzero(newly):  # first detection: the zone is now known
            x0 = self._rollback(i, x_a[i], r_eff[i])
            if x0 is not None:
                self.own[i], self.active[i], self.rolled[i] = x0, True, True
        r_deny = r_eff + self.margin
        out = (np.linalg.norm(self.own[:, :2] - x_a, axis=1) > r_deny) & (np.linalg.norm(x_hat[:, :2] - x_a, axis=1) > r_deny)
        self.clean = np.where(out & self.active, self.clean + 1, 0)
        self.active &= self.clean < self.settle
        return np.where(self.active[:, None], self.own, x_hat)

    def _rollback(self, i, x_a, r_eff) -> np.ndarray | None:
        """Dead-reckoned state from the last step the estimate was outside the zone, or None if
        that was at most ``late`` steps ago (prompt detection) or so long ago that dead-reckoning
        drifts more than ``max_std`` (the process noise ``Sigma_w`` it cannot see)."""
        n = min(self.k, self.H)
        for back in range(1, n + 1):
            j = (self.k - back) % self.H
            if np.linalg.norm(self.x[j, i, :2] - x_a) >= r_eff + self.entry_margin:
                break
        else:
            return None
        if not self.late < back <= self.max_back:
            return None
        x = self.x[j, i].copy()
        for b in range(back, 0, -1):
            x = self._predict(x, self.u[(self.k - b) % self.H, i])
        return x
