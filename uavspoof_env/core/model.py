r"""Double-integrator UAV and its sensors, Eq. (1) and Sec. "Single UAV Model".

.. math::

    x_{k+1} = A x_k + B u_k + w_k, \quad
    y^G_k = C^G x_k + d_k + v^G_k, \quad
    y^I_k = C^I (x_k - x_{k-1}) + v^I_k

Notation

======  =========  =========  ======
symbol  code       shape      unit
======  =========  =========  ======
x_k     ``x``      (..., 4)   m, m/s  ([r^x, r^y, v^x, v^y])
u_k     ``u``      (..., 2)   m/s^2
y^G_k   ``y_G``    (..., 2)   m
y^I_k   ``y_I``    (..., 2)   m/s (velocity difference over one step)
A, B    ``A, B``   4x4, 4x2
C^G     ``C_G``    2x4
C^I     ``C_I``    2x4
C       ``C``      4x4        stacked [C^G; C^I]
D       ``D``      4x4        blockdiag(0, I) on the stacked measurement space
======  =========  =========  ======

The ``axis_*`` functions are the same equations per axis, on scalars (what the compiled world
step runs, :mod:`uavspoof_env.sim.kernel`) or elementwise on arrays; the matrix functions are the
general form they are tested against. Functions marked ``register_jitable`` are plain Python when
called from Python and are compiled into the step kernel when called from it.
"""

from __future__ import annotations

import numpy as np
from numba.extending import register_jitable

from uavspoof_env.core.linalg import cmul


def system_matrices(dt: float) -> dict[str, np.ndarray]:
    """Return ``A, B, C_G, C_I, C, D`` of the discretised double integrator (Sec. Simulation).

    The paper prints them for ``dt = 0.1``; ``B`` has no ``dt^2/2`` position term, as printed.
    """
    A = np.eye(4)
    A[0, 2] = A[1, 3] = dt
    B = np.zeros((4, 2))
    B[2, 0] = B[3, 1] = dt
    C_G = np.hstack([np.eye(2), np.zeros((2, 2))])
    C_I = np.hstack([np.zeros((2, 2)), np.eye(2)])
    C = np.vstack([C_G, C_I])
    D = np.zeros((4, 4))
    D[2:, 2:] = np.eye(2)  # D = [[0, 0], [0, I]]: the IMU sees x_k - x_{k-1}
    return {"A": A, "B": B, "C_G": C_G, "C_I": C_I, "C": C, "D": D}


@register_jitable
def axis_plant_step(r, v, u, w_r, w_v, dt: float):
    """``x_{k+1} = A x_k + B u_k + w_k`` (Eq. (1a)) per axis: ``(r + dt v + w_r, v + dt u + w_v)``."""
    return r + dt * v + w_r, v + dt * u + w_v


@register_jitable
def axis_gps_measurement(r, d, v_G):
    """``y^G_k = C^G x_k + d_k + v^G_k`` (Eq. (1b)): position plus bias plus noise."""
    return r + d + v_G


@register_jitable
def axis_imu_measurement(v, v_prev, v_I):
    """``y^I_k = C^I (x_k - x_{k-1}) + v^I_k`` (Eq. (1c)): velocity change plus noise."""
    return v - v_prev + v_I


@register_jitable
def clip_norm_xy(x: float, y: float, bound: float):
    """``(x, y)`` scaled into the disk ``||(x, y)|| <= bound``, direction kept (exactly unchanged
    inside the disk): ``(x, y) * bound / max(||(x, y)||, bound)``. Scalars; :func:`clip_norm` for arrays.

    The square root only near or past the bound: ``x^2 + y^2 <= bound^2`` (both rounded) implies
    ``sqrt(x^2 + y^2) <= bound`` exactly, since the rounded ``sqrt(bound * bound)`` is ``bound``
    and the rounded square root is monotone. Exact (the same as taking the root first) for
    bounds in [1e-150, 1e150], whose squares neither underflow nor overflow (the settings bound
    ``u_max`` and ``v_max`` to [1e-6, 1e3]); an overflowing ``x^2 + y^2`` takes the root path, as
    before. The step's kernel saves 7-9 % with it, bit for bit the same."""
    q = x * x + y * y
    if q > bound * bound or q == np.inf:
        n = np.sqrt(q)
        if n > bound:  # the division only where the bound acts (inside, bound / bound = 1 exactly)
            scale = bound / n
            return x * scale, y * scale
    return x, y


def norm(v: np.ndarray, axis: int = -1) -> np.ndarray:
    """Euclidean norm over ``axis`` (for the offline tools and policies)."""
    return np.sqrt(np.sum(v * v, axis=axis))


def clip_norm(v: np.ndarray, bound: float) -> np.ndarray:
    """Stacks of 2-vectors ``(..., 2)`` scaled into the disk ``||v|| <= bound``: :func:`clip_norm_xy`
    elementwise (``bound / max(||v||, bound)`` is exactly 1 inside the disk)."""
    v = np.asarray(v, dtype=float)
    n = np.sqrt(v[..., 0] * v[..., 0] + v[..., 1] * v[..., 1])
    return v * (bound / np.maximum(n, bound))[..., None]


@register_jitable
def velocity_governor(v_x, v_y, u_x, u_y, dt: float, v_max: float, u_max: float):
    """Acceleration actually applied so that ``||v + dt u|| <= v_max`` and ``||u|| <= u_max``.

    The paper states the bounds ``||v|| <= 5``, ``||u|| <= 2`` as constraints; on the plant they
    are the flight controller's limits. Projecting ``v + dt u`` on the speed ball is
    non-expansive, so the applied acceleration never exceeds the commanded one (the last clip
    only acts when process noise has pushed ``||v||`` past ``v_max``). Components in, ``(u_x, u_y)`` out.
    """
    u_x, u_y = clip_norm_xy(u_x, u_y, u_max)
    n_x, n_y = clip_norm_xy(v_x + dt * u_x, v_y + dt * u_y, v_max)
    return clip_norm_xy((n_x - v_x) / dt, (n_y - v_y) / dt, u_max)


def velocity_governor_rows(v: np.ndarray, u: np.ndarray, dt: float, v_max: float, u_max: float) -> np.ndarray:
    """:func:`velocity_governor` on stacks of 2-vectors ``(..., 2)`` (velocities ``v``, commands
    ``u``), for policies that simulate many candidate commands at once."""
    u = clip_norm(u, u_max)
    return clip_norm((clip_norm(v + dt * u, v_max) - v) / dt, u_max)


def plant_step(x: np.ndarray, u: np.ndarray, w: np.ndarray, A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``x_{k+1} = A x_k + B u_k + w_k`` (Eq. (1a))."""
    return cmul(x, A.T) + cmul(u, B.T) + w


def gps_measurement(x: np.ndarray, d: np.ndarray, v_G: np.ndarray, C_G: np.ndarray) -> np.ndarray:
    """``y^G_k = C^G x_k + d_k + v^G_k`` (Eq. (1b))."""
    return cmul(x, C_G.T) + d + v_G


def imu_measurement(x: np.ndarray, x_prev: np.ndarray, v_I: np.ndarray, C_I: np.ndarray) -> np.ndarray:
    """``y^I_k = C^I (x_k - x_{k-1}) + v^I_k`` (Eq. (1c))."""
    return cmul(x - x_prev, C_I.T) + v_I
