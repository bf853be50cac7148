r"""Escape time ``k^esc`` (Definition 1; Algorithm 1 of Yoon et al. 2019, reconstructed).

.. math::

    k^{esc} = \arg\min_{k \ge k^a} k - k^a \quad \text{s.t.}\quad
    \zeta^\top P_k^{-1} \zeta < \chi^2_{df}(\alpha)

From ``P_{k^a}`` (the covariance at detection) the covariance is propagated with ``K^G = 0``
(``eq P_update``, ``eq:K_law``) and the first step count that fails the tolerance test is returned.
``zeta`` is not given in the paper: the default tests a position tolerance ``zeta = [10, 10]`` m on
the position block of ``P`` with ``df = 2`` (SPEC decision 4); ``test="full"`` uses all of ``P``
with a 4-vector ``zeta`` and ``df = 4``.
"""

from __future__ import annotations

import numpy as np

from uavspoof_env.core.detector import chi2_value
from uavspoof_env.core.estimator import gain, update_covariance
from uavspoof_env.core.linalg import quad_inv

ESCAPE_TESTS = ("position", "full")


def tolerance_statistic(P: np.ndarray, zeta: np.ndarray, test: str = "position") -> np.ndarray:
    """``zeta' P^-1 zeta`` on the block of ``P`` that ``test`` selects."""
    return quad_inv(np.asarray(zeta, dtype=float), P[..., :2, :2] if test == "position" else P)


def escape_time(
    P_a: np.ndarray,
    zeta: np.ndarray,
    alpha: float,
    A: np.ndarray,
    C: np.ndarray,
    D: np.ndarray,
    Sigma_w: np.ndarray,
    Sigma_y: np.ndarray,
    test: str = "position",
    max_steps: int = 100_000,
) -> np.ndarray:
    """Escape time in steps for each covariance in the batch ``P_a`` (shape ``(..., 4, 4)``).

    Returns an integer array of the batch shape; ``max_steps`` where the test never fails within
    ``max_steps`` (a covariance that does not grow, e.g. with ``Sigma_w = 0``).
    """
    if test not in ESCAPE_TESTS:
        raise ValueError(f"escape test must be one of {ESCAPE_TESTS}, got {test!r}")
    zeta = np.asarray(zeta, dtype=float)
    df = 2 if test == "position" else 4
    threshold = chi2_value(alpha, df)
    P = np.array(P_a, dtype=float, copy=True)
    batch = P.shape[:-2]
    k_esc = np.full(batch, -1, dtype=np.int64)
    denied = np.zeros(batch, dtype=bool)
    for k in range(max_steps + 1):
        done = (k_esc < 0) & (tolerance_statistic(P, zeta, test) < threshold)
        k_esc[done] = k
        if np.all(k_esc >= 0):
            return k_esc
        K = gain(P, denied, A, C, D, Sigma_w, Sigma_y)
        P = update_covariance(P, K, A, C, D, Sigma_w, Sigma_y)
    k_esc[k_esc < 0] = max_steps
    return k_esc


class EscapeTimeTable:
    """Fast exact ``k^esc`` for systems whose GPS-denied gain does not depend on ``P``.

    With ``K^G = 0`` the gain of ``eq:K_law`` is ``K^I = (A P M_I' + Sigma_w C_I')(M_I P M_I' + ...)^-1``
    with ``M_I = C^I A - C^I``; for the double integrator ``M_I = 0`` (SPEC decision 1) so ``K^I``
    is constant and ``eq P_update`` is linear: ``P_j = F^j P_a (F^j)' + Q_j``. The table holds
    ``F^j`` and ``Q_j``; a batch of detections is then answered in one vectorised pass. Systems
    where ``M_I != 0`` fall back to :func:`escape_time`.
    """

    def __init__(self, zeta, alpha, A, C, D, Sigma_w, Sigma_y, test: str = "position", max_steps: int = 100_000):
        if test not in ESCAPE_TESTS:
            raise ValueError(f"escape test must be one of {ESCAPE_TESTS}, got {test!r}")
        self.args = (np.asarray(zeta, float), alpha, A, C, D, Sigma_w, Sigma_y)
        self.test, self.max_steps = test, max_steps
        self.threshold = chi2_value(alpha, 2 if test == "position" else 4)
        M = C @ A - D @ C
        self.linear = bool(np.allclose(M[2:], 0.0))
        if self.linear:
            K = gain(np.eye(A.shape[0]), np.array(False), A, C, D, Sigma_w, Sigma_y)  # any P: constant
            self.F = A - K @ M
            G = np.eye(A.shape[0]) - K @ C
            self.Q1 = G @ Sigma_w @ G.T + K @ Sigma_y @ K.T
            self._F_pow = np.eye(A.shape[0])[None]
            self._Q = np.zeros((1,) + A.shape)
            self._grow(512)

    def _grow(self, length: int) -> None:
        F_pow, Q = list(self._F_pow), list(self._Q)
        while len(F_pow) < length:
            F_pow.append(self.F @ F_pow[-1])
            Q.append(self.F @ Q[-1] @ self.F.T + self.Q1)
        self._F_pow, self._Q = np.array(F_pow), np.array(Q)

    def __call__(self, P_a: np.ndarray) -> np.ndarray:
        """Escape times (steps) for a batch ``(b, 4, 4)`` of covariances at detection."""
        P_a = np.asarray(P_a, dtype=float)
        if not self.linear:
            return escape_time(P_a, *self.args, test=self.test, max_steps=self.max_steps)
        out = np.full(P_a.shape[0], -1, dtype=np.int64)
        todo = np.arange(P_a.shape[0])
        rows = 2 if self.test == "position" else 4  # only the tested block of P_j is needed
        start, chunk = 0, 64
        while todo.size and start <= self.max_steps:
            stop = min(start + chunk, self.max_steps + 1)
            if stop > len(self._F_pow):
                self._grow(max(stop, min(2 * len(self._F_pow), self.max_steps + 1)))
            Fp = self._F_pow[start:stop, :rows]
            P_j = Fp[None] @ P_a[todo, None] @ Fp.mT[None] + self._Q[None, start:stop, :rows, :rows]
            ok = tolerance_statistic(P_j, self.args[0], self.test) < self.threshold
            found = ok.any(axis=1)
            out[todo[found]] = start + ok[found].argmax(axis=1)
            todo = todo[~found]
            start, chunk = stop, 2 * chunk
        out[todo] = self.max_steps
        return out
