"""The checks every setting goes through: each returns the value normalised (Python ``float``,
``int``, ``bool``, ``str``, arrays as numpy or nested tuples) or raises naming the setting and the
value: ``TypeError`` when the value is not of the setting's kind (a string, ``None`` or a bool
where a number goes, strings in an array), ``ValueError`` when it is of the right kind but not
allowed (out of bounds, not finite, not an integer, the wrong shape).

The same checks as rules (:class:`Real`, :class:`Integer`, :class:`Choice`, ...), which a
:class:`Setting` of a settings table names: a rule checks a value and says in words what it allows.
:func:`interval` writes a bound the way both the error messages and the settings reference
(:func:`~uavspoof_env.config.reference.settings_markdown`) show it.
"""

from __future__ import annotations

import numbers
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from uavspoof_env.core.consensus import GRAPHS, is_connected


def show_value(value: Any, limit: int = 80) -> str:
    """``repr`` of a bad value for an error message, cut short (a 1,000-UAV array is long)."""
    r = repr(value)
    return r if len(r) <= limit else r[: limit - 3] + "..."


def interval(low: float, high: float, ends: str = "[]") -> str:
    """``[low, high]`` with the ends of ``ends`` (``"[]"`` both included, ``"(]"`` the low end
    excluded, ...), the numbers in ``%g`` form."""
    return f"{ends[0]}{low:g}, {high:g}{ends[1]}"


def int_interval(low: int, high: int) -> str:
    """``[low, high]`` of an integer setting, the top with thousands separators."""
    return f"[{low}, {high:,}]"


def is_number(v: Any) -> bool:
    """A real Python or numpy number; bools (``True``, ``np.True_``) and ``np.timedelta64`` (an
    integer to numpy) are not numbers here."""
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_, np.timedelta64))


def check_real(name: str, v: Any, low: float, high: float, ends: str = "[]", unit: str = "") -> float:
    """``v`` as a float, checked against ``low``/``high`` (``ends`` as in :func:`~uavspoof_env.config.validation.interval`).
    Compared before conversion, so a huge int is refused, never an ``OverflowError``."""
    if not is_number(v):
        raise TypeError(f"{name}: expected a real number, got {show_value(v)}")
    x = v.item() if isinstance(v, np.generic) else v  # exact; numpy would cast the bounds to float16
    above = x > low if ends[0] == "(" else x >= low
    below = x < high if ends[1] == ")" else x <= high
    if not (above and below):  # NaN fails both
        unit = f" {unit}" if unit else ""
        raise ValueError(f"{name}: must be a number in {interval(low, high, ends)}{unit}, got {show_value(v)}")
    return float(x)


def check_int(name: str, v: Any, low: int, high: int, why: str = "") -> int:
    """``v`` as an int in ``[low, high]`` (``why`` explains the bounds); a non-integral number is
    a ``ValueError``."""
    if not is_number(v):
        raise TypeError(f"{name}: expected an int, got {show_value(v)}")
    if not isinstance(v, numbers.Integral):
        raise ValueError(f"{name}: must be an int, got {show_value(v)}")
    n = int(v)
    if not low <= n <= high:
        raise ValueError(f"{name}: must be an int in {int_interval(low, high)}{why}, got {show_value(v)}")
    return n


def check_bool(name: str, v: Any) -> bool:
    if not isinstance(v, (bool, np.bool_)):
        raise TypeError(f"{name}: expected a bool, got {show_value(v)}")
    return bool(v)


def check_choice(name: str, v: Any, options: tuple[str, ...]) -> str:
    if not isinstance(v, str):
        raise TypeError(f"{name}: expected one of {options}, got {show_value(v)}")
    if v not in options:
        raise ValueError(f"{name}: must be one of {options}, got {v!r}")
    return str(v)


def check_str(name: str, v: Any) -> str:
    if not isinstance(v, str):
        raise TypeError(f"{name}: expected a str, got {show_value(v)}")
    return v


def check_real_array(name: str, value: Any, bound: float | None = None) -> np.ndarray:
    """``value`` as a float array: real numbers only (no strings, bools, objects or complex), finite,
    each within ``[-bound, bound]`` when given."""
    try:
        a = np.asarray(value)
    except (ValueError, TypeError) as err:  # ragged nesting
        raise ValueError(f"{name}: expected an array of numbers, got {show_value(value)} ({err})") from None
    if a.dtype.kind not in "iuf":
        raise TypeError(f"{name}: expected real numbers, got {show_value(value)}")
    a = a.astype(float)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: must be finite, got {show_value(value)}")
    if bound is not None and a.size and np.abs(a).max() > bound:
        raise ValueError(f"{name}: every entry must be within +-{bound:g}, got {show_value(value)}")
    return a


def check_covariance(name: str, value: Any, n: int, low: float, high: float) -> tuple:
    """A covariance given as a diagonal (n,) or a diagonal (n, n) matrix, as nested tuples; each
    variance in ``[low, high]``."""
    a = check_real_array(name, value)
    if a.shape == (n,):
        a = np.diag(a)
    if a.shape != (n, n):
        raise ValueError(f"{name}: expected a diagonal of length {n} or an {n}x{n} matrix, got shape {a.shape}")
    if np.count_nonzero(a - np.diag(np.diag(a))):
        # the on-board filter runs per axis in closed form (core.estimator): no coupling
        raise ValueError(f"{name}: must be diagonal (the filter runs per axis), got {a.tolist()}")
    var = np.diag(a)
    if var.min() < low or var.max() > high:
        kind = "positive definite" if low > 0 else "positive semi-definite"
        raise ValueError(f"{name}: must be {kind}, its variances in {interval(low, high)}, got {var.tolist()}")
    return tuple(map(tuple, a.tolist()))


def check_graph(graph: Any, n: int) -> Any:
    """A graph name, or an ``n x n`` adjacency of numbers or bools as an array (strings are
    refused); its shape, symmetry and entries are checked when the adjacency is built
    (:func:`uavspoof_env.core.consensus.adjacency_matrix`)."""
    if isinstance(graph, str):
        if graph not in GRAPHS:
            raise ValueError(f"graph: must be one of {GRAPHS} or an adjacency matrix, got {graph!r}")
        return graph
    try:
        a = np.asarray(graph)
    except (ValueError, TypeError):
        a = np.asarray(None)
    if a.dtype.kind not in "biuf":
        raise TypeError(
            f"graph: expected one of {GRAPHS} or a 0/1 adjacency matrix of numbers ({n}x{n}), got {show_value(graph)}"
        )
    return a


def check_connected(adjacency: np.ndarray) -> None:
    """Refuse a disconnected communication graph (consensus cannot bring its parts together)."""
    if len(adjacency) > 1 and not is_connected(adjacency):
        raise ValueError("graph: the communication graph must be connected")


# --- rules: the checks, as a settings table names them ------------------------------------------------
class Rule(Protocol):
    """What a setting may be: ``check`` returns a value normalised or raises naming the setting
    (``cfg`` is the config being made, the settings before this one in its table already checked);
    ``text`` says in words what is allowed, for the settings reference."""

    @property
    def text(self) -> str: ...

    def check(self, s: Setting, v: Any, cfg: Any) -> Any: ...


@dataclass(frozen=True)
class Real:
    """A real number in ``low``/``high`` (``ends`` as in :func:`~uavspoof_env.config.validation.interval`);
    ``None`` too when ``optional``."""

    low: float
    high: float
    ends: str = "[]"
    optional: bool = False

    def check(self, s: Setting, v: Any, cfg: Any = None) -> float | None:
        if v is None and self.optional:
            return None
        return check_real(s.name, v, self.low, self.high, self.ends, s.unit)

    @property
    def text(self) -> str:
        return interval(self.low, self.high, self.ends) + (" or None" if self.optional else "")


@dataclass(frozen=True)
class Integer:
    """An int in ``[low, high]``."""

    low: int
    high: int

    def check(self, s: Setting, v: Any, cfg: Any = None) -> int:
        return check_int(s.name, v, self.low, self.high)

    @property
    def text(self) -> str:
        return int_interval(self.low, self.high)


@dataclass(frozen=True)
class Flag:
    """A bool (Python or numpy)."""

    def check(self, s: Setting, v: Any, cfg: Any = None) -> bool:
        return check_bool(s.name, v)

    text = "True or False"


@dataclass(frozen=True)
class Choice:
    """One of the strings ``options``."""

    options: tuple[str, ...]

    def check(self, s: Setting, v: Any, cfg: Any = None) -> str:
        return check_choice(s.name, v, self.options)

    @property
    def text(self) -> str:
        return " or ".join(f"`{o!r}`" for o in self.options)


@dataclass(frozen=True)
class Text:
    """Any string."""

    def check(self, s: Setting, v: Any, cfg: Any = None) -> str:
        return check_str(s.name, v)

    text = "any string"


@dataclass(frozen=True)
class Paths:
    """Cubic Bezier control points, shape ``(N, 4, 2)``, ``N`` in ``[1, max_agents]``, every
    coordinate within ``+-bound``."""

    bound: float
    max_agents: int

    def check(self, s: Setting, v: Any, cfg: Any = None) -> tuple:
        ctrl = check_real_array(s.name, v, self.bound)
        if ctrl.ndim != 3 or ctrl.shape[1:] != (4, 2) or not 1 <= ctrl.shape[0] <= self.max_agents:
            raise ValueError(f"{s.name}: expected shape (N, 4, 2) with N in [1, {self.max_agents:,}], got {ctrl.shape}")
        return tuple(tuple(map(tuple, c)) for c in ctrl.tolist())

    @property
    def text(self) -> str:
        return (
            f"N in {int_interval(1, self.max_agents)} paths of 4 points, each coordinate in {interval(-self.bound, self.bound)}"
        )


@dataclass(frozen=True)
class Point:
    """Two numbers, each within ``+-bound``."""

    bound: float

    def check(self, s: Setting, v: Any, cfg: Any = None) -> tuple:
        a = check_real_array(s.name, v, self.bound)
        if a.shape != (2,):
            raise ValueError(f"{s.name}: expected 2 numbers, got {show_value(v)}")
        return tuple(a.tolist())

    @property
    def text(self) -> str:
        return f"2 numbers, each in {interval(-self.bound, self.bound)}"


@dataclass(frozen=True)
class Waypoints:
    """Up to ``max_points`` rows ``(t, x, y)``: times in s, strictly increasing and above 0, at most
    ``time_bound``; coordinates within ``+-bound``. Stored as a tuple of 3-tuples."""

    bound: float
    time_bound: float
    max_points: int

    def check(self, s: Setting, v: Any, cfg: Any = None) -> tuple:
        a = check_real_array(s.name, v, max(self.bound, self.time_bound))
        if a.size == 0:
            return ()
        if a.ndim != 2 or a.shape[1] != 3 or not 1 <= len(a) <= self.max_points:
            raise ValueError(f"{s.name}: expected up to {self.max_points} rows (t, x, y), got {show_value(v)}")
        t = a[:, 0]
        if t[0] <= 0 or np.any(np.diff(t) <= 0) or t[-1] > self.time_bound or np.abs(a[:, 1:]).max() > self.bound:
            raise ValueError(
                f"{s.name}: times must rise strictly from above 0 s to at most {self.time_bound:g} s, coordinates within "
                f"{interval(-self.bound, self.bound)} m, got {show_value(v)}"
            )
        if s.name == "attacker_waypoints" and any(cfg.attacker_velocity):  # a spoofer entry checks its own
            raise ValueError(f"{s.name}: a route needs attacker_velocity (0, 0), got {cfg.attacker_velocity}")
        return tuple(map(tuple, a.tolist()))

    @property
    def text(self) -> str:
        return f"up to {self.max_points} rows (t, x, y): t rising from above 0 s, each coordinate in {interval(-self.bound, self.bound)}"


@dataclass(frozen=True)
class Tolerance:
    """The escape-time test's tolerable error: one positive number a tested state, at most
    ``bound``; 2 for ``escape_test="position"``, 4 for ``"full"`` (checked after ``escape_test``)."""

    bound: float

    def check(self, s: Setting, v: Any, cfg: Any) -> tuple:
        zeta = check_real_array(s.name, v, self.bound)
        want = 2 if cfg.escape_test == "position" else 4
        if zeta.shape != (want,) or not np.all(zeta > 0):
            raise ValueError(
                f"{s.name}: expected {want} positive numbers for escape_test={cfg.escape_test!r}, got {show_value(v)}"
            )
        return tuple(zeta.tolist())

    @property
    def text(self) -> str:
        return f"2 numbers (`escape_test='position'`) or 4 (`'full'`), each in {interval(0.0, self.bound, '(]')}"


@dataclass(frozen=True)
class Covariance:
    """A diagonal covariance of ``n`` variances in ``[low, high]``: the diagonal, or the ``n x n``
    matrix (the on-board filter runs per axis, so no off-diagonal entries)."""

    n: int
    low: float
    high: float

    def check(self, s: Setting, v: Any, cfg: Any = None) -> tuple:
        return check_covariance(s.name, v, self.n, self.low, self.high)

    @property
    def text(self) -> str:
        return f"{self.n} variances in {interval(self.low, self.high)} (a diagonal, or a diagonal {self.n}x{self.n} matrix)"


@dataclass(frozen=True)
class Graph:
    """A graph name, or a symmetric 0/1 ``N x N`` adjacency with a zero diagonal; connected
    (checked after ``control_points``, which give ``N``)."""

    def check(self, s: Setting, v: Any, cfg: Any) -> Any:
        graph = check_graph(v, cfg.num_agents)
        object.__setattr__(cfg, "graph", graph)  # cfg.adjacency (computed once) reads it
        adj = cfg.adjacency
        check_connected(adj)
        return graph if isinstance(graph, str) else tuple(map(tuple, adj.astype(int).tolist()))

    text = (
        ", ".join(f"`{g!r}`" for g in GRAPHS[:-1])
        + f" or `{GRAPHS[-1]!r}`, or a symmetric 0/1 N x N adjacency with a zero diagonal; connected"
    )


@dataclass(frozen=True)
class Setting:
    """One setting: ``name`` (``reward.<weight>`` for a reward weight), the ``type`` a caller
    passes, its ``default``, the ``rule`` its values obey, its ``unit`` (empty when it has none; a
    real setting's unit is also in its error message) and what it means (``doc``);
    ``default_text`` shows a default too long to print."""

    name: str
    type: str
    default: Any
    rule: Rule
    unit: str
    doc: str
    default_text: str = ""

    @property
    def field(self) -> str:
        """The dataclass field: the name without ``reward.``."""
        return self.name.rpartition(".")[2]

    def check(self, value: Any, cfg: Any = None) -> Any:
        """``value`` normalised, or ``TypeError``/``ValueError`` naming the setting."""
        return self.rule.check(self, value, cfg)


def _kind(value: Any) -> str:
    return f"{type(value).__name__} {show_value(value)}"


def check_seed(seed: Any, name: str = "seed") -> int | None:
    """A reset seed: None, or an int >= 0 (numpy's ints too). A bool is refused (``True`` is not
    meant as seed 1), and the message says ``name``, which numpy's does not."""
    if seed is None:
        return None
    if isinstance(seed, (bool, np.bool_)):
        raise TypeError(f"{name}: expected an int >= 0 or None, got {seed!r} (a bool is not a seed)")
    if not isinstance(seed, (int, np.integer)):
        raise TypeError(f"{name}: expected an int >= 0 or None, got {_kind(seed)}")
    if seed < 0:
        raise ValueError(f"{name}: expected an int >= 0 or None, got {seed}")
    return int(seed)


def check_options(options: Any, known: tuple[str, ...] = ()) -> dict:
    """Reset options: None or a dict (else ``TypeError``). A key outside ``known`` (none here) is
    ignored with a warning naming it, not refused: PettingZoo's API test passes one to check that
    ``reset`` takes ``options``, and a misspelt option is still seen."""
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise TypeError(f"options: expected a dict or None, got {_kind(options)}")
    for key in options:
        if key not in known:
            took = f"takes only {list(known)}" if known else "takes no options"
            warnings.warn(f"options: unknown key {key!r} ignored; reset() {took}", UserWarning, stacklevel=3)
    return dict(options)
