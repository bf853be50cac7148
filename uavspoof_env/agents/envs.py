"""Training environments: the learning interface's SB3 vector env
(:class:`~uavspoof_env.learning.sb3_vector.LearningVecEnv`) for the end-to-end and the residual
set-ups, :class:`EscapeVecEnv` for the escape-structured one, with missions drawn from the
training distribution."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from uavspoof_env.config import random_scenario
from uavspoof_env.learning import LearningReward
from uavspoof_env.learning.sb3_vector import LearningVecEnv

TRAIN_SEEDS = (0, 10**8)  # scenario seeds training may draw; the held-out suite uses others


def training_sampler(num_agents: int = 3):
    """Random missions for training: scenario seeds in ``TRAIN_SEEDS``."""

    def sample(rng: np.random.Generator):
        return random_scenario(int(rng.integers(*TRAIN_SEEDS)), num_agents=num_agents)

    return sample


# what each layer of the training stack changes as it runs (its other attributes are settings)
_LAYER_STATE = {
    "VecNormalize": ("obs_rms", "ret_rms", "returns", "old_obs", "old_reward"),
    "VecMonitor": ("episode_returns", "episode_lengths", "episode_count"),
    "LagrangianVecEnv": ("_running", "_finished", "multiplier"),
    "LearningVecEnv": ("_actions", "_seeds", "_options"),
}
_WORLD_NOT_STATE = ("_pool", "_obs_pool", "_out_pool")  # its threads and scratch buffers


def training_env_state(env) -> list[dict]:
    """The running state of a training env stack (``VecNormalize(VecMonitor(LearningVecEnv))`` or
    any part of it), outermost layer first, for a checkpoint: with :func:`set_training_env_state`
    on a freshly built stack, it steps on exactly as the saved one would. Picklable."""
    layers = []
    while env is not None:
        state = {k: v for k, v in vars(env).items() if k in _LAYER_STATE.get(type(env).__name__, ())}
        if isinstance(env, LearningVecEnv):  # the batches and the world: every attribute but the few below
            kept = ("_raw", "_base_action", "_base_guard", "_extras")  # _extras: the escape-structured batch's
            state["learning"] = {k: v for k, v in vars(env.batch).items() if k in kept}
            state["batch"] = {k: v for k, v in vars(env.batch.batch).items() if k not in ("world", "sampler")}
            state["world"] = {k: v for k, v in vars(env.world).items() if k not in _WORLD_NOT_STATE}
            if env.batch.base is not None:  # every set-up that flies the baseline
                state["baselines"] = env.batch.base.get_state()
        layers.append(state)
        env = getattr(env, "venv", None)
    return layers


def set_training_env_state(env, layers: list[dict]) -> None:
    """Put a freshly built stack (the same layers and settings) in the state of
    :func:`training_env_state`."""
    stack = []
    while env is not None:
        stack.append(env)
        env = getattr(env, "venv", None)
    if len(stack) != len(layers):
        raise ValueError(f"env state: saved for {len(layers)} layers, the env has {len(stack)}")
    for env, state in reversed(list(zip(stack, layers))):  # innermost first: the missions before the baselines
        state = dict(state)
        learning, batch, world = state.pop("learning", None), state.pop("batch", None), state.pop("world", None)
        baselines = state.pop("baselines", None)
        for k, v in state.items():
            setattr(env, k, v)
        if batch is not None:
            vars(env.batch).update(learning)
            vars(env.batch.batch).update(batch)
            vars(env.world).update(world)
        if baselines is not None:
            env.batch.base.set_state(baselines)


class EscapeVecEnv(LearningVecEnv):
    """The SB3 vector env of the escape-structured set-up: one sub-environment per UAV of an
    :class:`~uavspoof_env.agents.escape_structured.EscapeBatch` (parameter sharing), as
    :class:`~uavspoof_env.learning.sb3_vector.LearningVecEnv` is for the other set-ups; arguments
    as for it (no ``base``), ``structure`` an :class:`~uavspoof_env.agents.escape_structured.EscapeStructure`."""

    def __init__(
        self,
        n_worlds: int = 1,
        scenario: Any = "paper",
        scenario_sampler: Any = None,
        seed: int | None = None,
        decision_interval: int = 5,
        reward: Any = None,
        num_threads: int = 1,
        structure: Any = None,
        **overrides: Any,
    ):
        from uavspoof_env.agents.escape_structured import EscapeBatch

        self.batch = b = EscapeBatch(
            n_worlds, scenario, scenario_sampler, seed, decision_interval, reward, num_threads, structure=structure, **overrides
        )
        self.worlds = b.batch
        self._open(spaces.Box(*b.observation_bounds(), dtype=np.float32), b.action_dim)


def make_training_env(
    setup: str,
    n_worlds: int,
    seed: int,
    num_agents: int = 3,
    decision_interval: int = 5,
    reward: LearningReward | None = None,
    coordination: str = "policy",
    structure: Any = None,
) -> LearningVecEnv:
    """The learning interface on random training missions; ``setup="residual"`` flies a
    correction over the bi-level baseline (:class:`uavspoof_env.agents.residual.BaselinePool`), ``"shielded"``
    the same correction only where the baseline's safety level is clear, ``"engaged"`` only where
    it is engaged, ``"escape_structured"`` the baseline whose escape decisions the learner sets
    (:class:`EscapeVecEnv`; ``structure`` an :class:`~uavspoof_env.agents.escape_structured.EscapeStructure`);
    ``coordination="env"`` leaves ``z`` to the paper's law Eq. (5) (end to end only)."""
    from uavspoof_env.agents.residual import BASED, SHIELD, STRUCTURED, BaselinePool, check_setup

    common: dict[str, Any] = {
        "n_worlds": n_worlds,
        "scenario": "random",
        "scenario_sampler": training_sampler(num_agents),
        "seed": seed,
        "decision_interval": decision_interval,
        "reward": reward,
        "scenario_seed": seed,
        "num_agents": num_agents,
        "coordination": coordination,
    }
    if check_setup(setup) in STRUCTURED:
        return EscapeVecEnv(**common, structure=structure)
    return LearningVecEnv(**common, base=BaselinePool if setup in BASED else None, shield=SHIELD.get(setup, False))
