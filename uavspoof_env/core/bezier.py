r"""Cubic Bezier paths ``g_i(s)`` (eq:Bezier curve), their derivatives and arc length.

.. math::

    g_i(s) = (1-s)^3 P^{(0)}_i + 3(1-s)^2 s P^{(1)}_i + 3(1-s)s^2 P^{(2)}_i + s^3 P^{(3)}_i

``ctrl`` has shape ``(..., 4, 2)`` (the four control points ``P^{(j)}``), ``s`` shape ``(...)``.
"""

from __future__ import annotations

import numpy as np

_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(32)


def point(ctrl: np.ndarray, s: np.ndarray) -> np.ndarray:
    """``g(s)`` (eq:Bezier curve)."""
    s = np.asarray(s, dtype=float)[..., None]
    t = 1.0 - s
    return t**3 * ctrl[..., 0, :] + 3.0 * t**2 * s * ctrl[..., 1, :] + 3.0 * t * s**2 * ctrl[..., 2, :] + s**3 * ctrl[..., 3, :]


def derivative(ctrl: np.ndarray, s: np.ndarray) -> np.ndarray:
    """``dg/ds = 3[(1-s)^2 (P1-P0) + 2(1-s)s (P2-P1) + s^2 (P3-P2)]``."""
    s = np.asarray(s, dtype=float)[..., None]
    t = 1.0 - s
    d = np.diff(ctrl, axis=-2)
    return 3.0 * (t**2 * d[..., 0, :] + 2.0 * t * s * d[..., 1, :] + s**2 * d[..., 2, :])


def second_derivative(ctrl: np.ndarray, s: np.ndarray) -> np.ndarray:
    """``d^2g/ds^2 = 6[(1-s)(P2 - 2P1 + P0) + s(P3 - 2P2 + P1)]``."""
    s = np.asarray(s, dtype=float)[..., None]
    dd = np.diff(ctrl, n=2, axis=-2)
    return 6.0 * ((1.0 - s) * dd[..., 0, :] + s * dd[..., 1, :])


def arc_length(ctrl: np.ndarray, s0: float | np.ndarray = 0.0, s1: float | np.ndarray = 1.0) -> np.ndarray:
    """Arc length ``int_{s0}^{s1} ||g'(s)|| ds`` by 32-point Gauss-Legendre quadrature."""
    s0 = np.asarray(s0, dtype=float)
    s1 = np.asarray(s1, dtype=float)
    half = 0.5 * (s1 - s0)
    nodes = (0.5 * (s1 + s0))[..., None] + half[..., None] * _GL_NODES  # (..., 32)
    speed = np.linalg.norm(derivative(ctrl[..., None, :, :], nodes), axis=-1)
    return half * np.sum(speed * _GL_WEIGHTS, axis=-1)
