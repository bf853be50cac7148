"""Learned policies under the project's policy interface."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from agents.envs import residual_action
from agents.features import features
from uavspoof_env.policy import Policy


class LearnedPolicy(Policy):
    """A trained SB3 model flying every UAV (parameter sharing). ``residual`` models correct the
    bi-level baseline's acceleration (:func:`agents.envs.residual_action`)."""

    def __init__(self, model, settings: dict, env=None, path: str = ""):
        self.model, self.settings, self.path = model, settings, path
        self.name = Path(path).name or f"{settings['algo']}_{settings['setup']}"
        self.residual = settings["setup"] == "residual"
        self.base: Policy | None = None  # the residual models' bi-level baseline
        if env is not None:
            self.bind(env)

    def bind(self, env) -> "LearnedPolicy":
        """Attach to an environment (its team size and, for residual models, its mission)."""
        super().__init__(env)
        if self.residual:
            from baselines.bilevel import BiLevel

            self.base = BiLevel(env)
        return self

    def reset(self, seed: int | None = None) -> None:
        if self.base is not None:
            self.base.reset(seed)

    def stats(self) -> dict:
        return self.base.stats() if self.base is not None else {}

    def act_array(self, obs: np.ndarray) -> np.ndarray:
        x = features(obs, len(self.agents), self.config.max_degree)
        if self.residual:
            assert self.base is not None, "a residual policy flies after bind(env)"
            base = self.base.act_array(obs)
            x = np.concatenate([x, base], axis=1)
        a, _ = self.model.predict(x.astype(np.float32), deterministic=True)
        a = np.clip(a, -1.0, 1.0)
        return residual_action(base, a) if self.residual else a


def model_files(path: str | Path) -> tuple[Path, Path]:
    """``(model, settings.json)`` of ``DIR`` (its ``model.zip``, or ``model/``, the final RLlib
    checkpoint of ``--algo rllib-ppo``) or of a ``.zip`` next to its settings."""
    p = Path(path)
    if p.is_dir() and (p / "model" / "rllib_checkpoint.json").exists():
        model_path = p / "model"
    elif p.name == "model" and (p / "rllib_checkpoint.json").exists():
        model_path = p
    else:
        model_path = p / "model.zip" if p.is_dir() else p
    settings_path = model_path.parent / "settings.json"
    if not model_path.exists() or not settings_path.exists():
        raise ValueError(f"policy: no model.zip (or RLlib model/) with settings.json at {str(path)!r}")
    return model_path, settings_path


def load_policy(path: str | Path, env=None):
    """Load a trained policy from its run folder: SB3's ``DIR/model.zip`` (or a ``.zip`` next to
    its ``settings.json``), or RLlib's ``DIR/model/`` (:class:`agents.rllib.RLlibPolicy`, needs the
    ``ray`` extra)."""
    model_path, settings_path = model_files(path)
    settings = json.loads(settings_path.read_text())
    if settings["algo"] == "rllib-ppo":
        from agents.rllib import RLlibPolicy

        return RLlibPolicy(model_path, settings, env)
    from stable_baselines3 import PPO, SAC

    algos: dict[str, type[PPO] | type[SAC]] = {"ppo": PPO, "sac": SAC}
    model = algos[settings["algo"]].load(model_path, device="cpu")
    return LearnedPolicy(model, settings, env, str(model_path.parent))
