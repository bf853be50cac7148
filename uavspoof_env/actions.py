"""Actions: normalised policy outputs to the paper's physical inputs.

Per agent, ``a = [a_x, a_y, a_z]`` in ``[-1, 1]`` (``a_z`` only with ``coordination="policy"``):

- acceleration ``u = u_max * clip(a[:2], -1, 1)``, then scaled into the disk ``||u|| <= u_max``
  (direction kept) by the world's velocity governor, which also keeps ``||v|| <= v_max``;
- coordination input ``z = z_top (clip(a_z, -1, 1) + 1) / 2`` in ``[0, z_top]``, ``z_top = 3 rho``
  by default. :func:`z_to_action` is the inverse, for scripted policies.

With ``coordination="env"`` the action is ``[a_x, a_y]`` and the environment applies the paper's
law ``eq rb control`` on the on-board estimate. The mapping runs inside the compiled world step
(:mod:`uavspoof_env.kernel`).

Values outside ``[-1, 1]`` are clipped; a NaN or infinite value, or a wrong shape, raises
``ValueError`` naming the agent.
"""

from __future__ import annotations

import numpy as np
from numba.extending import register_jitable


def action_dim(coordination: str) -> int:
    return 3 if coordination == "policy" else 2


def validate(actions: np.ndarray, agents: list[str], dim: int) -> None:
    """Raise ``ValueError`` naming the first agent whose action has a wrong shape or a NaN/inf."""
    if actions.shape[-1] != dim:
        raise ValueError(f"action: expected shape ({dim},) per agent, got {actions.shape[-1:]}")
    from uavspoof_env.kernel import first_non_finite  # compiled; imported late (the kernel imports this module)

    flat = first_non_finite(actions)
    if flat >= 0:
        idx = np.unravel_index(flat, actions.shape)[:-1]
        agent = agents[idx[-1]] + (f" (world {idx[0]})" if len(idx) > 1 else "")
        raise ValueError(f"{agent}: action must be finite, got {actions[idx].tolist()}")


@register_jitable
def u_from_action(a, u_max: float):
    """Commanded acceleration component ``u_max clip(a, -1, 1)``; the world's velocity governor
    then scales ``u`` into the disk ``||u|| <= u_max``."""
    return u_max * np.minimum(np.maximum(a, -1.0), 1.0)


@register_jitable
def z_from_action(a_z, z_top: float):
    """Coordination input ``z = z_top (clip(a_z, -1, 1) + 1) / 2`` in ``[0, z_top]``."""
    return z_top * (np.minimum(np.maximum(a_z, -1.0), 1.0) + 1.0) / 2.0


def z_to_action(z: np.ndarray, z_top: float) -> np.ndarray:
    """Normalised action component that commands the coordination input ``z`` (clipped to range)."""
    return np.clip(2.0 * np.asarray(z) / z_top - 1.0, -1.0, 1.0)


def u_to_action(u: np.ndarray, u_max: float) -> np.ndarray:
    return np.clip(np.asarray(u) / u_max, -1.0, 1.0)
