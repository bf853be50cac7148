r"""Escape controller (ESC): Program III.1 in CasADi, solved by FATROP (default) or Ipopt.

.. math::

    \min_u \sum_{i=k}^{k+N} \hat{\tilde x}_{i+1}^\top Q \hat{\tilde x}_{i+1} + u_i^\top R u_i
        + \sum_{i \ge k^a + k^{esc}} U_{rep}(D_i)
    \quad \text{s.t.}\quad \hat x_{i+1} = A\hat x_i + Bu_i,\ \|v_i\| \le \bar v_i,\ \|u_i\| \le u_{max}

    U_{rep}(D) = \tfrac12 \beta \left(\tfrac1D - \tfrac1{r}\right)^2 \text{ for } D \le r, \ 0 \text{ otherwise}

Three choices make it a real-time controller for any horizon:

- **Move blocking, built once.** The horizon of ``N`` steps (``k_esc + 50``: 177 in the paper
  preset, up to 33,778 in slowly ramped-bias missions, docs/decisions.md#late-detections) is
  covered by ``M`` stages (default 40): stage ``j`` holds ``u_j`` for ``L_j`` steps, from step
  ``t_j`` to ``t_{j+1} = t_j + L_j``. The first ``fine_steps`` (10) stages are one step long; the
  deadline ``k^a + k^{esc}`` is a stage boundary, and the stages grow geometrically away from both (:func:`stage_grid`), so the escape
  just before the deadline and the first steps after it are resolved whatever the horizon. The
  lengths are parameters: one program serves every horizon and every step. For the double
  integrator (``A = I + E``, ``E^2 = 0``) holding ``u`` for ``L`` steps is exact:
  ``x_{j+1} = (I + L E) x_j + (L B + L(L-1)/2 E B) u_j``. A stage's tracking and effort terms weigh
  ``L_j`` (its steps) and ``U_rep`` weighs the number of its steps at or after the deadline;
  speed is affine in time within a stage, so ``|v| <= v_bar`` at the stage ends bounds it at
  every step. With ``stages >= N`` every stage is one step: the program as printed.
- **Always feasible.** The speed bound tightens from the estimate's speed instead of starting at
  ``v_max``: ``v_bar(t) = max(v_max, |v_hat_0| - u_max dt t / 2)``. Braking at ``3/4 u_max``
  meets every constraint strictly, so the program has an interior from any estimate (which can
  exceed ``v_max`` by noise); the bound is ``v_max`` whenever ``|v_hat_0| <= v_max``. Positions
  carry no hard constraint (``U_rep`` is the paper's soft form).
- **A structure-exploiting solver.** Variables in stage order ``[x_0, u_0, x_1, ..., x_M]``; per
  stage the dynamics gap (``+I`` on ``x_{j+1}``), then that stage's path constraints: the layout
  FATROP's ``structure_detection`` needs. A cold instance starts each escape from a coasting
  guess (its points inside the zone after the deadline moved onto ``r``), a warm one (``mu_init
  1e-3``) each later step from the previous plan moved one step on.
  Ipopt solves the same program (``solver="ipopt"``: the reference, warm-started primal-dual).
  FATROP can stall next to the solution (in ~2 % of the solves of 30 random missions): when many
  stages sit inside the zone, or on the kink of ``U_rep`` at ``D = r``, the potential's negative
  tangential curvature makes its stage-wise Riccati regularise the Hessian hard, where Ipopt,
  which checks the inertia of the whole KKT matrix, needs no such help. So FATROP's iterations
  are capped (warm 20, cold 100: above 99 % of the solves that converge) and a solve that fails
  is finished by Ipopt in the same step from FATROP's last iterate (2-7 iterations there). A
  failure returns ``success=False`` and never raises.

The built CasADi solvers are shared by every controller with the same settings in a process.

Weights (the paper gives only ``beta = 1e4``; docs/decisions.md#esc-weights): with unit tracking
weights the potential is negligible near the boundary and the UAV flies through the zone. We keep
``beta = 1e4`` and scale the tracking and effort weights down (``Q = diag(1e-6, 1e-6, 1e-5, 1e-5)``,
``R = 1e-5 I``) so that 100 m of tracking error weighs as much as 1 m of penetration of the
radius, and the potential acts on ``r = r_effect + margin`` (margin 10 m, about two standard deviations of the
radial estimation error at the deadline for the ``paper`` preset) to cover the
estimation error at the deadline. The whole objective is multiplied by ``obj_scale`` (1e4),
which does not change the minimiser and keeps the solvers' tolerances meaningful.
"""

from __future__ import annotations

import gc
import math
import time
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

SOLVERS = ("fatrop", "ipopt")
IPOPT_WARM: dict[str, Any] = {
    "warm_start_init_point": "yes",
    "mu_init": 1e-3,
    "warm_start_bound_push": 1e-6,
    "warm_start_mult_bound_push": 1e-6,
}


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
    solve_time: float  # s, the whole solve() call (grid, parameters, solver calls)
    iterations: int  # all solver calls of this step together
    fallback: bool = False  # the first call failed and Ipopt was called in the same step
    t: np.ndarray | None = None  # stage boundaries t_0 = 0 < ... < t_M = N (steps)
    X_stages: np.ndarray | None = None  # predicted states at t (4, M+1)
    U_stages: np.ndarray | None = None  # control of each stage (2, M)
    model: tuple | None = field(default=None, repr=False)  # (E, B) of A = I + E

    @property
    def X(self) -> np.ndarray | None:
        """Predicted states at every step (4, N+1): each ``u_j`` held over steps ``[t_j, t_{j+1})``."""
        if self.U_stages is None or self.X_stages is None or self.t is None or self.model is None:
            return None
        return expand_plan(self.X_stages[:, 0], self.U_stages, self.t, *self.model)


def repulsive_potential(D, r, beta):
    """``U_rep(D) = 0.5 beta (1/D - 1/r)^2`` inside ``r``, 0 outside (C^1 at ``D = r``)."""
    return 0.5 * beta * ca.fmax(1.0 / D - 1.0 / r, 0.0) ** 2


def stage_grid(N: int, M: int, deadline: int, fine_steps: int = 10) -> np.ndarray:
    """Stage boundaries ``0 = t_0 < t_1 < ... < t_M = N`` (integer steps) of the blocked horizon.

    The first ``fine_steps`` stages are one step long. If the deadline falls after them it is a
    boundary. Over the rest, stages grow geometrically away from the end of the fine steps and
    from the deadline, on both sides of it: a stage at distance ``tau`` from the nearest of them is
    ``1 + alpha tau`` steps long, ``alpha`` (0 for a horizon short enough for single steps) set
    so that the stages fill the horizon. The escape manoeuvre just before the deadline and the
    first steps after it are resolved whatever the horizon's length.
    """
    if not 1 <= M <= N:
        raise ValueError(f"stages: need 1 <= M <= N, got M={M}, N={N}")
    if M == N:
        return np.arange(N + 1)
    F = min(fine_steps, M - 1)
    inside = F < deadline < N
    if inside and M >= 3:
        F = min(F, M - 3)  # room for the (up to) three pieces below
    K = M - F  # stages left after the fine ones
    t = [np.arange(F + 1)]
    # pieces (start, end, refined at the start?), each refined at one end
    if inside and M >= 3:
        mid = (F + deadline) // 2
        pieces = [(F, mid, True), (mid, deadline, False)] if mid > F else [(F, deadline, False)]
        pieces.append((deadline, N, True))
    else:
        pieces = [(F, N, True)]
    lengths = [b - a for a, b, _ in pieces]
    # stages of a piece of l steps: count(alpha) = ln(1 + alpha l) / alpha (l at alpha = 0); alpha
    # from a log grid (the grading only needs to be about right: counts are scaled to K below)
    total = (np.log1p(_ALPHAS[:, None] * lengths) / _ALPHAS[:, None]).sum(axis=1)
    i = int(np.argmin(np.abs(np.concatenate([[N - F], total]) - K)))
    alpha = 0.0 if i == 0 else float(_ALPHAS[i - 1])
    counts = [math.log1p(alpha * n) / alpha if alpha > 0 else float(n) for n in lengths]
    # integer stages per piece: at least one, at most its steps, summing to K (largest remainders)
    share = [c * K / sum(counts) for c in counts]
    n = [min(max(int(x), 1), n) for x, n in zip(share, lengths)]
    while sum(n) != K:
        grow = sum(n) < K
        j = max(
            (j for j in range(len(n)) if (n[j] < lengths[j] if grow else n[j] > 1)),
            key=lambda j: (share[j] - n[j]) * (1 if grow else -1),
        )
        n[j] += 1 if grow else -1
    for (a, b, at_start), k, c in zip(pieces, n, counts):
        # equal steps in stage count; tau = (exp(alpha count) - 1) / alpha from the refined end
        tau = [math.expm1(alpha * c * q / k) / alpha if alpha > 0 else c * q / k for q in range(1, k + 1)]
        tau = [x * (b - a) / tau[-1] for x in tau]
        pts = [round(a + x) for x in tau] if at_start else [round(b - x) for x in tau[-2::-1]] + [b]
        for q in range(k):  # strictly increasing, > a, with room for the rest up to b
            pts[q] = min(max(pts[q], (pts[q - 1] if q else a) + 1), b - (k - 1 - q))
        t.append(np.array(pts))
    return np.concatenate(t)


_ALPHAS = np.logspace(-4, 1, 61)


def expand_plan(x0: np.ndarray, U: np.ndarray, t: np.ndarray, E: np.ndarray, B: np.ndarray) -> np.ndarray:
    """The plan at every step, (4, N+1): ``u_j`` held over steps ``[t_j, t_{j+1})`` from ``x0``.

    With ``A = I + E``, ``E^2 = 0``: ``x_k = x_0 + k E x_0 + S1_k + E S2_k``, where
    ``S1_k = sum_{i<k} B u_i`` and ``S2_k = sum_{l<k} S1_l``.
    """
    S1 = np.concatenate([np.zeros((4, 1)), np.cumsum(B @ np.repeat(U, np.diff(t), axis=1), axis=1)], axis=1)
    S2 = np.concatenate([np.zeros((4, 1)), np.cumsum(S1[:, :-1], axis=1)], axis=1)
    return x0[:, None] + np.outer(E @ x0, np.arange(t[-1] + 1)) + S1 + E @ S2


class _Program:
    """Program III.1 on ``M`` blocked stages, with its solvers (built once per setting)."""

    def __init__(self, A, B, M, v_max, u_max, w: ESCWeights, solver: str, options: dict):
        E = np.asarray(A, float) - np.eye(4)
        if not np.allclose(E @ E, 0.0):
            raise ValueError("A: the ESC's exact move blocking needs a double integrator, A = I + E with E @ E = 0")
        self.M = M
        E_, B_ = ca.DM(E), ca.DM(np.asarray(B, float))
        # decision variables, stage order [x_0, u_0, x_1, u_1, ..., x_M] -------------------------
        X = [ca.SX.sym(f"x_{j}", 4) for j in range(M + 1)]
        U = [ca.SX.sym(f"u_{j}", 2) for j in range(M)]
        # parameters (per stage j: length, goal, U_rep weight and speed bound at its end) ---------
        x_hat0 = ca.SX.sym("x_hat0", 4)
        L = ca.SX.sym("L", M)  # L_j = t_{j+1} - t_j, steps
        G = ca.SX.sym("G", 4, M)  # x^goal at t_{j+1}
        W = ca.SX.sym("W", M)  # steps of stage j at or after k^a + k^esc
        V2 = ca.SX.sym("V2", M)  # v_bar(t_{j+1})^2
        x_a = ca.SX.sym("x_a", 2)
        r = ca.SX.sym("r")  # r_effect + margin
        # objective ------------------------------------------------------------------------------
        Q = ca.diag(ca.vertcat(w.q_r, w.q_r, w.q_v, w.q_v))
        J: Any = 0  # a CasADi expression from the first term on
        for j in range(M):
            e = X[j + 1] - G[:, j]  # x_tilde at t_{j+1}
            D = ca.sqrt(ca.sumsqr(X[j + 1][:2] - x_a) + 1e-6)
            J += L[j] * (ca.bilin(Q, e, e) + w.r_u * ca.sumsqr(U[j])) + W[j] * repulsive_potential(D, r, w.beta)
        J *= w.obj_scale
        # dynamics (gap of stage j) and constraints h(x, u) <= 0 (path constraints of stage j) -----
        g, lbg, ubg = [], [], []

        def add(expr, lo, hi):
            g.append(expr)
            lbg.extend([lo] * expr.shape[0])
            ubg.extend([hi] * expr.shape[0])

        for j in range(M):
            A_L = ca.DM.eye(4) + L[j] * E_  # A^L
            B_L = L[j] * B_ + 0.5 * L[j] * (L[j] - 1) * (E_ @ B_)  # sum_{i<L} A^i B
            add(X[j + 1] - (A_L @ X[j] + B_L @ U[j]), 0.0, 0.0)
            if j == 0:
                add(X[0] - x_hat0, 0.0, 0.0)
            else:
                add(ca.sumsqr(X[j][2:]) - V2[j - 1], -np.inf, 0.0)  # |v(t_j)| <= v_bar(t_j)
            add(ca.sumsqr(U[j]), -np.inf, u_max**2)  # |u_j| <= u_max
        add(ca.sumsqr(X[M][2:]) - V2[M - 1], -np.inf, 0.0)
        self.lbg, self.ubg = np.array(lbg), np.array(ubg)
        self.bounds = {"lbg": ca.DM(self.lbg), "ubg": ca.DM(self.ubg)}  # converted once, not at every call
        # solver: a cold and a warm instance -------------------------------------------------------
        nlp = {
            "x": ca.vertcat(*[z for j in range(M) for z in (X[j], U[j])], X[M]),
            "p": ca.vertcat(x_hat0, L, ca.vec(G), W, V2, x_a, r),
            "f": J,
            "g": ca.vertcat(*g),
        }
        cold: dict[str, Any]
        warm: dict[str, Any]
        ipopt: dict[str, Any] = {
            "print_level": 0,
            "sb": "yes",
            "max_iter": 200,
            "tol": 1e-4,
            "mu_strategy": "adaptive",
            "acceptable_tol": 1e-3,
            "acceptable_iter": 5,
        }
        if solver == "fatrop":
            fatrop: dict[str, Any] = {"print_level": 0, "tol": 1e-4}
            common: dict[str, Any] = {
                "structure_detection": "auto",
                "equality": [bool(lo == hi) for lo, hi in zip(lbg, ubg)],
                "expand": True,
                "print_time": False,
            }
            cold = {**common, "fatrop": {**fatrop, "max_iter": 100, **options}}
            warm = {
                **common,
                "fatrop": {**fatrop, "max_iter": 20, "mu_init": 1e-3, "bound_push": 1e-6, "bound_frac": 1e-6, **options},
            }
        elif solver == "ipopt":
            cold = {"print_time": False, "ipopt": {**ipopt, **options}}
            warm = {"print_time": False, "ipopt": {**ipopt, **IPOPT_WARM, **options}}
        else:
            raise ValueError(f"solver: must be one of {SOLVERS}, got {solver!r}")
        self.solver, self.nlp = solver, nlp
        self.cold = ca.nlpsol("esc_cold", solver, nlp, cold)
        self.warm = ca.nlpsol("esc_warm", solver, nlp, warm)
        if solver == "fatrop":  # Ipopt, finishing in the same step a solve FATROP failed
            finish = {**ipopt, "max_iter": 60}
            self.finish_cold = ca.nlpsol("esc_finish_cold", "ipopt", nlp, {"print_time": False, "ipopt": finish})
            self.finish_warm = ca.nlpsol(
                "esc_finish_warm", "ipopt", nlp, {"print_time": False, "ipopt": {**finish, **IPOPT_WARM}}
            )


_PROGRAMS: dict[tuple, _Program] = {}


def _program(A, B, M, v_max, u_max, w, solver, options) -> _Program:
    key = (
        np.asarray(A, float).tobytes(),
        np.asarray(B, float).tobytes(),
        M,
        float(v_max),
        float(u_max),
        w,
        solver,
        repr(sorted(options.items())),
    )
    if key not in _PROGRAMS:
        _PROGRAMS[key] = _Program(A, B, M, v_max, u_max, w, solver, options)
    return _PROGRAMS[key]


class EscapeController:
    """Program III.1 for one UAV, horizon ``N`` (``k_esc + 50`` in the paper) on ``min(stages, N)``
    blocked stages, solved by ``solver`` (``"fatrop"`` or ``"ipopt"``).

    ``solve`` accepts any horizon ``N >= stages`` (the goal's length sets it); ``horizon`` is the
    one the controller is made for. ``solver_options`` go to the solver under its own option
    names (FATROP's or Ipopt's).
    """

    def __init__(
        self,
        A,
        B,
        horizon: int,
        v_max: float = 5.0,
        u_max: float = 2.0,
        weights: ESCWeights = ESCWeights(),  # noqa: B008  (frozen dataclass)
        solver_options: dict | None = None,
        warm_start: bool = True,
        solver: str = "fatrop",
        stages: int = 40,
        fine_steps: int = 10,
    ):
        self.N = N = int(horizon)
        if N < 1:
            raise ValueError(f"horizon: must be >= 1, got {horizon!r}")
        if int(stages) < 1:
            raise ValueError(f"stages: must be >= 1, got {stages!r}")
        if solver not in SOLVERS:
            raise ValueError(f"solver: must be one of {SOLVERS}, got {solver!r}")
        self.A, self.B, self.v_max, self.u_max, self.w = np.asarray(A, float), np.asarray(B, float), v_max, u_max, weights
        self.E = self.A - np.eye(4)
        # speed change per step at full braking (u_max dt for the paper's B)
        self.dv_brake = u_max * float(np.linalg.norm(self.B[2:], -2))
        self.M, self.fine_steps, self.warm_start, self.solver = min(int(stages), N), int(fine_steps), warm_start, solver
        self.program = _program(self.A, self.B, self.M, v_max, u_max, weights, solver, dict(solver_options or {}))
        self._prev: dict | None = None

    def get_state(self) -> dict:
        """What one solve carries to the next (the horizon and the warm start), for checkpoints."""
        return {"N": self.N, "prev": self._prev}

    def set_state(self, state: dict) -> None:
        """Restore :meth:`get_state` on a controller built for the same settings."""
        self.N, self._prev = int(state["N"]), state["prev"]

    def reset(self) -> None:
        """Forget the previous plan: the next solve starts cold."""
        self._prev = None

    def solve(self, x0, goal, mask, x_a, r_effect) -> ESCResult:
        """Solve from the estimate ``x0`` (4,) for the goal trajectory (4, N+1) and the 0/1 mask
        (N+1,) of steps at or after the deadline; return the first control and the plan.

        Python's cyclic garbage collector is paused for the call (a full collection of the
        process's heap takes longer than a solve and would otherwise land in ~1 in 3,000 solves);
        a collection that falls due runs after it. A real-time host would
        ``gc.freeze()`` after start-up.
        """
        collecting = gc.isenabled()
        gc.disable()
        try:
            return self._solve(x0, goal, mask, x_a, r_effect)
        finally:
            if collecting:
                gc.enable()

    def _solve(self, x0, goal, mask, x_a, r_effect) -> ESCResult:
        t_start = time.perf_counter()
        x0 = np.asarray(x0, float)
        goal, mask = np.asarray(goal, float), np.asarray(mask, float)
        N = goal.shape[1] - 1
        if goal.shape[0] != 4 or mask.shape != (N + 1,) or N < self.M:
            raise ValueError(f"goal, mask: expected (4, N+1) and (N+1,) with N >= {self.M}, got {goal.shape}, {mask.shape}")
        # stage parameters -------------------------------------------------------------------------
        on = np.flatnonzero(mask[1:] > 0)
        t = stage_grid(N, self.M, int(on[0]) + 1 if on.size else N + 1, self.fine_steps)
        cm = np.cumsum(mask)
        W = cm[t[1:]] - cm[t[:-1]]  # steps of each stage at or after the deadline
        v_bar = np.maximum(self.v_max, np.linalg.norm(x0[2:]) - 0.5 * self.dv_brake * t[1:])
        p = np.concatenate(
            [
                x0,
                np.diff(t),
                goal[:, t[1:]].ravel(order="F"),
                W,
                v_bar**2,
                np.asarray(x_a, float),
                [float(r_effect) + self.w.margin],
            ]
        )
        if not np.all(np.isfinite(p)):  # a diverged estimate: no solver call (FATROP would not return)
            self._prev = None
            return ESCResult(np.zeros(2), False, "non-finite input", time.perf_counter() - t_start, 0)
        zone = (np.asarray(x_a, float), float(r_effect) + self.w.margin, W)
        # solve: warm from the previous plan, or cold; a failed solve gets one more call -------------
        warm = self.warm_start and self._prev is not None
        guess = self._guess(x0, t, warm, zone)
        ok, sol, status, iterations = self._call(self.program.warm if warm else self.program.cold, guess, p)
        fallback = not ok and (warm or self.solver == "fatrop")
        if fallback:
            ok, sol, status, more = self._call(*self._retry(sol, guess, x0, t, zone), p)
            iterations += more
        if not ok:
            self._prev = None
            return ESCResult(np.zeros(2), False, status, time.perf_counter() - t_start, iterations, fallback=fallback)
        assert sol is not None  # a converged call returns its iterate
        X, U = self._unpack(sol["x"])
        self._prev = {"t": t, "X": X, "U": U, "lam_g": sol["lam_g"]}
        solve_time = time.perf_counter() - t_start
        return ESCResult(U[:, 0].copy(), True, status, solve_time, iterations, fallback, t, X, U, (self.E, self.B))

    # the pieces of a solve ----------------------------------------------------------------------------
    def _retry(self, sol: dict | None, guess: dict, x0: np.ndarray, t: np.ndarray, zone: tuple) -> tuple[Any, dict]:
        """Solver and start of the second call of a failed solve. FATROP's: Ipopt from FATROP's
        last iterate (it stalls next to the solution), warm with its multipliers if that iterate is
        feasible, else cold from it, else (not finite) cold from the same guess. Ipopt's (warm):
        Ipopt cold from the coasting guess."""
        prog = self.program
        if self.solver == "ipopt":
            return prog.cold, self._guess(x0, t, False, zone)
        if sol is None:
            return prog.finish_cold, {"x0": guess["x0"]}
        if np.all(sol["g"] >= prog.lbg - 1e-6) and np.all(sol["g"] <= prog.ubg + 1e-6):
            return prog.finish_warm, {"x0": sol["x"], "lam_g0": sol["lam_g"]}
        return prog.finish_cold, {"x0": sol["x"]}

    def _call(self, solver, guess: dict, p: np.ndarray) -> tuple[bool, dict | None, str, int]:
        """One solver call: (converged; the last iterate as numpy, None if not finite; status;
        iterations). Never raises."""
        try:
            sol = solver(p=p, **self.program.bounds, **guess)
            stats = solver.stats()
            status, iterations = str(stats.get("return_status", "")), int(stats.get("iter_count", 0))
            out = {k: sol[k].full().ravel() for k in ("x", "g", "lam_g")}
        except Exception as err:  # any fault of the call (CasADi raises RuntimeError): a failed solve, never raised
            return False, None, f"exception: {type(err).__name__}: {err}", 0
        if not all(np.all(np.isfinite(v)) for v in out.values()):
            return False, None, status, iterations
        return bool(stats.get("success", False)) or status == "Solved_To_Acceptable_Level", out, status, iterations

    def _pack(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        """(4, M+1) states and (2, M) controls -> the stage-ordered vector [x_0, u_0, ..., x_M]."""
        return np.concatenate([np.vstack([X[:, :-1], U]).ravel(order="F"), X[:, -1]])

    def _unpack(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        M = self.M
        Z = w[: 6 * M].reshape(6, M, order="F")
        return np.hstack([Z[:4], w[6 * M :, None]]), Z[4:]

    def _guess(self, x0: np.ndarray, t: np.ndarray, warm: bool, zone: tuple) -> dict:
        """Cold: coast from the estimate, the coasting positions inside ``r`` at or after the
        deadline moved radially onto it (a coast through the zone's centre starts ``U_rep`` at
        ~1/D^2, far from any solution: FATROP took 140-210 iterations from it on fast entries,
        ~60 from this). Warm: the previous plan one step on, read at ``t`` (and, for Ipopt, its
        multipliers, per step of their stage). ``zone``: ``(x_a, r, W)``."""
        if not warm:
            X = x0[:, None] + np.outer(self.E @ x0, t)  # (I + t E) x0
            x_a, r, W = zone
            rel = X[:2] - x_a[:, None]
            D = np.linalg.norm(rel, axis=0)
            out = (D < r) & (np.r_[0.0, W] > 0)  # inside at or after the deadline: moved onto r
            X[:2, out] = x_a[:, None] + rel[:, out] * (r / np.maximum(D[out], 1e-6))
            return {"x0": self._pack(X, np.zeros((2, self.M)))}
        prev = self._prev
        assert prev is not None  # warm only after a converged solve
        tp = prev["t"] - 1  # the previous grid, in this step's time
        X = np.vstack([np.interp(t, tp, row) for row in prev["X"]])
        X[:, 0] = x0
        U = np.vstack([np.interp(t[:-1], tp[:-1], row) for row in prev["U"]])
        guess = {"x0": self._pack(X, U)}
        if self.solver == "ipopt":
            # lam_g, stage by stage: [gap (4), x_0 = x_hat0 (4), |u_0| (1)], then for j >= 1
            # [gap (4), |v(t_j)| (1), |u_j| (1)], and |v(t_M)| (1) last
            lam, M = prev["lam_g"], self.M
            stage = np.zeros((6, M))  # gap, |v| (none at j = 0), |u| per stage
            stage[:4, 0], stage[5, 0] = lam[:4], lam[8]
            stage[:, 1:] = lam[9 : 9 + 6 * (M - 1)].reshape(6, M - 1, order="F")
            Lp, L = np.diff(prev["t"]), np.diff(t)
            new = np.vstack([np.interp(t[:-1], tp[:-1], row / Lp) for row in stage]) * L
            guess["lam_g0"] = np.concatenate([new[:4, 0], lam[4:8], new[5:6, 0], new[:, 1:].ravel(order="F"), lam[-1:]])
        return guess
