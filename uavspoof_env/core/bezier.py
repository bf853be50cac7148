r"""Cubic Bezier paths ``g_i(s)`` (Eq. (15)), their derivatives and arc length.

.. math::

    g_i(s) = (1-s)^3 P^{(0)}_i + 3(1-s)^2 s P^{(1)}_i + 3(1-s)s^2 P^{(2)}_i + s^3 P^{(3)}_i

``ctrl`` has shape ``(..., 4, 2)`` (the four control points ``P^{(j)}``), ``s`` shape ``(...)``.
"""

from __future__ import annotations

import numpy as np
from numba.extending import register_jitable

_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(32)


def power_basis(ctrl: np.ndarray) -> np.ndarray:
    """Coefficients ``c_0..c_3`` (shape ``(..., 4, 2)``) of ``g(s) = sum_j c_j s^j``, the Bernstein
    form of Eq. (15) expanded: ``c_0 = P0, c_1 = 3(P1-P0), c_2 = 3(P0-2P1+P2),
    c_3 = P3-3P2+3P1-P0``. A simulation that evaluates the same paths every step keeps these."""
    P0, P1, P2, P3 = (ctrl[..., j, :] for j in range(4))
    return np.stack([P0, 3.0 * (P1 - P0), 3.0 * (P0 - 2.0 * P1 + P2), P3 - 3.0 * P2 + 3.0 * P1 - P0], axis=-2)


@register_jitable
def horner(c, s):
    """``c_0 + c_1 s + c_2 s^2 + c_3 s^3`` for coefficients ``c`` (any sequence of 4 arrays that
    broadcast with ``s``: arrays, or the compiled step's tuple of one path axis)."""
    return c[0] + s * (c[1] + s * (c[2] + s * c[3]))


@register_jitable
def horner_derivative(c, s):
    """``c_1 + 2 c_2 s + 3 c_3 s^2``."""
    return c[1] + s * (2.0 * c[2] + s * (3.0 * c[3]))


def point_from_basis(coef: np.ndarray, s: float | np.ndarray) -> np.ndarray:
    """``g(s)`` from :func:`power_basis` coefficients ``(..., 4, 2)``."""
    return horner(np.moveaxis(coef, -2, 0), np.asarray(s, dtype=float)[..., None])


def derivative_from_basis(coef: np.ndarray, s: float | np.ndarray) -> np.ndarray:
    """``dg/ds`` from :func:`power_basis` coefficients ``(..., 4, 2)``."""
    return horner_derivative(np.moveaxis(coef, -2, 0), np.asarray(s, dtype=float)[..., None])


def point(ctrl: np.ndarray, s: float | np.ndarray) -> np.ndarray:
    """``g(s)`` (Eq. (15))."""
    return point_from_basis(power_basis(np.asarray(ctrl, dtype=float)), s)


def derivative(ctrl: np.ndarray, s: float | np.ndarray) -> np.ndarray:
    """``dg/ds`` of Eq. (15)."""
    return derivative_from_basis(power_basis(np.asarray(ctrl, dtype=float)), s)


def second_derivative(ctrl: np.ndarray, s: float | np.ndarray) -> np.ndarray:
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
