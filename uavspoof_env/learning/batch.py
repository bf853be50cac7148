"""The learning interface over a batch of worlds: the core the vector, TorchRL and BenchMARL
views of :mod:`uavspoof_env.learning` share.

:class:`LearningBatch` steps ``n_worlds`` missions of one :class:`~uavspoof_env.sim.batch.BatchedWorlds`
a decision at a time: each decision holds the learner's action for ``decision_interval`` control
periods (fewer for a world whose episode ends inside it; the other worlds fly on), and returns
:func:`~uavspoof_env.learning.features.features`, the :class:`~uavspoof_env.learning.LearningReward`
averaged over the periods the world flew (plus the arrival bonus), the summed cost, and which
worlds ended. A world that ends is reset at the end of the decision (same-step autoreset, SB3's
convention; its last features are returned apart).

Two action forms:

- **end to end** (``base=None``): ``[a_x, a_y, a_z]``, acceleration as in the paper interface and
  the coordination input ``z = rho (1 + a_z)`` in ``[0, 2 rho]`` of the world's own mission
  (:func:`coordination_action`), so that ``a_z = 0`` runs the virtual target at the reference rate;
  with ``coordination="env"``, ``[a_x, a_y]`` only: the world applies the paper's coordination law
  Eq. (5) on board (the upper level of the bi-level framework), and the learner is the lower level;
- **residual** (``base`` given: an object with ``reset(worlds)`` and ``act(raw_obs) -> actions``,
  the paper interface's actions for every UAV, or a factory ``base(batch)`` of one; the
  project's residual set-up flies the bi-level baseline there): ``[a_x,
  a_y]``, a correction added to the base policy's acceleration at every control period
  (:func:`residual_action`); the base policy's coordination input is kept. The base action at the
  decision is appended to the features. With ``shield=True`` (or ``"clear"``) the base policy also
  reports, after each act, where its safety level is engaged (``guard() -> (n_worlds * N,)``
  bool), and the correction is not added there: the base flies those UAVs alone. With
  ``shield="engaged"`` it is the other way round: the correction is added only there, and the
  base flies alone wherever its safety level is clear.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np

from uavspoof_env.config import ScenarioConfig
from uavspoof_env.learning.features import DIM, features
from uavspoof_env.sim import actions as act
from uavspoof_env.sim.batch import BatchedWorlds, scenario_config

FEATURE_BOUND = 10.0  # features() clips to [-FEATURE_BOUND, FEATURE_BOUND]
Z_TOP_RHOS = 4.0  # the world's z_top, in units of its config's rho: headroom for missions of a larger rho
SHIELDS = (False, True, "clear", "engaged")  # LearningBatch(shield=...): True is "clear"
RESIDUAL_SCALE = 0.3  # the residual correction is at most 30 % of the action range


class BasePolicy(Protocol):
    def reset(self, worlds: np.ndarray) -> None: ...
    def act(self, raw_obs: np.ndarray) -> np.ndarray: ...


def check_decision_interval(value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"decision_interval: must be an int >= 1, got {value!r}")
    return int(value)


def learning_config(scenario: Any, overrides: dict[str, Any]) -> ScenarioConfig:
    """The scenario as the learning interface flies it: ``coordination="policy"`` (the learner
    sets ``z``, the default; ``z_max = Z_TOP_RHOS rho`` unless given) or ``"env"`` (Eq. (5) sets it)."""
    config = scenario_config(scenario, dict(overrides))
    if config.coordination == "policy" and overrides.get("z_max") is None:
        config = scenario_config(config, {"z_max": Z_TOP_RHOS * config.rho})
    return config


def coordination_action(a_z: np.ndarray, rho: np.ndarray | float, z_top: float | np.ndarray) -> np.ndarray:
    """The paper interface's ``a_z`` for the learner's: ``z = rho (1 + clip(a_z))`` in ``[0, 2 rho]``,
    expressed on the world's ``z = z_top (a + 1) / 2`` (:func:`uavspoof_env.sim.actions.z_to_action`)."""
    z = np.asarray(rho) * (1.0 + np.clip(a_z, -1.0, 1.0))
    return act.z_to_action(z, z_top)


def base_features(base: np.ndarray, rho: np.ndarray | float, z_top: float | np.ndarray) -> np.ndarray:
    """A base action ``(..., 3)`` as the residual form's features see it: its acceleration, and
    its coordination input on the learner's scale, ``z / rho - 1`` (clipped to [-1, 1]), which
    does not depend on the world's ``z_top``. float32."""
    out = np.array(base, dtype=float, copy=True)
    z = act.z_from_action(out[..., 2], z_top)
    out[..., 2] = np.clip(z / np.asarray(rho) - 1.0, -1.0, 1.0)
    return out.astype(np.float32)


def residual_action(base: np.ndarray, correction: np.ndarray, guard: np.ndarray | None = None) -> np.ndarray:
    """The base action with a bounded acceleration correction, ``clip(a_base[:2] + RESIDUAL_SCALE
    clip(a))``; the base's coordination input kept. ``(..., 3)`` and ``(..., 2)`` in, ``(..., 3)`` out.
    ``guard`` (``base.shape[:-1]`` bool): where it is set, the base action is returned unchanged."""
    out = np.array(base, dtype=float, copy=True)
    step = RESIDUAL_SCALE * np.clip(correction[..., :2], -1.0, 1.0)
    if guard is not None:
        step = np.where(np.asarray(guard, dtype=bool)[..., None], 0.0, step)
    out[..., :2] = np.clip(out[..., :2] + step, -1.0, 1.0)
    return out


def base_alone(engaged: np.ndarray, shield: str | None) -> np.ndarray | None:
    """Where the base policy flies alone, from where its safety level is ``engaged``: there with
    ``shield="clear"`` (the correction only where it is clear), everywhere else with ``"engaged"``;
    ``None`` (the correction everywhere) without a shield. The ``guard`` of :func:`residual_action`."""
    if shield is None:
        return None
    engaged = np.asarray(engaged, dtype=bool)
    return ~engaged if shield == "engaged" else engaged


def errors(world) -> tuple[np.ndarray, np.ndarray]:
    """``(tracking error ||g - r||, disagreement)`` of every UAV ``(E, N)``, float64 (true state)."""
    g, r = world.g, world.r
    return np.hypot(g[..., 0] - r[..., 0], g[..., 1] - r[..., 1]), world.disagreement.copy()


def period_reward(
    rt,
    world,
    before: tuple[np.ndarray, np.ndarray, np.ndarray],
    late_in_zone: np.ndarray,
    u_max: float,
    after: tuple[np.ndarray, np.ndarray] | None = None,
):
    """:meth:`LearningReward.step_terms` of every UAV ``(E, N)`` for the control period that just
    ran on ``world``, from its float64 state; ``before = (s, tracking error, disagreement)`` before it,
    ``after`` the :func:`errors` after it where the caller has them already."""
    s_prev, track_prev, dis_prev = before
    track, dis = errors(world) if after is None else after
    u = world.u
    return rt.step_terms(
        ds=world.s - s_prev,
        rho=world.rho[:, None],
        track_error=track,
        disagreement=dis,
        late_in_zone=late_in_zone,
        effort=u[..., 0] ** 2 + u[..., 1] ** 2,
        u_max=u_max,
        track_prev=track_prev,
        disagreement_prev=dis_prev,
    )


class LearningBatch:
    """``n_worlds`` missions under the learning interface (module docstring). ``scenario``,
    ``scenario_sampler``, ``seed``, ``num_threads`` and ``**overrides`` as for
    :class:`~uavspoof_env.sim.batch.BatchedWorlds`; ``reward`` a :class:`~uavspoof_env.learning.LearningReward`."""

    def __init__(
        self,
        n_worlds: int = 1,
        scenario: str | ScenarioConfig = "paper",
        scenario_sampler: Callable[[np.random.Generator], ScenarioConfig] | None = None,
        seed: int | None = None,
        decision_interval: int = 5,
        reward: Any = None,
        base: BasePolicy | Callable[["LearningBatch"], BasePolicy] | None = None,
        num_threads: int = 1,
        *,
        autoreset: bool = True,
        shield: bool | str = False,
        **overrides: Any,
    ):
        from uavspoof_env.learning import LearningReward

        self.autoreset = bool(autoreset)
        self.decision_interval = check_decision_interval(decision_interval)
        if reward is not None and not isinstance(reward, LearningReward):
            raise TypeError(f"reward: expected a LearningReward, got {reward!r}")
        self.reward_terms = reward or LearningReward()
        config = learning_config(scenario, overrides)
        sampler = None
        if scenario_sampler is not None:

            def sampler(rng: np.random.Generator) -> ScenarioConfig:  # the world's z_top in every mission
                mission = scenario_sampler(rng)
                if not isinstance(mission, ScenarioConfig):
                    raise TypeError(f"scenario_sampler: must return a ScenarioConfig, returned {type(mission).__name__}")
                return dataclasses.replace(mission, z_max=config.z_max, coordination=config.coordination)

        self.batch = BatchedWorlds(n_worlds, config, sampler, seed, num_threads)
        b = self.batch
        self.config, self.world = b.config, b.world
        self.n_worlds, self.n_agents, self.num_envs = b.n_worlds, b.n_agents, b.num_envs
        self.agent_names = b.agent_names
        self.residual = base is not None
        if base is not None and self.config.coordination != "policy":
            raise ValueError(
                "coordination: the residual form keeps the base policy's coordination input; needs 'policy', got 'env'"
            )
        # a factory base(batch) -> policy, for a base policy that reads the batch's missions
        if base is not None and (isinstance(base, type) or not hasattr(base, "act")):
            base = base(self)
        self.base: Any = base
        if shield not in SHIELDS:
            raise ValueError(f"shield: must be one of {SHIELDS}, got {shield!r}")
        # where the correction goes: everywhere (None), where the base's safety level is clear, or engaged
        self.shield_mode: str | None = None if shield is False else "clear" if shield is True else str(shield)
        self.shield = self.shield_mode is not None
        if self.shield and not callable(getattr(base, "guard", None)):
            raise ValueError("shield: needs a base policy with guard() (where its safety level is engaged), got " + repr(base))
        self.action_dim = 2 if self.residual else act.action_dim(self.config.coordination)  # a residual corrects u only
        self.obs_dim = DIM + (3 if self.residual else 0)
        self._raw: np.ndarray | None = None
        self._base_action: np.ndarray | None = None
        self._base_guard: np.ndarray | None = None
        self._alone: np.ndarray | None = None  # where the base flew alone at the last control period

    @property
    def missions(self) -> list[ScenarioConfig]:
        return self.batch.missions

    # observations ----------------------------------------------------------------------------------
    def observation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The features' bounds ``(low, high)``, ``(obs_dim,)`` float32: ``FEATURE_BOUND``, and
        ``[-1, 1]`` for the base action the residual form appends."""
        lo = np.full(self.obs_dim, -FEATURE_BOUND, np.float32)
        hi = np.full(self.obs_dim, FEATURE_BOUND, np.float32)
        if self.residual:
            lo[-3:], hi[-3:] = -1.0, 1.0
        return lo, hi

    def _features(self, raw: np.ndarray) -> np.ndarray:
        """``(E, N, obs_dim)`` features of raw observations ``(E, N, D)``."""
        f = features(raw, self.n_agents, self.config.max_degree)
        if not self.residual:
            return f
        assert self.base is not None
        self._base_action = self.base.act(raw.reshape(self.num_envs, -1).astype(float)).reshape(self.n_worlds, self.n_agents, 3)
        self._base_guard = self._guard()
        return np.concatenate([f, base_features(self._base_action, self.world.rho[:, None], self.config.z_top)], axis=-1)

    def reset(self, seed: int | None = None) -> np.ndarray:
        """Every world at the start of a mission; their features ``(n_worlds * N, obs_dim)``."""
        self.batch.reset(seed)
        if self.base is not None:
            self.base.reset(np.arange(self.n_worlds))
        self._raw = self.world.observations().copy()
        return self._features(self._raw).reshape(self.num_envs, -1)

    def reset_worlds(self, ids: Any) -> np.ndarray:
        """Start a new mission in the worlds ``ids`` only (``autoreset=False``: the caller resets
        the worlds that ended); the features of every world ``(n_worlds * N, obs_dim)``."""
        ids = np.asarray(ids, dtype=np.int64).reshape(-1)
        self.batch.reset_worlds(ids)
        if self.base is not None:
            self.base.reset(ids)
        self._raw = self.world.observations().copy()
        return self._features(self._raw).reshape(self.num_envs, -1)

    def _guard(self) -> np.ndarray | None:
        """Where the base policy flies alone after its last act ``(E, N)``: where its safety level is
        engaged (``shield="clear"``) or clear (``"engaged"``); ``None`` unshielded."""
        if not self.shield:
            return None
        return base_alone(np.reshape(self.base.guard(), (self.n_worlds, self.n_agents)), self.shield_mode)

    # stepping --------------------------------------------------------------------------------------
    def _paper_actions(self, a: np.ndarray, raw: np.ndarray, first: bool) -> np.ndarray:
        if self.residual:
            assert self.base is not None and self._base_action is not None
            if first:  # the base policy acted on this state for the features: once per control period
                base, guard = self._base_action, self._base_guard
            else:
                base = self.base.act(raw.reshape(self.num_envs, -1).astype(float)).reshape(a.shape[0], a.shape[1], 3)
                guard = self._guard()
            self._alone = guard
            return residual_action(base, a, guard)
        out = np.empty((*a.shape[:2], act.action_dim(self.config.coordination)))
        out[..., :2] = np.clip(a[..., :2], -1.0, 1.0)
        if self.config.coordination == "policy":
            out[..., 2] = coordination_action(a[..., 2], self.world.rho[:, None], self.config.z_top)
        return out

    def step(self, actions: Any) -> dict[str, Any]:
        """One decision for every world. ``actions`` ``(n_worlds * N, action_dim)`` (world-major),
        checked before any state changes. Returns a dict: ``features`` ``(n_worlds * N, obs_dim)``
        (of the new episode for worlds that ended), ``reward``, ``cost``, ``cost_zone``,
        ``cost_estimation`` ``(n_worlds, N)``, ``control_periods``, ``terminated``, ``truncated``
        ``(n_worlds,)``, ``final_features`` ``(n_ended, N, obs_dim)`` of the worlds that ended (in
        order) or ``None``, ``arrival_step`` ``(n_ended, N)``, and ``corrected`` ``(n_worlds, N)``:
        where the learner's action acted in at least one control period the world flew (everywhere
        but where a shield held the residual correction off in every one). With
        ``autoreset=False`` the worlds that ended are not reset: ``features`` holds their last
        features, ``final_features`` is ``None``, and :meth:`reset_worlds` starts them again."""
        self.batch.check_started()
        E, N = self.n_worlds, self.n_agents
        a = act.as_array(actions, self.agent_names, self.action_dim, (self.num_envs, self.action_dim))
        a = np.asarray(a, dtype=float).reshape(E, N, self.action_dim)
        assert self._raw is not None
        rt, dt = self.reward_terms, self.config.dt
        total, cost = np.zeros((E, N)), np.zeros((E, N))
        cost_zone, cost_est = np.zeros((E, N)), np.zeros((E, N))
        periods = np.zeros(E, dtype=np.int64)
        alive = np.ones(E, dtype=bool)
        term, trunc = np.zeros(E, dtype=bool), np.zeros(E, dtype=bool)
        bonus = np.zeros(E)
        final_raw: dict[int, np.ndarray] = {}
        arrival: dict[int, np.ndarray] = {}
        corrected = np.zeros((E, N), dtype=bool)
        prev, w = self._raw, self.world
        err = errors(w)  # each period's errors after it are the next one's before it
        for j in range(self.decision_interval):
            before = (w.s.copy(), *err)
            # float32, as the paper interface's policies hand them over (Policy.act)
            out = w.step(self._paper_actions(a, prev, first=j == 0).astype(np.float32))
            raw = w.observations()
            err = errors(w)
            terms = period_reward(rt, w, before, out["cost_zone"], self.config.u_max, err)
            live = alive[:, None]
            corrected |= live if self._alone is None else live & ~self._alone
            total += np.where(live, terms, 0.0)
            cost += np.where(live, out["cost"], 0.0)
            cost_zone += np.where(live, out["cost_zone"], 0.0)
            cost_est += np.where(live, out["cost_estimation"], 0.0)
            periods += alive
            ended = alive & (out["terminated"] | out["truncated"])
            for e in np.flatnonzero(ended).tolist():
                final_raw[e] = raw[e].copy()
                steps = w.arrival_step[e].copy()
                arrival[e] = steps
                term[e], trunc[e] = bool(out["terminated"][e]), bool(out["truncated"][e])
                if term[e]:
                    bonus[e] = rt.arrival(float(steps.max() - steps.min()) * dt)
            alive &= ~ended
            prev = raw
            if not alive.any():
                break
        reward = total / periods[:, None] + bonus[:, None]
        done = term | trunc
        ended_ids = np.flatnonzero(done)
        final = None
        if len(ended_ids) and self.autoreset:
            final_raw_arr = np.stack([final_raw[e] for e in ended_ids.tolist()])
            final = features(final_raw_arr, N, self.config.max_degree)
            if self.residual:  # with the base action of the decision that ended it
                assert self._base_action is not None
                rho = self.world.rho[ended_ids, None]
                final = np.concatenate([final, base_features(self._base_action[ended_ids], rho, self.config.z_top)], axis=-1)
            self.batch.reset_worlds(ended_ids)
            if self.base is not None:
                self.base.reset(ended_ids)
        self._raw = self.world.observations().copy()
        if len(ended_ids) and not self.autoreset:  # their last state, where each world ended
            self._raw[ended_ids] = np.stack([final_raw[e] for e in ended_ids.tolist()])
        return {
            "features": self._features(self._raw).reshape(self.num_envs, -1),
            "reward": reward,
            "cost": cost,
            "cost_zone": cost_zone,
            "cost_estimation": cost_est,
            "control_periods": periods,
            "terminated": term,
            "truncated": trunc,
            "final_features": final,
            "arrival_step": np.stack([arrival[e] for e in ended_ids.tolist()]) if len(ended_ids) else None,
            "corrected": corrected,
        }

    def close(self) -> None:
        self.world.close()
