r"""Coordination state and consensus law: Eq. (4) and Eq. (5).

.. math::

    s_{i,k+1} &= s_{i,k} + z_{i,k} \\
    z_{i,k} &= \max\Big\{-k_e\|g_i(s_{i,k}) - x_{i,k}\| - k_s\sum_{j\in\mathcal N(i)}(s_{i,k}-s_{j,k})
               + \rho + \mathbb 1_{\text{attacked}}\hat z_{i,k},\ 0\Big\},
    \quad \hat z_{i,k} = k_e\|g_i(s_{i,k}) - x_{i,k}\|

``x_{i,k}`` in the tracking error is the position the UAV has: its on-board estimate. ``s`` is
kept in ``[0, 1]`` (the paper's domain of ``g_i``), so the virtual target stops at the goal.

==========  ==============  ========  =========================
symbol      code            shape     meaning
==========  ==============  ========  =========================
s_{i,k}     ``s``           (..., N)  coordination state
z_{i,k}     ``z``           (..., N)  coordination input >= 0
a_ij        ``adjacency``   (N, N)    communication graph
\rho        ``rho``         scalar    reference rate per step
k_e, k_s    ``k_e, k_s``    scalar    coordination gains
==========  ==============  ========  =========================
"""

from __future__ import annotations

import numpy as np
from numba.extending import register_jitable

from uavspoof_env.core.spoofer import in_zone

GRAPHS = ("complete", "ring", "line")


def adjacency_matrix(graph: str | np.ndarray, n: int) -> np.ndarray:
    """Symmetric 0/1 adjacency of an undirected graph without self-loops."""
    if isinstance(graph, str):
        if graph == "complete":
            a = np.ones((n, n)) - np.eye(n)
        elif graph in ("ring", "line"):
            a = np.zeros((n, n))
            idx = np.arange(n - 1)
            a[idx, idx + 1] = a[idx + 1, idx] = 1.0
            if graph == "ring" and n > 2:
                a[0, n - 1] = a[n - 1, 0] = 1.0
        else:
            raise ValueError(f"graph must be one of {GRAPHS} or an adjacency matrix, got {graph!r}")
        return a
    a = np.asarray(graph, dtype=float)
    if a.shape != (n, n):
        raise ValueError(f"graph: adjacency matrix must have shape ({n}, {n}), got {a.shape}")
    if not np.array_equal(a, a.T) or np.any(np.diag(a) != 0) or not np.all(np.isin(a, (0.0, 1.0))):
        raise ValueError("graph: adjacency matrix must be symmetric 0/1 with a zero diagonal")
    return a


def is_connected(adjacency: np.ndarray) -> bool:
    """Whether the undirected graph is connected (breadth-first search)."""
    n = adjacency.shape[0]
    seen = np.zeros(n, dtype=bool)
    frontier = np.zeros(n, dtype=bool)
    frontier[0] = True
    while frontier.any():
        seen |= frontier
        frontier = (adjacency[frontier].sum(axis=0) > 0) & ~seen
    return bool(seen.all())


def disagreement(s: np.ndarray, adjacency: np.ndarray, degree: np.ndarray | None = None) -> np.ndarray:
    """``sum_{j in N(i)} (s_i - s_j)`` for every agent (last axis), from the dense adjacency: the
    definition, and the oracle of :func:`neighbour_disagreement`."""
    if degree is None:
        degree = adjacency.sum(axis=-1)
    return s * degree - s @ adjacency.T


def neighbour_lists(adjacency: np.ndarray) -> np.ndarray:
    """Neighbours of each agent in index order, ``(N, max_degree)`` int64 padded with -1."""
    adjacency = np.asarray(adjacency)
    degree = (adjacency != 0).sum(axis=1)
    out = np.full((adjacency.shape[0], max(int(degree.max(initial=0)), 0)), -1, dtype=np.int64)
    for i in range(adjacency.shape[0]):
        nbrs = np.flatnonzero(adjacency[i])
        out[i, : nbrs.size] = nbrs
    return out


@register_jitable
def neighbour_disagreement(s_i, neighbour_sum, degree):
    """``sum_{j in N(i)} (s_i - s_j)`` written ``|N(i)| s_i - sum_{j in N(i)} s_j``, from the sum of
    the neighbours' states over the neighbour list (a row of :func:`neighbour_lists`): O(degree)
    per agent, not O(N). :func:`disagreement` is the dense form."""
    return s_i * degree - neighbour_sum


@register_jitable
def coordination_input(tracking_error, disagreement, attacked, rho, k_e: float | np.ndarray, k_s: float | np.ndarray):
    """``z_{i,k}`` of Eq. (5) (scalars, or arrays over agents).

    ``tracking_error = ||g_i(s_i) - x_i||``; ``disagreement = sum_{j in N(i)} (s_i - s_j)`` (what
    agent ``i`` computes from its neighbours' states); ``attacked`` the indicator
    :func:`attacked_indicator`.
    """
    z_hat = k_e * tracking_error  # lets the target move on while the attacked UAV detours
    raw = -k_e * tracking_error - k_s * disagreement + rho + attacked * z_hat
    return np.maximum(raw, 0.0)


@register_jitable
def coordination_step(s, z):
    """``s_{k+1} = s_k + z_k`` (Eq. (4)), kept in ``[0, 1]``."""
    return np.minimum(s + z, 1.0)


@register_jitable
def attacked_indicator(alarm, attacker_known, target_x, target_y, x_a, y_a, r_effect):
    """``1_attacked`` of Eq. (5): the alarm is up, or the UAV knows the zone and its
    virtual target is inside it, so the UAV must detour and the target moves on
    (docs/decisions.md#after-the-escape)."""
    return alarm | (attacker_known & in_zone(target_x, target_y, x_a, y_a, r_effect))
