"""Actions: normalised policy outputs to the paper's physical inputs.

Per agent, ``a = [a_x, a_y, a_z]`` in ``[-1, 1]`` (``a_z`` only with ``coordination="policy"``):

- acceleration ``u = u_max * clip(a[:2], -1, 1)``, then scaled into the disk ``||u|| <= u_max``
  (direction kept) by the world's velocity governor, which also keeps ``||v|| <= v_max``;
- coordination input ``z = z_top (clip(a_z, -1, 1) + 1) / 2`` in ``[0, z_top]``, ``z_top = 3 rho``
  by default. :func:`z_to_action` is the inverse, for scripted policies.

With ``coordination="env"`` the action is ``[a_x, a_y]`` and the environment applies the paper's
law Eq. (5) on the on-board estimate. The mapping runs inside the compiled world step
(:mod:`uavspoof_env.sim.kernel`).

Values outside ``[-1, 1]`` are clipped. :func:`as_array` (arrays) and :func:`from_dict`
(PettingZoo dicts) are the gate every env form passes user actions through, before any state
changes: only real numbers are actions (Python or numpy ints and floats, or arrays of
them, a 0-d numpy array or torch tensor counting as its number); booleans, strings, complex,
``datetime64``/``timedelta64``, ``None``, array-likes numpy cannot read (torch tensors that need
grad, of bfloat16 or on the meta device; a raising ``__array__``) and other objects raise
``TypeError``; a wrong shape, a ragged list, a NaN/inf or a number beyond float64 (``10**400``)
raises ``ValueError``. Every message names the agent (and world) or says ``actions``, and says
what was expected. Booleans are refused although Gymnasium's ``Box.contains`` admits them: a
mask passed where an action belongs is a bug, not a command.
"""

from __future__ import annotations

import reprlib
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numba.extending import register_jitable

from uavspoof_env.config import is_number


def action_dim(coordination: str) -> int:
    """A UAV's action size: ``(u_x, u_y)``, and the coordination input ``z`` where the policy sets it
    (``coordination="policy"``; with ``"env"``, Eq. (5) sets it)."""
    return 3 if coordination == "policy" else 2


class UnknownAgentError(KeyError, ValueError):
    """An agent name the env does not have. A ``KeyError`` (what a dict lookup raises, so
    PettingZoo code that catches it still works) and a ``ValueError`` (bad input), with a readable
    message (a plain ``KeyError`` prints its message quoted)."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


def unknown_agent(agent: Any, agents: Sequence[str]) -> UnknownAgentError:
    return UnknownAgentError(f"{_short(agent)}: unknown agent; the agents are {list(agents)}")


def kernel_ready(a: np.ndarray) -> bool:
    """Whether the step kernel takes the array ``a`` as it is: float32 or float64 in native byte
    order, C-contiguous, aligned and writeable (the types it is compiled for; anything else is
    converted to float64 first, rather than compiling another specialization)."""
    f = a.flags
    return a.dtype.char in "fd" and a.dtype.isnative and f.c_contiguous and f.aligned and f.writeable


def as_array(value: Any, agents: str | Sequence[str], dim: int, shape: tuple[int, ...] | None = None) -> np.ndarray:
    """User actions as a float64 array of real, finite numbers (a float32 array stays float32:
    the world step widens it exactly, and a copy to float64 costs more than the check), or a
    ``TypeError``/``ValueError`` naming the agent and saying what was expected. The result may
    share memory with ``value``.

    ``agents`` one name: ``value`` is that agent's action, shape ``(dim,)``. A list of ``N``
    names: ``value`` has ``shape`` (default ``(N, dim)``) and row ``r`` of its ``(-1, dim)``
    flattening is agent ``agents[r % N]`` of world ``r // N``; so ``shape=(N * dim,)`` is the
    centralised action and ``shape=(n_worlds * N, dim)`` the vector envs' sub-environments.
    """
    names: Sequence[str]
    if isinstance(agents, str):
        one, names, label = True, (agents,), agents
    else:
        one, names, label = False, agents, "actions"
    if shape is None:
        shape = (dim,) if one else (len(names), dim)
    if type(value) is np.ndarray and value.dtype.char in "efd" and value.shape == shape:
        a = value if kernel_ready(value) else value.astype(np.float64)  # fast path: what policies and SB3 give
    else:
        a = _real(value, shape, names, dim, label)
    if not np.isfinite(a).all():
        _non_finite(a, names, dim)
    return a


def from_dict(actions: Any, agents: Sequence[str], dim: int) -> np.ndarray:
    """A PettingZoo action dict ``{agent: action}`` with exactly the keys ``agents``, as a
    float64 ``(len(agents), dim)`` array in their order; errors as :func:`as_array`."""
    if type(actions) is not dict and not isinstance(actions, Mapping):
        raise TypeError(
            f"actions: expected a dict {{agent: action of {dim} real numbers}} for {list(agents)}, got {describe(actions)}"
        )
    try:
        rows = [actions[agent] for agent in agents]
    except KeyError:
        rows = None
    if rows is None or len(actions) != len(agents):
        missing = [agent for agent in agents if agent not in actions]
        if missing:
            raise ValueError(f"{missing[0]}: no action given (actions for {sorted(map(str, actions))})")
        raise unknown_agent(next(k for k in actions if k not in agents), agents)
    for r in rows:  # fast path: float arrays of the right shape (what policies give)
        if type(r) is not np.ndarray or r.dtype.char not in "efd" or r.shape != (dim,):
            a = np.array([_real(r, (dim,), (agent,), dim, agent) for agent, r in zip(agents, rows)])
            break
    else:
        a = np.array(rows, dtype=np.float64)
    if not np.isfinite(a).all():
        _non_finite(a, agents, dim)
    return a


def _real(value: Any, shape: tuple[int, ...], agents: Sequence[str], dim: int, label: str) -> np.ndarray:
    """``value`` as a float64 array of ``shape``, refusing anything that is not real numbers."""
    expected = f"real numbers of shape {shape}"
    if isinstance(value, (list, tuple)):
        try:
            a = np.array(value, dtype=object)
        except Exception as err:
            j, entry = _unreadable_entry(value)
            if j < 0 and isinstance(err, ValueError):  # nested sequences numpy cannot lay out
                raise ValueError(f"{label}: expected {expected}, got a ragged sequence") from None
            size = int(np.prod(shape))  # an entry numpy cannot read (its __array__ raised): name its agent
            raise _unreadable(_where(j, agents, dim, size) if 0 <= j < size else label, expected, entry, err) from err
    elif isinstance(value, np.ndarray) or (hasattr(value, "__array__") and not isinstance(value, np.generic)):
        try:
            a = np.asarray(value)
        except Exception as err:  # a torch tensor needing grad, of bfloat16 or on the meta device; a broken __array__
            raise _unreadable(label, expected, value, err) from err
        if a.dtype.kind not in "fiuO":
            raise TypeError(f"{label}: expected {expected}, got an array of dtype {a.dtype}")
    elif _is_real(value):
        raise ValueError(f"{label}: expected {expected}, got the single number {_short(value)}")
    else:
        raise TypeError(f"{label}: expected {expected}, got {describe(value)}")
    if a.shape != shape:
        ragged = a.dtype.kind == "O" and any(isinstance(e, (list, tuple, np.ndarray)) for e in a.reshape(-1))
        raise ValueError(f"{label}: expected {expected}, got {'a ragged sequence' if ragged else f'shape {a.shape}'}")
    flat = a.reshape(-1)
    if a.dtype.kind == "O":  # objects: look at every element
        bad = [j for j, e in enumerate(flat) if not _is_real(e)]
        if bad:
            a = a.copy()  # 0-d array-likes (torch scalars) replaced by their numbers; the caller's array as given
            flat = a.reshape(-1)
        for j in bad:
            e, where = flat[j], _where(j, agents, dim, flat.size)
            x = _zero_d_number(e, where, expected)
            if x is None:
                raise TypeError(f"{where}: expected {expected}, got {describe(e)} in it")
            flat[j] = x
    try:
        with np.errstate(over="raise"):  # long double beyond float64: an error, not a warning and inf
            return a.astype(np.float64, copy=False)
    except (OverflowError, FloatingPointError):  # e.g. the Python int 10**400
        j = next(j for j, e in enumerate(flat) if _beyond_float64(e))
        raise ValueError(f"{_where(j, agents, dim, flat.size)}: {_short(flat[j])} is beyond the float64 range") from None


def _non_finite(a: np.ndarray, agents: Sequence[str], dim: int) -> None:
    j = int(np.argmin(np.isfinite(a).reshape(-1)))
    row = a.reshape(-1, dim)[j // dim]
    raise ValueError(f"{_where(j, agents, dim, a.size)}: action must be finite, got {row.tolist()}")


def _is_real(e: Any) -> bool:
    """A real number (:func:`uavspoof_env.config.is_number`: not a bool or timedelta64), or a 0-d array of one."""
    return is_number(e) or (isinstance(e, np.ndarray) and e.ndim == 0 and e.dtype.kind in "fiu")


def _zero_d_number(e: Any, where: str, expected: str) -> Any:
    """The number in ``e`` if it is a 0-d array-like of one (a torch scalar tensor), else None:
    accepted as a 0-d numpy array is."""
    if isinstance(e, np.generic) or not hasattr(e, "__array__"):
        return None
    try:
        x = np.asarray(e)
    except Exception as err:  # a torch scalar needing grad, of bfloat16 or on the meta device
        raise _unreadable(where, expected, e, err) from err
    return x[()] if x.ndim == 0 and x.dtype.kind in "fiu" else None


def _unreadable(where: str, expected: str, value: Any, err: Exception) -> TypeError:
    """The error for an array-like numpy cannot read, with the reason its conversion gave."""
    return TypeError(
        f"{where}: expected {expected}, got {describe(value)}, which numpy cannot read ({type(err).__name__}: {err})"
    )


def _unreadable_entry(value: Any) -> tuple[int, Any]:
    """The flat index and value of the first entry of the nested sequences ``value`` that numpy
    cannot read, counting the entries before it as laid out in the action's shape; ``(-1, value)``
    if every entry reads alone."""
    j, stack = 0, [iter(value)]
    while stack:
        for e in stack[-1]:
            if isinstance(e, (list, tuple)):
                stack.append(iter(e))
                break
            try:
                j += np.asarray(e).size
            except Exception:  # noqa: BLE001  (the entry the whole conversion failed on)
                return j, e
        else:
            stack.pop()
    return -1, value


def _beyond_float64(e: Any) -> bool:
    try:
        return bool(np.isinf(float(e)) and not np.isinf(e))
    except OverflowError:
        return True


def _where(j: int, agents: Sequence[str], dim: int, size: int) -> str:
    """The agent of flat index ``j`` of a ``(..., dim)`` array of ``size`` entries, with its world
    and sub-environment where the array holds several worlds."""
    r, n = j // dim, len(agents)
    return agents[r % n] + (f" (world {r // n}, sub-environment {r})" if size > n * dim else "")


def describe(value: Any) -> str:
    """``None``, or the type and a short repr of ``value``, for error messages."""
    return "None" if value is None else f"{type(value).__name__} {_short(value)}"


def _short(value: Any) -> str:
    return reprlib.repr(value)


@register_jitable
def u_from_action(a, u_max: float):
    """Commanded acceleration component ``u_max clip(a, -1, 1)``; the world's velocity governor
    then scales ``u`` into the disk ``||u|| <= u_max``."""
    return u_max * np.minimum(np.maximum(a, -1.0), 1.0)


@register_jitable
def z_from_action(a_z, z_top: float | np.ndarray):
    """Coordination input ``z = z_top (clip(a_z, -1, 1) + 1) / 2`` in ``[0, z_top]``."""
    return z_top * (np.minimum(np.maximum(a_z, -1.0), 1.0) + 1.0) / 2.0


def z_to_action(z: np.ndarray, z_top: float | np.ndarray) -> np.ndarray:
    """Normalised action component that commands the coordination input ``z`` (clipped to range)."""
    return np.clip(2.0 * np.asarray(z) / z_top - 1.0, -1.0, 1.0)


def u_to_action(u: np.ndarray, u_max: float) -> np.ndarray:
    return np.clip(np.asarray(u) / u_max, -1.0, 1.0)
