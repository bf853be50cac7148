r"""Escape controller (ESC): Program ``mpc04`` in CasADi, solved by Ipopt.

.. math::

    \min_u \sum_{i=k}^{k+N} \hat{\tilde x}_{i+1}^\top Q \hat{\tilde x}_{i+1} + u_i^\top R u_i
        + \sum_{i \ge k^a + k^{esc}} U_{rep}(D_i)
    \quad \text{s.t.}\quad \hat x_{i+1} = A\hat x_i + Bu_i,\ \|v_i\| \le v_{max},\ \|u_i\| \le u_{max}

    U_{rep}(D) = \tfrac12 \beta \left(\tfrac1D - \tfrac1{r}\right)^2 \text{ for } D \le r, \ 0 \text{ otherwise}

The problem is built once (multiple shooting, SX, exact Hessian) for a horizon ``N``; per step
only its parameters change: the current estimate, the goal trajectory (the virtual target predicted
along the path), the 0/1 mask of steps at or after the fixed deadline ``k^a + k^esc``, the
attacker's location and radius. Each solve is warm-started from the previous solution shifted by
one step (primal and dual).

Weights (the paper gives only ``beta = 1e4``; SPEC decision 6): with unit tracking weights the
potential is negligible near the boundary and the UAV flies through the zone. We keep
``beta = 1e4`` and scale the tracking and effort weights down (``Q = diag(1e-6, 1e-6, 1e-5, 1e-5)``,
``R = 1e-5 I``) so that 100 m of tracking error weighs as much as 1 m of penetration of the
radius, and the potential acts on ``r = r_effect + margin`` (margin 10 m, about two standard deviations of the
radial estimation error at the deadline for the ``paper`` preset) to cover the
estimation error at the deadline. The whole objective is multiplied by ``obj_scale`` (1e4),
which does not change the minimiser and keeps Ipopt's tolerances meaningful.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np


@dataclass(frozen=True)
class ESCWeights:
    q_r: float = 1e-6  # position tracking, per m^2
    q_v: float = 1e-5  # velocity tracking, per (m/s)^2
    r_u: float = 1e-5  # effort, per (m/s^2)^2
    beta: float = 1e4  # repulsive potential (paper)
    margin: float = 10.0  # m added to r_effect in U_rep: ~2 sigma of the radial error at the deadline
    obj_scale: float = 1e4


@dataclass
class ESCResult:
    u: np.ndarray  # first control (2,)
    success: bool
    status: str
    solve_time: float  # s
    iterations: int
    X: np.ndarray | None = None  # predicted states (4, N+1)


def repulsive_potential(D, r, beta):
    """``U_rep(D) = 0.5 beta (1/D - 1/r)^2`` inside ``r``, 0 outside (C^1 at ``D = r``)."""
    return 0.5 * beta * ca.fmax(1.0 / D - 1.0 / r, 0.0) ** 2


class EscapeController:
    """Program mpc04 for one UAV, horizon ``N`` (``k_esc + 50`` in the paper)."""

    def __init__(
        self,
        A,
        B,
        horizon: int,
        v_max: float = 5.0,
        u_max: float = 2.0,
        weights: ESCWeights = ESCWeights(),
        ipopt_options: dict | None = None,
        warm_start: bool = True,
    ):
        self.N = N = int(horizon)
        if N < 1:
            raise ValueError(f"horizon: must be >= 1, got {horizon!r}")
        self.A, self.B, self.v_max, self.u_max, self.w = np.asarray(A), np.asarray(B), v_max, u_max, weights
        self.warm_start = warm_start
        # decision variables ---------------------------------------------------------------------
        X = ca.SX.sym("X", 4, N + 1)
        U = ca.SX.sym("U", 2, N)
        # parameters -----------------------------------------------------------------------------
        x0 = ca.SX.sym("x0", 4)
        G = ca.SX.sym("G", 4, N + 1)  # goal state trajectory x^goal
        mask = ca.SX.sym("mask", N + 1)  # 1 at steps >= k^a + k^esc
        xa = ca.SX.sym("xa", 2)
        r = ca.SX.sym("r")
        # objective ------------------------------------------------------------------------------
        Q = ca.diag(ca.vertcat(weights.q_r, weights.q_r, weights.q_v, weights.q_v))
        J = 0
        for i in range(N):
            e = X[:, i + 1] - G[:, i + 1]
            D = ca.sqrt(ca.sumsqr(X[:2, i + 1] - xa) + 1e-6)
            J += ca.bilin(Q, e, e) + weights.r_u * ca.sumsqr(U[:, i]) + mask[i + 1] * repulsive_potential(D, r, weights.beta)
        J *= weights.obj_scale
        # dynamics and constraints h(x, u) <= 0 --------------------------------------------------
        A_, B_ = ca.DM(self.A), ca.DM(self.B)
        g = [X[:, 0] - x0]
        for i in range(N):
            g.append(X[:, i + 1] - (A_ @ X[:, i] + B_ @ U[:, i]))
        g_eq = ca.vertcat(*g)
        g_v = ca.vertcat(*[ca.sumsqr(X[2:, i + 1]) for i in range(N)])
        g_u = ca.vertcat(*[ca.sumsqr(U[:, i]) for i in range(N)])
        self._n_eq = g_eq.shape[0]
        w = ca.vertcat(ca.vec(X), ca.vec(U))
        p = ca.vertcat(x0, ca.vec(G), mask, xa, r)
        opts = {
            "ipopt.print_level": 0,
            "print_time": False,
            "ipopt.sb": "yes",
            "ipopt.max_iter": 200,
            "ipopt.tol": 1e-4,  # objective is O(1-100) after obj_scale; 1e-6 doubles the iterations
            "ipopt.mu_strategy": "adaptive",
            "ipopt.acceptable_tol": 1e-3,
            "ipopt.acceptable_iter": 5,
        }
        if warm_start:
            opts.update(
                {
                    "ipopt.warm_start_init_point": "yes",
                    "ipopt.mu_init": 1e-3,
                    "ipopt.warm_start_bound_push": 1e-6,
                    "ipopt.warm_start_mult_bound_push": 1e-6,
                }
            )
        opts.update(ipopt_options or {})
        self.solver = ca.nlpsol("esc", "ipopt", {"x": w, "p": p, "f": J, "g": ca.vertcat(g_eq, g_v, g_u)}, opts)
        n_w = w.shape[0]
        self.lbw, self.ubw = -np.inf * np.ones(n_w), np.inf * np.ones(n_w)
        self.lbw[4 * (N + 1) :], self.ubw[4 * (N + 1) :] = -u_max, u_max
        self.lbg = np.concatenate([np.zeros(self._n_eq), -np.inf * np.ones(2 * N)])
        self.ubg = np.concatenate([np.zeros(self._n_eq), np.full(N, v_max**2), np.full(N, u_max**2)])
        self._prev: dict | None = None

    def reset(self) -> None:
        self._prev = None

    def _initial_guess(self, x0: np.ndarray) -> np.ndarray:
        X = np.empty((4, self.N + 1))
        X[:, 0] = x0
        for i in range(self.N):
            X[:, i + 1] = self.A @ X[:, i]  # coast
        return np.concatenate([X.ravel(order="F"), np.zeros(2 * self.N)])

    def _shifted(self) -> dict:
        """Previous solution moved one step ahead (last step repeated)."""
        N, prev = self.N, self._prev
        X = prev["x"][: 4 * (N + 1)].reshape(4, N + 1, order="F")
        U = prev["x"][4 * (N + 1) :].reshape(2, N, order="F")
        X = np.concatenate([X[:, 1:], (self.A @ X[:, -1] + self.B @ U[:, -1])[:, None]], axis=1)
        U = np.concatenate([U[:, 1:], U[:, -1:]], axis=1)
        lg = prev["lam_g"]
        eq, v, u = lg[: self._n_eq], lg[self._n_eq : self._n_eq + N], lg[self._n_eq + N :]
        eq = np.concatenate([eq[:4], eq[8:], eq[-4:]])
        v = np.concatenate([v[1:], v[-1:]])
        u = np.concatenate([u[1:], u[-1:]])
        lx = prev["lam_x"]
        lxX = lx[: 4 * (N + 1)].reshape(4, N + 1, order="F")
        lxU = lx[4 * (N + 1) :].reshape(2, N, order="F")
        lxX = np.concatenate([lxX[:, 1:], lxX[:, -1:]], axis=1)
        lxU = np.concatenate([lxU[:, 1:], lxU[:, -1:]], axis=1)
        return {
            "x0": np.concatenate([X.ravel(order="F"), U.ravel(order="F")]),
            "lam_g0": np.concatenate([eq, v, u]),
            "lam_x0": np.concatenate([lxX.ravel(order="F"), lxU.ravel(order="F")]),
        }

    def solve(self, x0, goal, mask, x_a, r_effect) -> ESCResult:
        """Solve from the estimate ``x0`` (4,), goal trajectory (4, N+1), mask (N+1,)."""
        x0 = np.asarray(x0, float)
        p = np.concatenate(
            [
                x0,
                np.asarray(goal, float).ravel(order="F"),
                np.asarray(mask, float),
                np.asarray(x_a, float),
                [float(r_effect) + self.w.margin],
            ]
        )
        args = dict(p=p, lbx=self.lbw, ubx=self.ubw, lbg=self.lbg, ubg=self.ubg)
        if self.warm_start and self._prev is not None:
            args.update(self._shifted())
        else:
            args["x0"] = self._initial_guess(x0)
        t0 = time.perf_counter()
        try:
            sol = self.solver(**args)
            stats = self.solver.stats()
        except RuntimeError as err:  # a CasADi evaluation error: report, never raise
            self._prev = None
            return ESCResult(np.zeros(2), False, f"exception: {err}", time.perf_counter() - t0, 0)
        dt = time.perf_counter() - t0
        ok = bool(stats.get("success", False)) or stats.get("return_status") == "Solved_To_Acceptable_Level"
        wsol = np.asarray(sol["x"]).ravel()
        if not ok or not np.all(np.isfinite(wsol)):
            self._prev = None
            return ESCResult(np.zeros(2), False, str(stats.get("return_status")), dt, int(stats.get("iter_count", 0)))
        self._prev = {"x": wsol, "lam_g": np.asarray(sol["lam_g"]).ravel(), "lam_x": np.asarray(sol["lam_x"]).ravel()}
        N = self.N
        U = wsol[4 * (N + 1) :].reshape(2, N, order="F")
        X = wsol[: 4 * (N + 1)].reshape(4, N + 1, order="F")
        return ESCResult(U[:, 0].copy(), True, str(stats.get("return_status")), dt, int(stats.get("iter_count", 0)), X)
