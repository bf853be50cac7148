"""Many episodes flown as the worlds of one batched world, to the records of one at a time.

A suite's missions are grouped by what a :class:`~uavspoof_env.sim.world.World` compiles for all its
worlds (:func:`mission_groups`: team size, graph, zone slots, noise, limits, monitor), and each
group flies as one world per mission, each with its own mission (:meth:`~uavspoof_env.sim.world.World.set_mission`)
and its own noise generator (:meth:`~uavspoof_env.sim.world.World.seed` with one seed per world). The policy acts on every
world at once (:meth:`uavspoof_env.policy.Policy.act_batch`); a policy that cannot is flown by
one instance per world (:class:`PerWorld`). The metrics are read from the world's arrays as they
change (:class:`EpisodeMeter`), not from per-agent info dicts and traces.

The record of world ``e`` is, field for field, that of :func:`uavspoof_env.harness.rollout.run_episode` on
the same mission and seed (``wall_s``, the batch's time shared out, and solve times aside); the
tests check it on mixed suites.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from types import SimpleNamespace
from typing import Any

import numpy as np

from uavspoof_env.config import MISSION_FIELDS, ScenarioConfig


def batch_mission(config: ScenarioConfig) -> ScenarioConfig:
    """``config`` as one world of a batch flies it: its own action scale ``z_top`` set as
    ``z_max`` (a world reads ``z_max=None`` as the world's, :meth:`~uavspoof_env.sim.world.World.set_mission`)."""
    return config if config.z_max is not None else dataclasses.replace(config, z_max=config.z_top)


def compile_key(config: ScenarioConfig) -> str:
    """What one world compiles for every mission it flies: the settings outside
    :data:`~uavspoof_env.config.MISSION_FIELDS`, the graph as its adjacency, and the zone slots."""
    shared = {f.name: getattr(config, f.name) for f in dataclasses.fields(config) if f.name not in MISSION_FIELDS}
    shared["graph"] = config.adjacency.tolist()
    return repr(sorted(shared.items())) + f"|zone_slots={config.zone_slots}"


def mission_groups(configs: Sequence[ScenarioConfig]) -> list[list[int]]:
    """Indices of ``configs`` grouped by :func:`compile_key`, each group in order, the groups in
    the order of their first mission."""
    groups: dict[str, list[int]] = {}
    for i, c in enumerate(configs):
        groups.setdefault(compile_key(c), []).append(i)
    return list(groups.values())


def team_env(config: ScenarioConfig) -> SimpleNamespace:
    """What a policy is built from: the published settings and the agent names."""
    return SimpleNamespace(config=config, possible_agents=[f"uav_{i}" for i in range(config.num_agents)])


class PerWorld:
    """One policy instance per world, for a policy that flies one world at a time (any object
    with ``reset(seed)`` and ``act(observations)`` on PettingZoo dicts)."""

    def __init__(self, policies: list[Any]):
        self.policies = policies
        self.estimate = getattr(policies[0], "estimate", "x_hat")

    def reset(self, seeds: Sequence[int]) -> None:
        for p, seed in zip(self.policies, seeds):
            p.reset(seed)

    def act_batch(self, obs: np.ndarray, active: np.ndarray | None = None) -> np.ndarray:
        E, N, _ = obs.shape
        agents = [f"uav_{i}" for i in range(N)]
        out = None  # float32 actions, as the env receives them
        for e, p in enumerate(self.policies):
            if active is not None and not active[e]:
                continue
            acts = p.act({a: obs[e, i] for i, a in enumerate(agents)})
            row = np.stack([np.asarray(acts[a], dtype=np.float32) for a in agents])
            if out is None:
                out = np.zeros((E, N, row.shape[1]), dtype=np.float32)
            out[e] = row
        assert out is not None, "act_batch: no world is flying"
        return out

    def stats(self, world: int | None = None) -> dict:
        policy = self.policies[0 if world is None else world]
        return policy.stats() if hasattr(policy, "stats") else {}


class EpisodeMeter:
    """Each world's metrics, updated from the world's arrays after every step while it flies: the
    costs and control effort of :func:`~uavspoof_env.harness.rollout.run_episode`, and per UAV what
    :func:`~uavspoof_env.harness.rollout.attack_metrics` reads from a trace (zone entry, first detection
    inside, exit, re-entry, the estimate's largest errors)."""

    def __init__(self, E: int, N: int, dt: float, estimate: str):
        self.dt, self.estimate = dt, estimate
        self.steps = np.zeros(E, dtype=np.int64)
        self.cost_zone, self.cost_est, self.effort = np.zeros((E, N)), np.zeros((E, N)), np.zeros((E, N))
        self.enter = np.full((E, N), -1, dtype=np.int64)  # the rows (step - 1) of each event, -1: not yet
        self.detect = np.full((E, N), -1, dtype=np.int64)
        self.exit = np.full((E, N), -1, dtype=np.int64)
        self.k_a = np.full((E, N), -1, dtype=np.int64)
        self.k_esc = np.full((E, N), -1, dtype=np.int64)
        self.reentered = np.zeros((E, N), dtype=bool)
        self.err_denied = np.full((E, N), -np.inf)
        self.err_zone = np.full((E, N), -np.inf)
        self._pending = False  # a UAV entered a zone and has not left it yet

    def update(self, world, out: dict, active: np.ndarray) -> None:
        """Count the step just flown into the worlds ``active`` (those that were still flying):
        read from the world's state arrays in place, the other worlds' values left as they are."""
        from uavspoof_env.sim import kernel as K

        act = active[:, None]
        f, flags, counters = world.fields, world.flags, world.counters
        ux, uy = f[..., K.ACCEL], f[..., K.ACCEL + 1]
        self.cost_zone += np.where(act, out["cost_zone"], 0.0)  # + 0.0: the sum of an ended world stays
        self.cost_est += np.where(act, out["cost_estimation"], 0.0)
        self.effort += np.where(act, (ux * ux + uy * uy) * self.dt, 0.0)
        inside = flags[..., K.IN_ZONE] & act
        denied = ~flags[..., K.GPS_TRUSTED] & act
        if inside.any() or self._pending:  # a zone entry, detection or exit can happen this step
            row = self.steps[:, None]  # this step's row in the trace of run_episode
            self.enter = np.where(inside & (self.enter < 0), row, self.enter)
            entered = self.enter >= 0
            new_detect = entered & (self.detect < 0) & flags[..., K.ALARM] & inside
            if new_detect.any():
                self.detect = np.where(new_detect, row, self.detect)
                self.k_a = np.where(new_detect, counters[..., K.DETECTION_STEP], self.k_a)
                self.k_esc = np.where(new_detect, counters[..., K.ESCAPE_STEPS], self.k_esc)
            self.reentered |= (self.exit >= 0) & inside
            self.exit = np.where(entered & (self.exit < 0) & ~inside & act, row, self.exit)
            self._pending = bool((entered & (self.exit < 0)).any())
        if inside.any() or denied.any():  # the estimate's error counts only there
            est = K.POS_HAT if self.estimate == "x_hat" else K.POS_GPS
            dx, dy = f[..., K.POS] - f[..., est], f[..., K.POS + 1] - f[..., est + 1]
            err = np.sqrt(dx * dx + dy * dy)
            self.err_denied = np.where(denied, np.maximum(self.err_denied, err), self.err_denied)
            self.err_zone = np.where(inside, np.maximum(self.err_zone, err), self.err_zone)
        self.steps += active

    def record(self, e: int, seed: int, arrival: np.ndarray, wall: float) -> dict:
        """World ``e``'s record, as :func:`uavspoof_env.harness.rollout.run_episode` gives it."""
        all_arrived = bool((arrival >= 0).all())
        attacked = []
        for i in np.flatnonzero(self.enter[e] >= 0).tolist():
            k_a, k_esc, exit_row = int(self.k_a[e, i]), int(self.k_esc[e, i]), int(self.exit[e, i])
            attacked.append(
                {
                    "agent": f"uav_{i}",
                    "estimate": self.estimate,
                    "enter_step": int(self.enter[e, i]) + 1,
                    "k_a": k_a,
                    "k_esc": k_esc,
                    "deadline_step": k_a + k_esc if k_a >= 0 else -1,
                    "exit_step": exit_row + 1 if exit_row >= 0 else -1,
                    "escaped_in_time": bool(k_a >= 0 and exit_row >= 0 and exit_row + 1 <= k_a + k_esc),
                    "reentered": bool(self.reentered[e, i]),
                    "max_error_gps_denied_m": float(self.err_denied[e, i]) if np.isfinite(self.err_denied[e, i]) else 0.0,
                    "max_error_in_zone_m": float(self.err_zone[e, i]),
                }
            )
        return {
            "seed": seed,
            "steps": int(self.steps[e]),
            "terminated": all_arrived,
            "arrival_step": arrival.tolist(),
            "arrival_spread_s": float((arrival.max() - arrival.min()) * self.dt) if all_arrived else None,
            "mission_time_s": float(arrival.max() * self.dt) if all_arrived else None,
            "cost_zone_steps": self.cost_zone[e].tolist(),
            "cost_estimation_steps": self.cost_est[e].tolist(),
            "control_effort": self.effort[e].tolist(),
            "wall_s": wall,
            "attacked": attacked,
        }


def batch_policy(factory: Callable[[Any], Any], missions: list[ScenarioConfig]):
    """A policy acting on every world of ``missions``: one instance given every mission
    (``batched`` policies), else one instance per world (:class:`PerWorld`)."""
    policy = factory(team_env(missions[0]))
    if getattr(policy, "batched", False):
        policy.set_missions(missions)
        return policy
    return PerWorld([policy] + [factory(team_env(m)) for m in missions[1:]])


Finish = Callable[[Any, int], dict]  # (world, e) -> fields read from world e at its episode's end


def fly_batch(
    configs: Sequence[ScenarioConfig], seeds: Sequence[int], factory: Callable[[Any], Any], finish: Finish | None = None
) -> list[dict]:
    """Fly mission ``configs[e]`` with reset seed ``seeds[e]`` for every ``e``, grouped by
    :func:`mission_groups`, with the policy ``factory(env)`` builds (``env``: ``config`` and
    ``possible_agents``); return the record of each, in order, with ``policy_stats`` and the
    fields ``finish(world, e)`` reads from the world as the episode of world ``e`` ends."""
    records: list[dict | None] = [None] * len(configs)
    for group in mission_groups(configs):
        missions = [batch_mission(configs[i]) for i in group]
        group_seeds = [int(seeds[i]) for i in group]
        for i, rec in zip(group, _fly_group(missions, group_seeds, factory, finish)):
            records[i] = rec
    return records  # type: ignore[return-value]


def check_actions(acts: np.ndarray, active: np.ndarray) -> None:
    """Refuse a non-finite action of a flying world, naming the world, the agent, the field and the value."""
    bad = ~np.isfinite(acts) & active[:, None, None]
    if bad.any():
        e, i, j = (int(v) for v in np.argwhere(bad)[0])
        raise ValueError(f"actions: world {e}, uav_{i}, action[{j}] = {float(acts[e, i, j])}: must be finite")


def _fly_group(missions: list[ScenarioConfig], seeds: list[int], factory, finish: Finish | None) -> list[dict]:
    from uavspoof_env.sim.world import World

    E, N = len(missions), missions[0].num_agents
    world = World(missions[0], n_worlds=E)
    for e, m in enumerate(missions[1:], 1):
        world.set_mission(m, env_ids=[e])
    world.seed(seeds)
    world.reset()
    policy = batch_policy(factory, missions)
    if isinstance(policy, PerWorld):
        policy.reset(seeds)
    else:
        policy.reset(None)
    meter = EpisodeMeter(E, N, missions[0].dt, getattr(policy, "estimate", "x_hat"))
    active = np.ones(E, dtype=bool)
    extra: list[dict] = [{} for _ in range(E)]
    t0 = time.perf_counter()
    while active.any():
        acts = np.asarray(policy.act_batch(world.observations(), active)).astype(np.float32)  # as Policy.act gives them
        check_actions(acts, active)
        out = world.step(acts)
        meter.update(world, out, active)
        ended = active & (out["terminated"] | out["truncated"])
        if finish is not None:
            for e in np.flatnonzero(ended).tolist():
                extra[e] = finish(world, e)
        active = active & ~ended
    wall = (time.perf_counter() - t0) / E
    records = []
    for e, seed in enumerate(seeds):
        rec = meter.record(e, seed, world.arrival_step[e].copy(), wall)
        rec["policy_stats"] = policy.stats(e)
        records.append(rec | extra[e])
    world.close()
    return records
