"""Seeded fuzz of the action gate over every env form: parallel, AEC, both Gymnasium ids and both
vector envs.

Each bad input must raise ``ValueError`` or ``TypeError`` whose message names the agent (and world)
of the bad part, or ``action`` for the input as a whole; nothing garbage may be accepted; a refused
input must leave the env's state (world arrays, step counters, RNG states, pending autoresets, the
AEC's stored actions) bit-identical; and a run with bad inputs injected between the good steps must
fly the same trajectory as the clean run. ``benchmarks/fuzz.py`` runs the same harness at scale.
"""

from __future__ import annotations

import fractions
import reprlib
from collections import Counter

import gymnasium as gym
import numpy as np
import pytest

import uavspoof_env  # noqa: F401  (registers the Gymnasium ids)
from uavspoof_env import uav_spoof_v0

MAX_STEPS = 25  # short episodes, so the fuzz also crosses resets and autoresets


# bad values -----------------------------------------------------------------------------------------
def _in_list(rng, g, value):
    """``g`` as a nested list (or, half the time, an object array) with one entry replaced."""
    j = int(rng.integers(g.size))
    obj = g.astype(object)
    obj.flat[j] = value
    return (obj.tolist() if rng.random() < 0.5 else obj), j


def _entries(rng):
    """A value that is not a real number: (value, whether a nested sequence, as such ragged)."""
    big = int(rng.integers(309, 2000))
    pool = [
        "0.5", "1", "-1", "nan", "", "abc", np.str_("0.5"), b"1",
        None, True, False, np.True_, np.False_,
        0.5 + 0.5j, complex(0, 0), np.complex64(1),
        np.datetime64("2020-01-01"), np.timedelta64(5, "s"),
        10**big, -(10**big), fractions.Fraction(10**big, 3),
        object(), {}, set(), Ellipsis, slice(1),
    ]  # fmt: skip
    if np.finfo(np.longdouble).max > 1e308:  # x86: long double reaches beyond float64
        pool.append(np.longdouble("1e400"))
    if rng.random() < 0.1:
        return [float(rng.uniform(-1, 1))], True
    return pool[int(rng.integers(len(pool)))], False


def _whole(rng, g):
    """The whole input wrong: a wrong container, dtype or shape."""
    options = [
        lambda: None, lambda: "0.5", lambda: b"0.5", lambda: {}, lambda: set(), lambda: object(),
        lambda: 0.5, lambda: 1, lambda: True, lambda: np.float64(0.5), lambda: iter(g.tolist()),
        lambda: g > 0, lambda: g.astype(complex), lambda: g.astype(str), lambda: g.astype("S8"),
        lambda: np.zeros(g.shape, "datetime64[s]"), lambda: np.zeros(g.shape, "timedelta64[ms]"),
        lambda: np.zeros(g.shape, [("a", float)]),
        lambda: g[..., :-1], lambda: np.concatenate([g, g[..., :1]], -1), lambda: g[None],
        lambda: g.reshape(-1) if g.ndim > 1 else g.reshape(1, -1), lambda: g[:0], lambda: g.tolist()[:-1],
    ]  # fmt: skip
    return options[int(rng.integers(len(options)))]()


def _ragged(rng, g):
    """``g`` as a nested list with one row (or entry) a sequence of another length; the flat
    index of an entry inside it."""
    lst = g.tolist()
    r = int(rng.integers(len(lst)))
    lst[r] = [0.0, 0.0] if g.ndim == 1 else lst[r][:-1]
    return lst, r * (g.size // len(lst))


def bad_array(rng, shape, agents, dim, whole):
    """A bad array action of ``shape`` (rows in world-major order over ``agents``) and the texts
    of which the error message must contain one."""
    g = rng.uniform(-1, 1, shape)
    u = rng.random()
    if u < 0.25:  # a NaN or inf, in a float array of any width
        j = int(rng.integers(g.size))
        g = g.astype(rng.choice([np.float16, np.float32, np.float64]))
        g.flat[j] = rng.choice([np.nan, np.inf, -np.inf])
        return "non_finite", g, [_name(j, agents, dim, g.size)]
    if u < 0.7:
        value, nested = _entries(rng)
        out, j = _in_list(rng, g, value)
        labels = [_name(j, agents, dim, g.size)] + ([whole] if nested else [])
        return f"entry_{type(value).__name__}", out, labels
    if u < 0.8:  # the error may name the input or the agent of the bad row
        lst, j = _ragged(rng, g)
        return "ragged", lst, [whole, _name(j, agents, dim, g.size)]
    return "whole", _whole(rng, g), [whole]


def _name(j, agents, dim, size):
    r, n = j // dim, len(agents)
    return agents[r % n] + (f" (world {r // n}" if size > n * dim else "")


def bad_dict(rng, agents, dim):
    """A bad PettingZoo action dict and the texts its error must name."""
    good = {a: rng.uniform(-1, 1, dim).astype(np.float32) for a in agents}
    u = rng.random()
    if u < 0.7:
        agent = agents[int(rng.integers(len(agents)))]
        kind, good[agent], labels = bad_array(rng, (dim,), [agent], dim, agent)
        return kind, good, labels
    if u < 0.8:
        agent = agents[int(rng.integers(len(agents)))]
        del good[agent]
        return "missing_agent", good, [agent]
    if u < 0.9:
        good[[f"uav_{len(agents)}", "UAV_0", 0, None, ("uav_0",)][int(rng.integers(5))]] = np.zeros(dim)
        return "unknown_agent", good, ["unknown agent"]
    value = [None, list(good.values()), np.stack(list(good.values())), tuple(good.values()), "uav_0"][int(rng.integers(5))]
    return "not_a_dict", value, ["actions"]


# the env forms -------------------------------------------------------------------------------------
def _same(a, b) -> bool:
    """Bit-identical (NaN included), recursively."""
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return type(a) is type(b) and len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return a == b


def world_state(world) -> dict:
    s = {k: v.copy() for k, v in vars(world).items() if isinstance(v, np.ndarray)}
    s["rng"] = world.rng.bit_generator.state
    s["rngs"] = [r.bit_generator.state for r in world.rngs or []]
    return s


class Form:
    """One env form: how to build it, step it with a good or bad action, and read its state."""

    dim = 3
    agents = [f"uav_{i}" for i in range(3)]

    def __init__(self, seed: int):
        self.env = self.make()
        self.seed = seed
        self.reset()

    def reset(self):
        self.env.reset(seed=self.seed)
        self.seed = None  # later resets continue the RNG stream, the same in both runs

    def bad(self, rng):
        return bad_array(rng, self.shape, self.agents, self.dim, self.whole)

    def good(self, rng):
        return rng.uniform(-1, 1, self.shape).astype(np.float32)

    def step(self, action):
        out = self.env.step(action)
        if out[2] or out[3]:
            self.reset()
        return out[0]

    def state(self) -> dict:
        return world_state(self.env.unwrapped.par.world)


class Parallel(Form):
    name = "parallel"

    def make(self):
        return uav_spoof_v0.parallel_env(max_steps=MAX_STEPS)

    def bad(self, rng):
        return bad_dict(rng, self.agents, self.dim)

    def good(self, rng):
        return {a: rng.uniform(-1, 1, self.dim).astype(np.float32) for a in self.agents}

    def step(self, action):
        obs, _, term, trunc, _ = self.env.step(action)
        if not self.env.agents:
            self.reset()
        return obs

    def state(self):
        return {**world_state(self.env.world), "agents": list(self.env.agents)}


class AEC(Form):
    """A good step is one agent's turn, so bad actions are tried at every agent's turn."""

    name = "aec"

    def make(self):
        return uav_spoof_v0.env(max_steps=MAX_STEPS)

    def bad(self, rng):
        agent = self.env.agent_selection
        if rng.random() < 0.1:
            return "dict_given", {agent: np.zeros(self.dim)}, [agent]
        return bad_array(rng, (self.dim,), [agent], self.dim, agent)

    def good(self, rng):
        return rng.uniform(-1, 1, self.dim).astype(np.float32)

    def step(self, action):
        env = self.env
        env.step(action)
        if all(env.terminations.values()) or all(env.truncations.values()):
            while env.agents:  # the dead steps PettingZoo asks for, then a new episode
                env.step(None)
            self.reset()
        return [env.agent_selection] + [env.observe(a).copy() for a in self.agents]

    def state(self):
        aec = self.env.env  # the UAVSpoofAECEnv inside the order-enforcing wrapper
        keep = ("agent_selection", "_actions", "rewards", "_cumulative_rewards", "terminations", "truncations")
        return {**world_state(aec.env.world), **{k: _copy(getattr(aec, k)) for k in keep}}


def _copy(value):
    if isinstance(value, dict):
        return {k: _copy(v) for k, v in value.items()}
    return value.copy() if isinstance(value, np.ndarray) else value


class GymId(Form):
    """A registered Gymnasium id (``name``), made with ``gym.make``."""

    def make(self):
        return gym.make(self.name, max_steps=MAX_STEPS)


class Centralized(GymId):
    name = "UAVSpoof-Centralized-v0"
    whole = "action"
    shape = (9,)


class SingleAgent(GymId):
    name = "UAVSpoof-SingleAgent-v0"
    agents = ["uav_1"]
    whole = "uav_1"
    shape = (3,)


class GymVector(Form):
    name = "gym_vector.UAVSpoofVectorEnv"
    whole = "action"
    n_worlds = 2
    shape = (6, 3)

    def make(self):
        from uavspoof_env.views.gymnasium_vector import UAVSpoofVectorEnv

        return UAVSpoofVectorEnv(n_worlds=self.n_worlds, max_steps=MAX_STEPS)

    def step(self, action):
        return self.env.step(action)[0].copy()

    def state(self):
        b = self.env.batch
        return {**world_state(b.world), **{k: _copy(v) for k, v in vars(b).items() if k.startswith("_")}}


class SB3Vector(GymVector):
    name = "vector.UAVSpoofVecEnv"

    def make(self):
        from uavspoof_env.views.sb3_vector import UAVSpoofVecEnv

        return UAVSpoofVecEnv(n_worlds=self.n_worlds, max_steps=MAX_STEPS)

    def reset(self):
        self.env.seed(self.seed)
        self.env.reset()


FORMS = [Parallel, AEC, Centralized, SingleAgent, GymVector, SB3Vector]


# the harness --------------------------------------------------------------------------------------
def fuzz(form_cls, seed: int, steps: int, bad_per_step: int) -> dict:
    """``steps`` good steps with ``bad_per_step`` bad inputs tried before each; returns the counts
    (``refused``, and the failures ``accepted``, ``wrong_error``, ``unnamed``, ``state_changed``,
    ``trajectory_differs``), the kinds tried and the first failures."""
    rng_good, rng_bad = np.random.default_rng(seed), np.random.default_rng([seed, 1])
    form, clean = form_cls(seed), form_cls(seed)
    counts, kinds, examples = Counter(), Counter(), []

    def fail(what, kind, value, detail=""):
        counts[what] += 1
        if len(examples) < 5:
            examples.append(f"{what} [{kind}] {reprlib.repr(value)} {detail}")

    for _ in range(steps):
        before = form.state()
        for _ in range(bad_per_step):
            kind, value, labels = form.bad(rng_bad)
            kinds[kind] += 1
            try:
                form.step(value)
            except (ValueError, TypeError) as err:
                msg = str(err)
                if not any(label in msg for label in labels):
                    fail("unnamed", kind, value, f"-> {msg!r}, expected one of {labels}")
                else:
                    counts["refused"] += 1
            except Exception as err:  # noqa: BLE001  (any other error is a finding)
                fail("wrong_error", kind, value, f"-> {type(err).__name__}: {err}")
            else:
                fail("accepted", kind, value)
                break  # the env moved on: the rest of this step's checks would be void
            if not _same(form.state(), before):
                fail("state_changed", kind, value)
                break
        good = form.good(rng_good)
        if not _same(form.step(good), clean.step(good)):
            counts["trajectory_differs"] += 1
    if not _same(form.state(), clean.state()):
        counts["trajectory_differs"] += 1
    return {"counts": dict(counts), "kinds": dict(kinds), "examples": examples}


FAILURES = ("accepted", "wrong_error", "unnamed", "state_changed", "trajectory_differs")


@pytest.mark.parametrize("form_cls", FORMS, ids=[f.name for f in FORMS])
def test_fuzz_actions(form_cls):
    result = fuzz(form_cls, seed=11, steps=40, bad_per_step=5)
    failures = {k: result["counts"].get(k, 0) for k in FAILURES}
    assert not any(failures.values()), (failures, result["examples"])
    assert result["counts"]["refused"] == 40 * 5
