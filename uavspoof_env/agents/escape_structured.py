"""The escape-structured set-up (docs/learned-policies.md#the-escape-structured-set-up): a learner
that decides what ``bilevel`` decides at a detection, and nothing else.

The action of every UAV is four numbers in ``[-1, 1]`` (:data:`ACTION`; a value outside is clipped,
a non-finite one refused): the escape's margin, whether the escape is held until the estimate is
out (the held escape), the dash's heading offset and the walk round's side. They are mapped by
:class:`EscapeStructure` onto the per-row overrides of :meth:`uavspoof_env.baselines.bilevel.BiLevel.override`,
and set only where the UAV's escape is being decided at that decision (:func:`engaged`: its alarm
is up with a zone known, or ``bilevel`` escaped or held its escape at its last act); everywhere
else the overrides are ``bilevel``'s own, so the flight is ``bilevel``'s. The walk round's side is
asked for while the UAV escapes and taken by the walk round that follows the escape, which keeps
it until its line to its target clears, it passes the target's bearing, or it escapes again. :data:`NEUTRAL` (zeros) sets ``bilevel``'s own values: with it
every flight is ``bilevel``'s, bit for bit.

A decision is taken every ``decision_interval`` control periods, as in every set-up, on the
learning features (:func:`uavspoof_env.learning.features.features`: the zone's position relative
to the UAV, its clearance, the time to the escape deadline, the alarm, the CUSUM and the position
covariance among them) and :data:`EXTRA_NAMES`, what ``bilevel`` knows of the escape
(:func:`escape_features`). A detection inside a decision is flown by ``bilevel``'s own values until
the next decision (at most ``decision_interval - 1`` control periods; ``decision_interval=1``
decides at the detection itself).

:class:`EscapeBatch` is the learning interface of this set-up (the core of its SB3 vector env,
:class:`uavspoof_env.agents.envs.EscapeVecEnv`, and of its BenchMARL env), :class:`EscapeStructuredPolicy`
the trained model under the policy interface (:func:`uavspoof_env.agents.load_policy` returns one).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from uavspoof_env.agents.policy import LearnedPolicy
from uavspoof_env.agents.residual import BaselinePool
from uavspoof_env.learning.batch import LearningBatch
from uavspoof_env.learning.features import DIM, features

SETUP = "escape_structured"
ACTION = ("margin", "hold", "dash_offset", "side")  # the action's components, in order
NEUTRAL = np.zeros(len(ACTION))  # bilevel's own decisions: its flight, bit for bit
EXTRA_NAMES = (
    "armed",  # 1 where this decision's action sets the UAV's escape (engaged), else 0
    "escaping",  # bilevel escaped at its last act
    "held",  # bilevel's escape is held on (the held escape, or the dash after a rolled-back late detection)
    "late",  # flying on the estimate rolled back to the zone entry (a late detection)
    "spread",  # twice the estimate's largest position standard deviation / 10 m (clipped to 10)
    "r_effect",  # the nearest known zone's radius / 100 m (0 until one is known)
    "margin",  # the escape margin in force, (margin - bilevel's) / 30 m
    "hold",  # the hold in force: -1 the paper's handover, 0 bilevel's own, 1 held
    "dash_offset",  # the dash's heading offset in force / (pi / 2)
    "side",  # the walk round's side, of the walk round in progress or asked for: -1 clockwise, 0 bilevel's own, 1 counter-clockwise
)
OBS_DIM = DIM + len(EXTRA_NAMES)


def _number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"escape_structure.{name}: a finite number, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class EscapeStructure:
    """How the action maps onto ``bilevel``'s escape decisions (docs/learned-policies.md#the-escape-structured-set-up).

    ``a_margin`` in ``[-1, 0]`` maps linearly onto ``[margin_low, m]`` and ``[0, 1]`` onto ``[m,
    margin_high]``, ``m`` being ``bilevel``'s margin (10 m), so 0 is ``bilevel``'s; ``a_dash_offset``
    onto ``+-max_dash_offset_deg`` (counter-clockwise positive); ``a_hold`` and ``a_side`` above
    ``band`` are 1 (held; counter-clockwise), below ``-band`` -1 (the paper's handover; clockwise),
    within it 0 (``bilevel``'s own). Each field is checked, naming it and its value."""

    margin_low: float = 5.0  # m: the escape margin at a_margin = -1
    margin_high: float = 40.0  # m: the escape margin at a_margin = +1
    max_dash_offset_deg: float = 60.0  # deg: the dash's heading offset at a_dash_offset = +-1 (at most 90)
    band: float = 1.0 / 3.0  # |a_hold|, |a_side| up to it: bilevel's own

    def __post_init__(self):
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name, _number(f.name, getattr(self, f.name)))
        if not 0.0 <= self.margin_low <= self.margin_high:
            raise ValueError(
                f"escape_structure.margin_low: 0 <= margin_low <= margin_high, got margin_low={self.margin_low!r}, "
                f"margin_high={self.margin_high!r}"
            )
        if not 0.0 <= self.max_dash_offset_deg <= 90.0:
            raise ValueError(f"escape_structure.max_dash_offset_deg: in [0, 90] deg, got {self.max_dash_offset_deg!r}")
        if not 0.0 <= self.band < 1.0:
            raise ValueError(f"escape_structure.band: in [0, 1), got {self.band!r}")

    @classmethod
    def from_settings(cls, settings: Any) -> "EscapeStructure":
        """From a run's ``settings.json`` entry ``escape_structure`` (a dict of fields, or ``None``
        for the defaults); an unknown key or a bad value raises ``ValueError`` naming it."""
        if settings is None:
            return cls()
        if not isinstance(settings, dict):
            raise ValueError(f"escape_structure: a table of {[f.name for f in dataclasses.fields(cls)]}, got {settings!r}")
        names = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(settings) - set(names))
        if unknown:
            raise ValueError(f"escape_structure: unknown setting {unknown[0]!r}; one of {names}")
        return cls(**settings)

    def as_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)

    def check_margin(self, margin: float) -> None:
        """Refuse a structure whose margin range does not hold ``bilevel``'s margin (its neutral value)."""
        if not self.margin_low <= margin <= self.margin_high:
            raise ValueError(
                f"escape_structure.margin_low, margin_high: must hold bilevel's escape margin {margin!r} m (the neutral "
                f"action's), got [{self.margin_low!r}, {self.margin_high!r}]"
            )

    def decode(self, a: np.ndarray, margin: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(margin (R,) m, hold (R,), dash_offset (R,) rad, side (R,))`` of clipped actions ``a (R, 4)``."""
        a_m, a_h, a_o, a_s = (a[:, j] for j in range(len(ACTION)))
        m = np.where(a_m >= 0.0, margin + a_m * (self.margin_high - margin), margin + a_m * (margin - self.margin_low))
        hold = np.where(a_h > self.band, 1, np.where(a_h < -self.band, -1, 0))
        offset = np.clip(a_o * np.deg2rad(self.max_dash_offset_deg), -np.pi / 2, np.pi / 2)
        side = np.where(a_s > self.band, 1, np.where(a_s < -self.band, -1, 0))
        return m, hold, offset, side


def check_action(action: Any, rows: int) -> np.ndarray:
    """The action ``(rows, 4)`` as float64, clipped to ``[-1, 1]``; a wrong shape or a non-finite
    value raises ``ValueError`` naming the row, the component and the value."""
    a = np.asarray(action, dtype=float)
    if a.shape != (rows, len(ACTION)):
        raise ValueError(f"action: one row of {list(ACTION)} per UAV, shape ({rows}, {len(ACTION)}), got shape {a.shape}")
    bad = ~np.isfinite(a)
    if bad.any():
        i, j = (int(v) for v in np.argwhere(bad)[0])
        raise ValueError(f"action: row {i}, {ACTION[j]} (a[{j}]) = {float(a[i, j])!r}: must be finite")
    return np.clip(a, -1.0, 1.0)


def engaged(policy, obs: np.ndarray) -> np.ndarray:
    """The rows ``(R,)`` whose escape is being decided at observation ``obs (R, D)``: the alarm up
    with a zone known, or ``bilevel`` (``policy``, a :class:`~uavspoof_env.baselines.bilevel.BiLevel`)
    escaping or holding its escape at its last act."""
    alarm = policy.field(obs, "alarm")[:, 0] > 0.5
    known = policy.zones(obs)[0].any(axis=1)
    return (alarm & known) | policy.escaping | policy.held


def decide(policy, obs: np.ndarray, action: Any, structure: EscapeStructure) -> np.ndarray:
    """Set ``policy``'s escape overrides from the action ``(R, 4)`` at a decision on ``obs``: where
    :func:`engaged`, the action's margin, hold and dash offset; elsewhere ``bilevel``'s own. The
    walk round's side is asked for while the UAV escapes (``bilevel`` escaped or held its escape at
    its last act) and kept otherwise: ``bilevel`` takes it for the walk round that follows the
    escape (:meth:`uavspoof_env.baselines.bilevel.BiLevel._walk_round`). Returns where it was engaged."""
    a = check_action(action, len(obs))
    armed = engaged(policy, obs)
    escaping = policy.escaping | policy.held
    w = float(policy.weights.margin)
    margin, hold, offset, side = structure.decode(a, w)
    policy.override(
        margin=np.where(armed, margin, w),
        hold=np.where(armed, hold, 0),
        dash_offset=np.where(armed, offset, 0.0),
        side=np.where(escaping, side, policy.side),
    )
    return armed


def escape_features(policy, obs: np.ndarray, structure: EscapeStructure) -> np.ndarray:
    """:data:`EXTRA_NAMES` of every row ``(R, 10)`` float32, from observation ``obs (R, D)`` and
    ``bilevel``'s state after its last act."""
    from uavspoof_env.baselines.bilevel import MAX_DASH_OFFSET, position_std

    obs = np.asarray(obs, dtype=float)
    known, centres, radii = policy.zones(obs)
    rows = np.arange(len(obs))
    gap = np.linalg.norm(centres - policy.field(obs, "x_hat")[:, None, :2], axis=2) - radii
    j = np.argmin(np.where(known, gap, np.inf), axis=1)
    r = np.where(known.any(axis=1), radii[rows, j], 0.0)
    spread = 2.0 * position_std(policy.field(obs, "P"))
    cols = [
        engaged(policy, obs),
        policy.escaping,
        policy.held,
        policy.rollback.active,
        np.clip(spread / 10.0, 0.0, 10.0),
        np.clip(r / 100.0, 0.0, 10.0),
        np.clip((policy.escape_margin - float(policy.weights.margin)) / 30.0, -10.0, 10.0),
        policy.hold_override,
        policy.dash_offset / MAX_DASH_OFFSET,
        np.where(policy.walk_side != 0, policy.walk_side, policy.side),
    ]
    return np.stack([np.asarray(c, dtype=float) for c in cols], axis=1).astype(np.float32)


class EscapePool(BaselinePool):
    """``bilevel`` in every world of a batch, whose escape decisions the learner sets (:func:`decide`)."""

    def __init__(self, venv, structure: EscapeStructure | None = None):
        super().__init__(venv)
        self.structure = structure or EscapeStructure()
        for policy in self.policies:
            self.structure.check_margin(float(policy.weights.margin))

    def decide(self, a: np.ndarray, raw: np.ndarray) -> np.ndarray:
        """Set every world's overrides from the actions ``(E, N, 4)`` at raw observations ``(E, N, D)``;
        where each UAV was engaged ``(E, N)``."""
        return np.stack([decide(p, o.astype(float), ae, self.structure) for p, o, ae in zip(self.policies, raw, a)])

    def features(self, raw: np.ndarray) -> np.ndarray:
        """:func:`escape_features` of every world ``(E, N, 10)``."""
        return np.stack([escape_features(p, o.astype(float), self.structure) for p, o in zip(self.policies, raw)])


class EscapeBatch(LearningBatch):
    """The learning interface of the escape-structured set-up: ``bilevel`` flies every world, the
    learner's action ``(n_worlds * N, 4)`` sets its escape decisions at each decision
    (:func:`decide`), and ``bilevel``'s action is flown unchanged; features
    :data:`OBS_DIM` wide (the learning features, then :data:`EXTRA_NAMES`). ``corrected`` of
    :meth:`step` marks the UAVs engaged at the decision (where the action acted). Arguments as for
    :class:`~uavspoof_env.learning.batch.LearningBatch` (no ``base`` or ``shield``), ``structure``
    an :class:`EscapeStructure`."""

    def __init__(
        self,
        n_worlds: int = 1,
        scenario: Any = "paper",
        scenario_sampler: Any = None,
        seed: int | None = None,
        decision_interval: int = 5,
        reward: Any = None,
        num_threads: int = 1,
        *,
        autoreset: bool = True,
        structure: EscapeStructure | None = None,
        **overrides: Any,
    ):
        if structure is not None and not isinstance(structure, EscapeStructure):
            raise TypeError(f"structure: expected an EscapeStructure, got {structure!r}")
        for key in ("base", "shield"):
            if key in overrides:
                raise ValueError(
                    f"{key}: the escape-structured batch flies bilevel itself, with no shield; got {key}={overrides[key]!r}"
                )
        self.structure = structure or EscapeStructure()
        self._extras: np.ndarray | None = None
        pool = functools.partial(EscapePool, structure=self.structure)
        super().__init__(
            n_worlds,
            scenario,
            scenario_sampler,
            seed,
            decision_interval,
            reward,
            pool,
            num_threads,
            autoreset=autoreset,
            **overrides,
        )
        self.residual = False  # no correction of the acceleration: the action sets the escape decisions
        self.action_dim = len(ACTION)
        self.obs_dim = OBS_DIM

    def _features(self, raw: np.ndarray) -> np.ndarray:
        f = features(raw, self.n_agents, self.config.max_degree)
        self._extras = self.base.features(raw)
        return np.concatenate([f, self._extras], axis=-1)

    def _paper_actions(self, a: np.ndarray, raw: np.ndarray, first: bool) -> np.ndarray:
        if first:  # the decision: bilevel's escape decisions for the decision's control periods
            self._alone = ~self.base.decide(a, raw.reshape(a.shape[0], a.shape[1], -1))
        return self.base.act(raw.reshape(self.num_envs, -1).astype(float)).reshape(a.shape[0], a.shape[1], 3)

    def step(self, actions: Any) -> dict[str, Any]:
        extras = self._extras  # of this decision: the features of a world that ends in it take them
        out = super().step(actions)
        if out["final_features"] is not None:
            assert extras is not None
            ended = np.flatnonzero(out["terminated"] | out["truncated"])
            out["final_features"] = np.concatenate([out["final_features"], extras[ended]], axis=-1)
        return out


class EscapeStructuredPolicy(LearnedPolicy):
    """A trained escape-structured model under the policy interface: ``bilevel`` flies every UAV,
    and every ``decision_interval`` control periods the model's action on the features of
    :class:`EscapeBatch` sets its escape decisions (:func:`decide`), as in training, bit for bit.
    ``armed (R,)``: where the last decision's action was in force."""

    def __init__(self, predict, settings: dict, env=None, path: str = ""):
        self.structure = EscapeStructure.from_settings(settings.get("escape_structure"))
        self.armed: np.ndarray | None = None
        super().__init__(predict, settings, env, path)

    def bind(self, env) -> "EscapeStructuredPolicy":
        from uavspoof_env.baselines.bilevel import BiLevel

        super().bind(env)
        self.base = BiLevel(env)
        self.structure.check_margin(float(self.base.weights.margin))
        self.base.set_missions(self.missions)
        return self

    def act_array(self, obs: np.ndarray) -> np.ndarray:
        assert self.base is not None, "an escape-structured policy flies after bind(env)"
        if self._k % self.decision_interval == 0 or self._held is None:
            x = features(obs.astype(np.float32), len(self.agents), self.config.max_degree)  # the env's own dtype
            x = np.concatenate([x, escape_features(self.base, obs, self.structure)], axis=1)
            self._held = np.clip(self.forward(x.astype(np.float32)), -1.0, 1.0)
            self.armed = decide(self.base, obs, self._held, self.structure)
        self._k += 1
        return self.base.act_array(obs)
