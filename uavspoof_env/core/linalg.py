"""Small batched linear algebra: stacks of 2x2/4x4 matrices, shape ``(..., n, n)``.

numpy's batched ``matmul`` against a constant matrix and its batched ``inv``/``solve`` loop over
the stack one tiny matrix at a time; one large GEMM and closed-form 2x2 blocks are much faster
on stacks of a thousand environments (``benchmarks/throughput.py`` measures it).
"""

from __future__ import annotations

import numpy as np


def cmul(X: np.ndarray, M: np.ndarray) -> np.ndarray:
    """``X @ M`` for a constant 2-D ``M``, as one GEMM over the whole stack."""
    if X.ndim <= 2 or X.size < 256:  # small stacks: plain broadcasting matmul is cheaper
        return X @ M
    return (X.reshape(-1, X.shape[-1]) @ M).reshape(X.shape[:-1] + (M.shape[-1],))


def lcmul(M: np.ndarray, X: np.ndarray) -> np.ndarray:
    """``M @ X`` for a constant 2-D ``M``."""
    if X.ndim <= 2 or X.size < 256:
        return M @ X
    return cmul(X.mT, M.T).mT


def sandwich(M: np.ndarray, X: np.ndarray) -> np.ndarray:
    """``M X M'`` for a constant 2-D ``M``."""
    return cmul(lcmul(M, X), M.T)


def inv2(S: np.ndarray) -> np.ndarray:
    """Closed-form inverse of a stack of 2x2 matrices."""
    a, b, c, d = S[..., 0, 0], S[..., 0, 1], S[..., 1, 0], S[..., 1, 1]
    det = a * d - b * c
    out = np.empty_like(S)
    out[..., 0, 0] = d / det
    out[..., 0, 1] = -b / det
    out[..., 1, 0] = -c / det
    out[..., 1, 1] = a / det
    return out


def inv_spd(S: np.ndarray) -> np.ndarray:
    """Inverse of a stack of symmetric positive definite matrices (2x2 and 4x4 in closed form by
    2x2 blocks and the Schur complement; other sizes by ``numpy.linalg.inv``)."""
    n = S.shape[-1]
    if n == 2:
        return inv2(S)
    if n != 4:
        return np.linalg.inv(S)
    a, b, d = S[..., :2, :2], S[..., :2, 2:], S[..., 2:, 2:]
    ai = inv2(a)
    ai_b = ai @ b
    sc_i = inv2(d - b.mT @ ai_b)  # Schur complement of a, SPD
    top_right = -ai_b @ sc_i
    out = np.empty_like(S)
    out[..., :2, :2] = ai - top_right @ ai_b.mT
    out[..., :2, 2:] = top_right
    out[..., 2:, :2] = top_right.mT
    out[..., 2:, 2:] = sc_i
    return out


def quad_inv(v: np.ndarray, S: np.ndarray) -> np.ndarray:
    """``v' S^-1 v`` for stacks of vectors ``(..., n)`` and SPD matrices ``(..., n, n)``."""
    if S.shape[-1] == 2:
        a, b, d = S[..., 0, 0], S[..., 0, 1], S[..., 1, 1]
        x, y = v[..., 0], v[..., 1]
        return (d * x * x - 2.0 * b * x * y + a * y * y) / (a * d - b * b)
    v = np.broadcast_to(v, S.shape[:-1])
    return np.einsum("...i,...i->...", v, np.linalg.solve(S, v[..., None])[..., 0])
