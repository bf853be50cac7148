"""Learned policies under the project's policy interface, whatever library trained them.

A learned policy flies any environment of the paper interface (any scenario, team size and
seed): it computes the learning interface's inputs (:func:`uavspoof_env.learning.features.features`, and
for residual models the bi-level baseline's action) from the paper interface's observations,
decides every ``decision_interval`` control periods and holds its action in between, and maps
its action back to the paper interface's as :class:`uavspoof_env.learning.batch.LearningBatch`
does (a model trained with ``coordination="env"`` outputs the acceleration, and the paper's law
Eq. (5) gives ``z``, computed on board from the observation where the environment expects the
policy to set it). :func:`load_policy` reads a run folder of ``uavspoof train``: SB3 (``model.zip``), RLlib
(``model/``) or BenchMARL (``policy.pt``); an escape-structured model
(docs/learned-policies.md#the-escape-structured-set-up) as an
:class:`~uavspoof_env.agents.escape_structured.EscapeStructuredPolicy`.
"""

from __future__ import annotations

import functools
import hashlib
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from uavspoof_env.agents.residual import BASED, SETUPS, SHIELD, STRUCTURED
from uavspoof_env.learning.batch import base_alone, base_features, coordination_action, residual_action
from uavspoof_env.learning.features import features
from uavspoof_env.policy import Policy
from uavspoof_env.sim.actions import z_to_action

Predict = Callable[[np.ndarray], np.ndarray]  # features (N, F) float32 -> actions (N, A)
# a forward pass runs on at least this many rows (zero rows added, their actions dropped): torch's
# CPU matrix product takes another kernel for fewer than 4 rows, which rounds differently, so a team
# of 3 flown alone would get other last bits than the same team among the worlds of a batch
MIN_ROWS = 8


class LearnedPolicy(Policy):
    """A trained model flying every UAV (parameter sharing); ``predict`` maps the features of
    every UAV to their (deterministic) actions. ``settings`` is the run's ``settings.json``
    (``setup``: ``end_to_end``, ``residual``, ``shielded`` or ``engaged``; ``decision_interval``)."""

    def __init__(self, predict: Predict, settings: dict, env=None, path: str = ""):
        self.predict, self.settings, self.path = predict, settings, path
        self.name = Path(path).name or f"{settings['algo']}_{settings['setup']}"
        self.residual = settings["setup"] in BASED
        # shielded: no correction where the baseline's safety level is engaged; engaged: only there
        self.shield = SHIELD.get(settings["setup"])
        self.decision_interval = int(settings.get("decision_interval", 1))
        # "env": the model outputs the acceleration only; the paper's law Eq. (5) sets z
        self.coordination = settings.get("coordination", "policy")
        self._consensus: Any = None  # a uavspoof_env.baselines.scripted.CoordinatedPD
        self.base: Any = None  # the residual models' bi-level baseline (a BiLevel)
        self._held: np.ndarray | None = None
        self._k = 0
        if env is not None:
            self.bind(env)

    def bind(self, env) -> "LearnedPolicy":
        """Attach to an environment (its team size and, for residual models, its mission)."""
        super().__init__(env)
        if self.coordination == "policy" and self.config.coordination != "policy":
            raise ValueError(
                f"{self.name}: this model sets the coordination input; needs coordination='policy', got {self.config.coordination!r}"
            )
        if self.coordination == "env" and self.config.coordination == "policy":
            from uavspoof_env.baselines.scripted import CoordinatedPD

            self._consensus = CoordinatedPD(env)  # Eq. (5) on board, as the learning interface's world applies it
        if self.residual:
            from uavspoof_env.baselines.bilevel import BiLevel

            self.base = BiLevel(env)
        self.set_missions([self.config])
        return self

    batched = True  # one forward pass for the UAVs of every world

    def forward(self, x: np.ndarray) -> np.ndarray:
        """The model's actions for the rows ``x``, in one pass on at least :data:`MIN_ROWS` rows,
        on one thread (with more, how the rows are split among threads can change the rounding)."""
        import torch

        n, threads = len(x), torch.get_num_threads()
        if n < MIN_ROWS:
            x = np.concatenate([x, np.zeros((MIN_ROWS - n, x.shape[1]), x.dtype)])
        if threads != 1:
            torch.set_num_threads(1)
        try:
            return np.asarray(self.predict(x), dtype=float)[:n]
        finally:
            if threads != 1:
                torch.set_num_threads(threads)

    def set_missions(self, missions: list) -> None:
        """Fly one world per mission: one forward pass of the model for the UAVs of every world
        (:meth:`uavspoof_env.policy.Policy.set_missions`); ``rho`` and ``z_top`` per row."""
        self.missions = list(missions)
        self.config = self.missions[0]
        self.rho, self.z_top = self.per_row("rho"), self.per_row("z_top")
        for part in (self._consensus, self.base):
            if part is not None:
                part.set_missions(self.missions)

    def act_batch(self, obs: np.ndarray, active: np.ndarray | None = None) -> np.ndarray:
        if self.base is not None:
            self.base.set_active(active, obs.shape[1])
        return super().act_batch(obs, active)

    def reset(self, seed: int | None = None) -> None:
        self._held, self._k = None, 0
        if self.base is not None:
            self.base.reset(seed)

    def stats(self, world: int | None = None) -> dict:
        return self.base.stats(world) if self.base is not None else {}

    def act_array(self, obs: np.ndarray) -> np.ndarray:
        base = None
        if self.residual:
            assert self.base is not None, "a residual policy flies after bind(env)"
            # every control period, as in training, and in float32 as the training batch gets it
            base = self.base.act_array(obs).astype(np.float32).astype(float)
        if self._k % self.decision_interval == 0 or self._held is None:
            x = features(obs.astype(np.float32), len(self.agents), self.config.max_degree)  # the env's own dtype
            if base is not None:
                x = np.concatenate([x, base_features(base, self.rho, self.z_top)], axis=1)
            self._held = np.clip(self.forward(x.astype(np.float32)), -1.0, 1.0)
        self._k += 1
        if base is not None:
            return residual_action(base, self._held, base_alone(self.base.guard, self.shield))
        if self.coordination == "env":  # the model's acceleration; z by Eq. (5) where the env wants it from the policy
            if self._consensus is None:
                return self._held[:, :2].copy()
            z = self._consensus.coordination(obs, self._consensus.field(obs, "x_hat"))
            return np.concatenate([self._held[:, :2], z_to_action(z, self.z_top)[:, None]], axis=1)
        out = self._held.copy()
        out[:, 2] = coordination_action(out[:, 2], self.rho, self.z_top)
        return out


PROBE_ROWS = (1, 3, 4, 5, 6, 8, 16)  # the team sizes and batches a model's forward pass runs on


@functools.cache
def torch_numerics() -> str:
    """How this machine's torch rounds a policy network's forward pass, as 16 hex digits: the hash
    of the outputs of a fixed network (two tanh layers of 64, the reference models' shape) on fixed
    inputs of each of :data:`PROBE_ROWS` rows, on one thread as evaluation runs models.

    The same model and inputs give different last bits on CPUs whose BLAS kernels differ (the
    kernel a matrix product takes depends on the instruction set and on the number of rows), and a
    closed loop carries a last-bit difference into every later step. So a learned policy's
    episodes are keyed by this value too: they are reused, and compared by the replay check, on
    machines that round as the one that flew them."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        gen = torch.Generator().manual_seed(20261225)
        sizes = (32, 64, 64, 3)
        layers = [(torch.randn(o, i, generator=gen) / i**0.5, torch.randn(o, generator=gen)) for i, o in zip(sizes, sizes[1:])]
        h = hashlib.sha256()
        with torch.no_grad():
            for n in PROBE_ROWS:
                x = torch.randn(n, sizes[0], generator=gen)
                for j, (w, b) in enumerate(layers):
                    x = torch.nn.functional.linear(x, w, b)
                    x = torch.tanh(x) if j < len(layers) - 1 else x
                h.update(x.numpy().tobytes())
        return h.hexdigest()[:16]
    finally:
        torch.set_num_threads(threads)


def model_files(path: str | Path) -> tuple[Path, Path]:
    """``(model, settings.json)`` of a run folder ``DIR`` (its ``model.zip``, its ``policy.pt``,
    or ``model/``, the final RLlib checkpoint) or of a ``.zip`` next to its settings."""
    p = Path(path)
    if p.is_dir() and (p / "model" / "rllib_checkpoint.json").exists():
        model_path = p / "model"
    elif p.name == "model" and (p / "rllib_checkpoint.json").exists():
        model_path = p
    elif p.is_dir() and (p / "policy.pt").exists():
        model_path = p / "policy.pt"
    else:
        model_path = p / "model.zip" if p.is_dir() else p
    settings_path = model_path.parent / "settings.json"
    if not model_path.exists() or not settings_path.exists():
        import difflib

        from uavspoof_env.baselines import POLICIES

        near = difflib.get_close_matches(str(path), list(POLICIES), n=1)
        hint = f"; did you mean {near[0]!r}?" if near else ""
        raise ValueError(
            f"policy: {str(path)!r} is neither a scripted policy ({', '.join(POLICIES)}) nor a run folder with "
            f"model.zip, policy.pt or an RLlib model/ and settings.json{hint}"
        )
    return model_path, settings_path


LIBRARIES = {"SB3": ("stable_baselines3", "train"), "RLlib": ("ray", "ray"), "BenchMARL": ("benchmarl", "clients")}


def check_library(path: str | Path) -> None:
    """Raise ``ModuleNotFoundError`` (with the extra to install) if the library that loads the run
    folder ``path``'s model is missing: said before any episode flies, not at its first."""
    import importlib.util

    library, extra = LIBRARIES[ALGOS[read_settings(model_files(path)[1])["algo"]]]
    if importlib.util.find_spec(library) is None:
        err = ModuleNotFoundError(f'policy {str(path)!r}: its model needs {library}: pip install -e ".[{extra}]"')
        err.name = library
        raise err


ALGOS = {  # algo of settings.json -> the library that saved the model
    "ppo": "SB3",
    "ppo-lagrangian": "SB3",
    "sac": "SB3",
    "rllib-ppo": "RLlib",
    "mappo": "BenchMARL",
    "ippo": "BenchMARL",
    "masac": "BenchMARL",
}


def read_settings(path: str | Path) -> dict:
    """A run's ``settings.json``, checked for what :class:`LearnedPolicy` reads (``algo``,
    ``setup``, ``decision_interval``, ``coordination``): damage raises ``ValueError`` naming the
    file, not a ``KeyError`` once the policy flies."""
    path = Path(path)
    try:
        settings = json.loads(path.read_bytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ValueError(f"{path}: not valid JSON ({err})") from None
    if not isinstance(settings, dict):
        raise ValueError(f"{path}: expected a JSON object of the run's settings, got {type(settings).__name__}")
    algo, setup = settings.get("algo"), settings.get("setup")
    if not isinstance(algo, str) or algo not in ALGOS:
        raise ValueError(f"{path}: unknown algo {algo!r} ({', '.join(ALGOS)})")
    if not isinstance(setup, str) or setup not in SETUPS:
        raise ValueError(f"{path}: setup: must be one of {SETUPS}, got {setup!r}")
    interval = settings.get("decision_interval", 1)
    if isinstance(interval, bool) or not isinstance(interval, int) or interval < 1:
        raise ValueError(f"{path}: decision_interval: must be an int >= 1, got {interval!r}")
    if settings.get("coordination", "policy") not in ("policy", "env"):
        raise ValueError(f"{path}: coordination: must be 'policy' or 'env', got {settings['coordination']!r}")
    if setup in STRUCTURED:  # the action's mapping (docs/learned-policies.md#the-escape-structured-set-up)
        from uavspoof_env.agents.escape_structured import EscapeStructure

        try:
            EscapeStructure.from_settings(settings.get("escape_structure"))
        except ValueError as err:
            raise ValueError(f"{path}: {err}") from None
    return settings


def load_policy(path: str | Path, env=None) -> LearnedPolicy:
    """Load a trained policy from its run folder (:func:`model_files`): SB3 PPO/SAC (the
    ``train`` extra), RLlib (the ``ray`` extra) or BenchMARL (the ``clients`` extra). A damaged
    ``settings.json`` or model file (truncated, not the library's format) raises ``ValueError``
    naming the file; a missing extra raises its ``ImportError``."""
    model_path, settings_path = model_files(path)
    settings = read_settings(settings_path)
    algo = settings["algo"]
    try:
        if ALGOS[algo] == "RLlib":
            from uavspoof_env.agents.rllib import rllib_predict

            predict = rllib_predict(model_path)
        elif ALGOS[algo] == "BenchMARL":
            from uavspoof_env.agents.benchmarl import benchmarl_predict

            predict = benchmarl_predict(model_path, settings)
        else:
            from stable_baselines3 import PPO, SAC

            model = (SAC if algo == "sac" else PPO).load(model_path, device="cpu")
            predict = lambda x: model.predict(x, deterministic=True)[0]  # noqa: E731
    except ImportError:
        raise
    except Exception as err:  # the libraries' own errors for a damaged file: AssertionError, BadZipFile, EOFError, ...
        raise ValueError(
            f"{model_path}: cannot load it as the {ALGOS[algo]} model of {settings_path.name} (algo {algo!r}): "
            f"{type(err).__name__}: {err} (a truncated or damaged file?)"
        ) from err
    if settings["setup"] in STRUCTURED:  # bilevel whose escape decisions the model sets
        from uavspoof_env.agents.escape_structured import EscapeStructuredPolicy

        return EscapeStructuredPolicy(predict, settings, env, str(model_path.parent))
    return LearnedPolicy(predict, settings, env, str(model_path.parent))
