"""BenchMARL: this environment as a BenchMARL task, trained by BenchMARL's own ``Experiment`` runner.

    pip install -e ".[clients]" torch==2.13.0   # torch pinned on the same line (docs/integrations.md#install)
    python examples/benchmarl_task.py --algorithm mappo --frames 2000   # a smoke run, under a minute
    python examples/benchmarl_task.py --algorithm masac --frames 2000 --max-steps 200
    python examples/benchmarl_task.py --algorithm ippo --batched --n-envs 32 --frames 64000   # one batched world

``UAVSpoofTask`` is a BenchMARL ``Task`` enum and ``UAVSpoofClass`` its ``TaskClass``, written as
BenchMARL's own PettingZoo tasks are (``benchmarl/environments/pettingzoo/common.py``): the parallel
env through TorchRL's ``PettingZooWrapper``, one agent group ``"uav"``, the global true state
(``env.state()``) for the centralised critics, and the per-agent infos under ``("uav", "info")``,
which BenchMARL logs (the safety cost as ``collection/uav/info/cost``). With ``"batched": True``
in the task config the env is instead ``torchrl_batched.UAVSpoofTorchEnv``: the ``num_envs``
missions BenchMARL asks for are one batched world stepped in one compiled call, which BenchMARL
treats as vectorised (as it does VMAS); it collects many times faster than ``PettingZooWrapper``
envs in a ``SerialEnv`` (docs/integrations.md#install). Same observations, actions,
rewards and state; its infos are the costs and the tracking error.

Use it from Python like any BenchMARL task::

    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig
    from benchmarl_task import UAVSpoofTask

    task = UAVSpoofTask.PAPER.get_task(config={"r_effect": 30.0})  # any scenario setting
    Experiment(task=task, algorithm_config=MappoConfig.get_from_yaml(), model_config=MlpConfig.get_from_yaml(),
               critic_model_config=MlpConfig.get_from_yaml(), seed=0, config=ExperimentConfig.get_from_yaml()).run()

Algorithms: the actions are continuous, so BenchMARL's continuous-action algorithms run on it:
``mappo``, ``ippo``, ``masac``, ``isac``, ``maddpg``, ``iddpg``. The discrete-only ones (``qmix``,
``vdn``, ``iql``) refuse the task ("not compatible with the action space").

The task is not in BenchMARL's hydra registry, so ``benchmarl/run.py task=...`` does not know it;
use the Python API above (or :func:`run` below).
"""

from __future__ import annotations

import argparse
import copy
import sys
from pathlib import Path
from typing import Any, Callable

import numpy as np
from benchmarl.environments.common import Task, TaskClass
from benchmarl.experiment.callback import Callback
from torchrl.envs import EnvBase
from torchrl.envs.libs.pettingzoo import PettingZooWrapper

from uavspoof_env.agents.benchmarl import LearningTaskClass
from uavspoof_env.sim.batch import scenario_config

sys.path.insert(0, str(Path(__file__).resolve().parent))  # torchrl_batched.py, next to this file

GROUP = "uav"
# the default settings of each task (scenario settings by keyword, as uav_spoof_v0.parallel_env takes them)
# ("batched": True: the batched TorchRL env of torchrl_batched.py instead of PettingZooWrapper envs)
# ("normalize": True: observations divided by the typical size of each field, rewards scaled by REWARD_SCALE)
DEFAULTS: dict[str, dict[str, Any]] = {
    "paper": {"scenario": "paper", "batched": False, "normalize": True},
    "paper_literal": {"scenario": "paper_literal", "batched": False, "normalize": True},
    "random": {"scenario": "random", "scenario_seed": 0, "num_agents": 3, "batched": False, "normalize": True},
}
TASK_KEYS = ("batched", "normalize")  # task options; every other key is a scenario setting
# typical size of each observation field (uavspoof_env.sim.observation.FIELDS), in its SI unit
FIELD_SCALE = {"x_hat": (100, 100, 5, 5), "x_hat_gps": (100, 100, 5, 5), "target": 100, "target_velocity": 5, "goal": 100,
               "z_prev": 1e-3, "disagreement": 0.01, "d_hat": 10, "S": 10, "P": 1, "time_since_detection": 10,
               "escape_time": 10, "attacker": 100, "r_effect": 50, "time": 100}  # fmt: skip
REWARD_SCALE = 0.1
CONTINUOUS_ALGORITHMS = ("mappo", "ippo", "masac", "isac", "maddpg", "iddpg")


def observation_scale(config) -> np.ndarray:
    """``FIELD_SCALE`` laid out over the observation vector of a scenario (``"normalize"`` divides by it)."""
    from uavspoof_env.sim.observation import config_layout

    lay = config_layout(config)
    scale = np.ones(max(sl.stop for sl in lay.values()), dtype=np.float32)
    for name, sl in lay.items():
        scale[sl] = FIELD_SCALE.get(name, 1.0)
    return scale


def state_scale_of(config) -> np.ndarray:
    """The same for the global state (every UAV's ``x = [r^x, r^y, v^x, v^y]``, then every ``s``),
    which MAPPO's and MASAC's centralised critics read."""
    n = config.num_agents
    return np.concatenate([np.tile(np.asarray(FIELD_SCALE["x_hat"], np.float32), n), np.ones(n, np.float32)])


class UAVSpoofClass(LearningTaskClass):
    """How BenchMARL builds the env of a :class:`UAVSpoofTask` from its name and config. The specs,
    the group map and the action types are those of the learning interface's task class
    (:class:`uavspoof_env.agents.benchmarl.LearningTaskClass`); the env, its rendering, step limit and
    normalisation are this task's."""

    def get_env_fun(self, num_envs: int, continuous_actions: bool, seed: int | None, device) -> Callable[[], EnvBase]:
        config = copy.deepcopy(self.config)
        config.pop("normalize", None)
        if config.pop("batched", False):  # one batched world of num_envs missions: BenchMARL sees a vectorised env
            from torchrl_batched import UAVSpoofTorchEnv

            return lambda: UAVSpoofTorchEnv(n_worlds=num_envs, seed=seed, device=device, **config)

        def make() -> EnvBase:
            from uavspoof_env import uav_spoof_v0  # imported in the worker (parallel_collection=True)

            return PettingZooWrapper(
                uav_spoof_v0.parallel_env(render_mode="rgb_array", **config),
                use_mask=False,  # every UAV ends on the same step
                return_state=True,
                seed=seed,
                device=device,
            )

        return make  # not vectorised: BenchMARL batches num_envs of these in a SerialEnv/ParallelEnv

    def has_render(self, env: EnvBase) -> bool:
        return not self.config.get("batched", False)

    def scenario(self):
        """The :class:`~uavspoof_env.config.ScenarioConfig` this task flies."""
        settings = {k: v for k, v in self.config.items() if k not in ("scenario", *TASK_KEYS)}
        return scenario_config(self.config.get("scenario", "paper"), settings)

    def max_steps(self, env: EnvBase) -> int:
        return self.scenario().max_steps

    def get_env_transforms(self, env: EnvBase) -> list:
        """With ``"normalize"``: observations and the state to O(1) by a fixed scale per field,
        rewards times ``REWARD_SCALE`` (raw SI units, positions in hundreds of metres, starve the
        MLPs; BenchMARL's default networks have no input normalisation)."""
        if not self.config.get("normalize", False):
            return []
        import torch
        from torchrl.envs import ObservationNorm, RewardScaling

        cfg = self.scenario()
        scale = torch.as_tensor(observation_scale(cfg))
        state_scale = torch.as_tensor(state_scale_of(cfg))
        return [
            ObservationNorm(loc=torch.zeros_like(scale), scale=scale, in_keys=[(GROUP, "observation")], standard_normal=True),
            ObservationNorm(loc=torch.zeros_like(state_scale), scale=state_scale, in_keys=["state"], standard_normal=True),
            RewardScaling(loc=0.0, scale=REWARD_SCALE, in_keys=[(GROUP, "reward")]),
        ]


class UAVSpoofTask(Task):
    """The tasks: ``PAPER`` (the calibrated paper mission), ``PAPER_LITERAL`` (the printed numbers),
    ``RANDOM`` (a random mission, ``scenario_seed`` and ``num_agents`` in the config)."""

    PAPER = None
    PAPER_LITERAL = None
    RANDOM = None

    @staticmethod
    def associated_class():
        return UAVSpoofClass

    def get_task(self, config: dict[str, Any] | None = None) -> TaskClass:
        """The task with its defaults, updated by ``config`` (no yaml file: BenchMARL's conf folder is not ours)."""
        return UAVSpoofClass(name=self.name, config={**DEFAULTS[self.name.lower()], **(config or {})})

    def get_from_yaml(self, path: str | None = None) -> TaskClass:
        if path is None:
            return self.get_task()
        from benchmarl.utils import _read_yaml_config

        return self.get_task(_read_yaml_config(path))


class LossLog(Callback):
    """Records each training iteration's mean losses per group: ``self.losses[i]["uav"]["loss_critic"]``."""

    def __init__(self):
        super().__init__()
        self.losses: list[dict[str, dict[str, float]]] = []

    def on_train_end(self, training_td, group: str):
        row = {k: float(training_td[k].float().mean()) for k in training_td.keys() if isinstance(k, str) and k.startswith("loss")}
        if not self.losses or group in self.losses[-1]:
            self.losses.append({})
        self.losses[-1][group] = row


def experiment_config(frames: int, out: str | Path, frames_per_batch: int = 1000, n_envs: int = 2, evaluation: bool = False):
    """BenchMARL's base experiment config, sized down for a CPU: ``frames`` env-steps in iterations
    of ``frames_per_batch`` collected from ``n_envs`` envs (``PettingZooWrapper`` envs in BenchMARL's
    ``SerialEnv``, or the worlds of the batched env), csv logs in ``out``, no wandb, no rendering."""
    from benchmarl.experiment import ExperimentConfig

    cfg = ExperimentConfig.get_from_yaml()
    cfg.max_n_frames = frames
    cfg.on_policy_collected_frames_per_batch = cfg.off_policy_collected_frames_per_batch = frames_per_batch
    cfg.on_policy_n_envs_per_worker = cfg.off_policy_n_envs_per_worker = n_envs
    cfg.on_policy_minibatch_size = min(cfg.on_policy_minibatch_size, frames_per_batch)
    cfg.on_policy_n_minibatch_iters = 4
    cfg.off_policy_n_optimizer_steps = 20
    cfg.off_policy_init_random_frames = 0
    cfg.evaluation = evaluation
    cfg.evaluation_interval = frames_per_batch * max(1, frames // frames_per_batch)
    cfg.evaluation_episodes = 1
    cfg.render = False
    cfg.loggers = ["csv"]
    cfg.create_json = evaluation
    cfg.checkpoint_at_end = False
    cfg.save_folder = str(Path(out).resolve())
    Path(cfg.save_folder).mkdir(parents=True, exist_ok=True)
    return cfg


def run(
    algorithm: str = "mappo",
    frames: int = 2000,
    seed: int = 0,
    out: str | Path = "runs/benchmarl",
    task: str = "paper",
    callbacks=(),
    config=None,
    **settings,
):
    """Train ``algorithm`` on a task through BenchMARL's ``Experiment``; ``settings`` go to the env
    (``max_steps=200``, ``r_effect=30.0``). Returns the finished experiment."""
    from benchmarl.algorithms import algorithm_config_registry
    from benchmarl.experiment import Experiment
    from benchmarl.models.mlp import MlpConfig

    if algorithm not in algorithm_config_registry:
        raise ValueError(f"algorithm: unknown {algorithm!r}; BenchMARL has {sorted(algorithm_config_registry)}")
    experiment = Experiment(
        task=UAVSpoofTask[task.upper()].get_task(settings),
        algorithm_config=algorithm_config_registry[algorithm].get_from_yaml(),
        model_config=MlpConfig.get_from_yaml(),
        critic_model_config=MlpConfig.get_from_yaml(),
        seed=seed,
        config=config if config is not None else experiment_config(frames, out),
        callbacks=list(callbacks),
    )
    experiment.run()
    return experiment


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--algorithm",
        default="mappo",
        help=f"a BenchMARL algorithm, continuous ones: {', '.join(CONTINUOUS_ALGORITHMS)} (default mappo)",
    )
    p.add_argument("--task", default="paper", choices=sorted(DEFAULTS), help="default paper")
    p.add_argument("--frames", type=int, default=2000, help="env-steps to train for (default 2000)")
    p.add_argument(
        "--max-steps", type=int, default=200, help="episode step limit (default 200; the paper scenario's own is 3000)"
    )
    p.add_argument("--seed", type=int, default=0, help="default 0")
    p.add_argument(
        "--batched", action="store_true", help="one batched world (torchrl_batched.py) instead of PettingZooWrapper envs"
    )
    p.add_argument("--n-envs", type=int, default=2, help="envs collected from, or worlds of the batched env (default 2)")
    p.add_argument("--frames-per-batch", type=int, default=1000, help="frames collected per iteration (default 1000)")
    p.add_argument("--out", default="runs/benchmarl", help="folder for BenchMARL's csv logs (default runs/benchmarl)")
    a = p.parse_args()
    cfg = experiment_config(a.frames, a.out, a.frames_per_batch, a.n_envs)
    exp = run(a.algorithm, a.frames, a.seed, a.out, a.task, config=cfg, max_steps=a.max_steps, batched=a.batched)
    print(
        f"{a.algorithm}: {exp.total_frames} frames, {exp.n_iters_performed} iterations, last mean return {exp.mean_return:.3f}; logs in {exp.folder_name}"
    )
