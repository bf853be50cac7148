"""BenchMARL on the learning interface: ``uavspoof train --algo mappo|ippo|masac``.

The task is :class:`~uavspoof_env.learning.batch.LearningBatch` on the training missions
(:func:`uavspoof_env.agents.envs.training_sampler`) as one batched TorchRL env (:class:`LearningTorchEnv`):
BenchMARL treats it as vectorised, as it does VMAS. One agent group ``"uav"``; each UAV observes
its features; the centralised critics of MAPPO and MASAC read ``"state"``, every UAV's features
side by side (targets, detector, zone and time-to-deadline of the whole team, as on board).

Algorithm settings that differ from BenchMARL's yaml defaults, and why:

- ``use_tanh_normal=False``: TorchRL 0.11 estimates a TanhNormal's entropy by sampling, and a
  saturated tanh gives an infinite log-probability (the losses went NaN); a plain Normal has an
  exact entropy, and the environment clips actions to [-1, 1];
- ``scale_mapping="biased_softplus_0.35"``: the policy starts with a standard deviation of 0.35
  (SB3's ``log_std_init = -1``) instead of 1, which flew the UAVs so far from their paths that the
  virtual targets waited and episodes ran to the step limit;
- the rewards are the learning interface's, bounded per decision, so no reward scaling is needed;
- 5 passes over each batch of 100 decisions of every world (6,400 frames at 64 worlds) in
  minibatches of 320 frames (the defaults, 45 passes of 400 frames, cost about 8 times more per
  frame on a CPU), and two hidden layers of 64 units for the policy and the critic, as the SB3
  and RLlib rows (BenchMARL's default is 256).

Writes ``--out``: ``settings.json``, ``curve.csv`` (per iteration: frames, mean episodic return
and cost per UAV of the episodes that ended), ``training_curve.png``, ``policy.pt`` (the policy
module, loaded by :func:`benchmarl_predict`) and BenchMARL's own logs under ``benchmarl/``.
A run whose parameters turn non-finite stops with an error naming the iteration.
"""

from __future__ import annotations

import copy
import csv
import json
import math
import platform
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch
from benchmarl.environments.common import Task, TaskClass
from benchmarl.experiment.callback import Callback
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from uavspoof_env.learning.batch import FEATURE_BOUND, LearningBatch

GROUP = "uav"
ALGORITHMS = ("mappo", "ippo", "masac")
DEFAULT_TASK: dict[str, Any] = {
    "decision_interval": 5,
    "num_agents": 3,
    "coordination": "policy",
    "setup": "end_to_end",
    "escape_structure": None,  # the escape-structured set-up's action mapping (its defaults)
}


class LearningTorchEnv(EnvBase):
    """``n_worlds`` training missions of the learning interface as a batched TorchRL env
    (``batch_size = (n_worlds,)``): ``("uav", "observation")`` ``(n_worlds, N, F)``, ``("uav",
    "action")`` ``(n_worlds, N, 3)``, ``("uav", "reward")`` ``(n_worlds, N, 1)``, ``("uav", "info",
    "cost")`` ``(n_worlds, N)``, ``"state"`` ``(n_worlds, N F)`` and ``done``/``terminated``/
    ``truncated`` ``(n_worlds, 1)``. Worlds that end are reset through TorchRL's ``"_reset"`` mask."""

    def __init__(
        self,
        n_worlds: int = 8,
        seed: int | None = None,
        device="cpu",
        decision_interval: int = 5,
        num_agents: int = 3,
        coordination: str = "policy",
        setup: str = "end_to_end",
        escape_structure: dict | None = None,
    ):
        from uavspoof_env.agents.envs import training_sampler
        from uavspoof_env.agents.residual import BASED, SHIELD, STRUCTURED, BaselinePool, check_setup

        super().__init__(device=device, batch_size=torch.Size([n_worlds]))
        common: dict[str, Any] = dict(
            autoreset=False, scenario_seed=0 if seed is None else seed, num_agents=num_agents, coordination=coordination
        )
        self.batch: LearningBatch
        if check_setup(setup) in STRUCTURED:  # the baseline whose escape decisions the learner sets
            from uavspoof_env.agents.escape_structured import EscapeBatch, EscapeStructure

            structure = EscapeStructure.from_settings(escape_structure)
            self.batch = EscapeBatch(
                n_worlds, "random", training_sampler(num_agents), seed, decision_interval, structure=structure, **common
            )
        else:
            # a correction over the bi-level baseline, as the SB3 residual rows
            base = BaselinePool if setup in BASED else None
            self.batch = LearningBatch(
                n_worlds,
                "random",
                training_sampler(num_agents),
                seed,
                decision_interval,
                base=base,
                shield=SHIELD.get(setup, False),
                **common,
            )
        E, N, F, A = n_worlds, self.batch.n_agents, self.batch.obs_dim, self.batch.action_dim
        self.agent_names = list(self.batch.agent_names)
        self.group_map = {GROUP: list(self.agent_names)}
        info = Composite({"cost": Unbounded((E, N), dtype=torch.float32, device=device)}, shape=(E, N))
        self.observation_spec = Composite(
            {
                GROUP: Composite(
                    {
                        "observation": Bounded(-FEATURE_BOUND, FEATURE_BOUND, (E, N, F), dtype=torch.float32, device=device),
                        "info": info,
                    },
                    shape=(E, N),
                ),
                "state": Bounded(-FEATURE_BOUND, FEATURE_BOUND, (E, N * F), dtype=torch.float32, device=device),
            },
            shape=(E,),
        )
        self.action_spec = Composite(
            {GROUP: Composite({"action": Bounded(-1.0, 1.0, (E, N, A), dtype=torch.float32, device=device)}, shape=(E, N))},
            shape=(E,),
        )
        self.reward_spec = Composite(
            {GROUP: Composite({"reward": Unbounded((E, N, 1), dtype=torch.float32, device=device)}, shape=(E, N))}, shape=(E,)
        )
        flag = Categorical(2, (E, 1), dtype=torch.bool, device=device)
        self.done_spec = Composite({"done": flag.clone(), "terminated": flag.clone(), "truncated": flag.clone()}, shape=(E,))

    def _set_seed(self, seed: int | None):
        self.batch.world.seed(seed)
        return seed

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        mask = None if tensordict is None else tensordict.get("_reset", None)
        if mask is None or bool(mask.all()):
            feats = self.batch.reset()
        else:
            feats = self.batch.reset_worlds(np.flatnonzero(mask.reshape(-1).cpu().numpy()))
        out = self._data(feats, np.zeros((self.batch.n_worlds, self.batch.n_agents)))
        no = torch.zeros((*self.batch_size, 1), dtype=torch.bool, device=self.device)
        out.update({"done": no, "terminated": no.clone(), "truncated": no.clone()})
        return out

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        a = tensordict.get((GROUP, "action")).detach().cpu().numpy().astype(np.float64)
        res = self.batch.step(a.reshape(self.batch.num_envs, -1))  # refuses NaN/inf by agent and world
        out = self._data(res["features"], res["cost"])
        out.set((GROUP, "reward"), torch.as_tensor(res["reward"][..., None], dtype=torch.float32, device=self.device))
        term = torch.as_tensor(res["terminated"], device=self.device).reshape(-1, 1)
        trunc = torch.as_tensor(res["truncated"], device=self.device).reshape(-1, 1)
        out.update({"done": term | trunc, "terminated": term, "truncated": trunc})
        return out

    def _data(self, feats: np.ndarray, cost: np.ndarray) -> TensorDict:
        E, N = self.batch.n_worlds, self.batch.n_agents
        f = torch.as_tensor(feats.reshape(E, N, -1), dtype=torch.float32, device=self.device)
        group = TensorDict(
            {
                "observation": f,
                "info": TensorDict({"cost": torch.as_tensor(cost, dtype=torch.float32, device=self.device)}, (E, N)),
            },
            batch_size=(E, N),
        )
        return TensorDict({GROUP: group, "state": f.reshape(E, -1)}, batch_size=self.batch_size, device=self.device)


class LearningTaskClass(TaskClass):
    """How BenchMARL builds the task's env (written as BenchMARL's own VMAS tasks are)."""

    def get_env_fun(self, num_envs: int, continuous_actions: bool, seed: int | None, device) -> Callable[[], EnvBase]:
        config = dict(self.config)
        return lambda: LearningTorchEnv(n_worlds=num_envs, seed=seed, device=device, **config)

    def supports_continuous_actions(self) -> bool:
        return True

    def supports_discrete_actions(self) -> bool:
        return False

    def has_render(self, env: EnvBase) -> bool:
        return False

    def max_steps(self, env: EnvBase) -> int:
        return math.ceil(2.0 / min(m.rho for m in env.batch.missions) / self.config["decision_interval"]) + 1

    def group_map(self, env: EnvBase) -> dict[str, list[str]]:
        return env.group_map

    def observation_spec(self, env: EnvBase) -> Composite:
        return self._only(env, "observation")

    def info_spec(self, env: EnvBase) -> Composite | None:
        return self._only(env, "info")

    def state_spec(self, env: EnvBase) -> Composite | None:
        return Composite({"state": env.full_observation_spec_unbatched["state"].clone()})

    def action_mask_spec(self, env: EnvBase) -> Composite | None:
        return None

    def action_spec(self, env: EnvBase) -> Composite:
        return env.full_action_spec_unbatched

    @staticmethod
    def env_name() -> str:
        return "uavspoof"

    @staticmethod
    def _only(env: EnvBase, key: str) -> Composite:
        spec = env.full_observation_spec_unbatched.clone()
        for group in env.group_map:
            for k in list(spec[group].keys()):
                if k != key:
                    del spec[group][k]
        if "state" in spec.keys():
            del spec["state"]
        return spec


class LearningTask(Task):
    """``TRAINING``: the learning interface on the training missions."""

    TRAINING = None

    @staticmethod
    def associated_class():
        return LearningTaskClass

    def get_task(self, config: dict[str, Any] | None = None) -> TaskClass:
        return LearningTaskClass(name=self.name, config={**DEFAULT_TASK, **(config or {})})

    def get_from_yaml(self, path: str | None = None) -> TaskClass:
        return self.get_task()


class Curve(Callback):
    """Per iteration: the mean episodic return and cost per UAV of the episodes that ended in the
    batch (running sums carried across batches), appended to ``curve.csv`` as they come; stops the
    run with an error when a parameter turns non-finite."""

    def __init__(self, path: Path, bar=None):
        super().__init__()
        self.path, self.bar = path, bar
        self.rows: list[dict] = []
        self._ret: torch.Tensor | None = None
        self._cost: torch.Tensor | None = None

    def on_batch_collected(self, batch: TensorDictBase):
        r = batch.get(("next", GROUP, "reward"))[..., 0]  # (E, T, N)
        c = batch.get(("next", GROUP, "info", "cost"))
        done = batch.get(("next", "done"))[..., 0]  # (E, T)
        if self._ret is None:
            self._ret = torch.zeros(r.shape[0], r.shape[2])
            self._cost = torch.zeros_like(self._ret)
        assert self._cost is not None
        returns, costs = [], []
        for t in range(r.shape[1]):
            self._ret += r[:, t]
            self._cost += c[:, t]
            for e in torch.nonzero(done[:, t]).reshape(-1).tolist():
                returns.append(float(self._ret[e].mean()))
                costs.append(float(self._cost[e].mean()))
                self._ret[e] = 0.0
                self._cost[e] = 0.0
        frames = int(self.experiment.total_frames)
        row = {
            "iteration": int(self.experiment.n_iters_performed),
            "frames": frames,
            "decisions": frames * r.shape[2],
            "episodes": len(returns),
            "return": float(np.mean(returns)) if returns else "",
            "cost": float(np.mean(costs)) if costs else "",
        }
        self.rows.append(row)
        new = not self.path.exists()
        with self.path.open("a", newline="") as fh:
            w = csv.DictWriter(fh, list(row))
            if new:
                w.writeheader()
            w.writerow(row)
        if self.bar is not None:
            self.bar.update(batch.numel())

    def on_train_end(self, training_td, group: str):
        for name, p in self.experiment.policy.named_parameters():
            if not bool(torch.isfinite(p).all()):
                raise FloatingPointError(f"{name}: non-finite parameters after iteration {self.experiment.n_iters_performed}")

    def __getstate__(self):  # BenchMARL pickles its callbacks with the config
        return {}


def algorithm_config(algo: str, initial_std: float = 0.35):
    from benchmarl.algorithms import IppoConfig, MappoConfig, MasacConfig

    cfg = {"mappo": MappoConfig, "ippo": IppoConfig, "masac": MasacConfig}[algo].get_from_yaml()
    cfg.use_tanh_normal = False
    cfg.scale_mapping = f"biased_softplus_{initial_std}"  # 0.35 by default, as SB3's log_std_init = -1
    return cfg


def experiment_config(frames: int, out: Path, n_worlds: int, algo: str):
    from benchmarl.experiment import ExperimentConfig

    cfg = ExperimentConfig.get_from_yaml()
    cfg.max_n_frames = frames
    cfg.lr = 3e-4
    cfg.gamma = 0.99
    cfg.on_policy_collected_frames_per_batch = n_worlds * 100
    cfg.on_policy_n_envs_per_worker = n_worlds
    cfg.on_policy_n_minibatch_iters = 5
    cfg.on_policy_minibatch_size = n_worlds * 5
    cfg.off_policy_collected_frames_per_batch = n_worlds * 25
    cfg.off_policy_n_envs_per_worker = n_worlds
    cfg.off_policy_n_optimizer_steps = 50
    cfg.off_policy_train_batch_size = 256
    cfg.off_policy_memory_size = 200_000
    cfg.evaluation = False
    cfg.render = False
    cfg.loggers = ["csv"]
    cfg.create_json = False
    cfg.checkpoint_at_end = False
    cfg.save_folder = str((out / "benchmarl").resolve())
    Path(cfg.save_folder).mkdir(parents=True, exist_ok=True)
    return cfg


def train(
    algo: str,
    frames: int,
    seed: int,
    out: str | Path,
    n_worlds: int = 64,
    decision_interval: int = 5,
    progress_bar: bool = True,
    coordination: str = "policy",
    setup: str = "end_to_end",
    escape_structure: dict | None = None,
) -> Path:
    """Train ``algo`` for ``frames`` world-decisions (every UAV of one world deciding once is one
    frame) and write the run folder (module docstring). ``setup="residual"`` (``"shielded"``, ``"engaged"``) learns a correction
    over the bi-level baseline (:class:`uavspoof_env.agents.residual.BaselinePool`), starting with a standard
    deviation of 0.2 instead of 0.35 so that the first rollouts fly close to the baseline; so does
    ``"escape_structured"`` (its action sets the baseline's escape decisions,
    :mod:`uavspoof_env.agents.escape_structured`; ``escape_structure`` its mapping's fields)."""
    from benchmarl.experiment import Experiment
    from benchmarl.models.mlp import MlpConfig
    from tqdm import tqdm

    if algo not in ALGORITHMS:
        raise ValueError(f"algo: must be one of {ALGORITHMS}, got {algo!r}")
    from uavspoof_env.agents.residual import OVER_BASELINE, STRUCTURED, check_setup

    check_setup(setup)
    structure = None
    if setup in STRUCTURED:
        from uavspoof_env.agents.escape_structured import EscapeStructure

        structure = EscapeStructure.from_settings(escape_structure).as_dict()  # names a bad field
    elif escape_structure is not None:
        raise ValueError(f"escape_structure: only for setup 'escape_structured', got setup {setup!r}")
    torch.set_num_threads(1)
    out = Path(out)
    if (out / "policy.pt").exists() or (out / "curve.csv").exists():
        raise ValueError(f"out: {out} holds an earlier BenchMARL run; choose another folder (BenchMARL runs do not resume here)")
    out.mkdir(parents=True, exist_ok=True)
    settings: dict[str, Any] = {
        "algo": algo,
        "setup": setup,
        "library": "benchmarl",
        "frames": frames,
        "seed": seed,
        "n_worlds": n_worlds,
        "num_agents": DEFAULT_TASK["num_agents"],
        "interface": "uav_spoof_v1",
        "decision_interval": decision_interval,
        "coordination": coordination,
        "escape_structure": structure,
        "machine": platform.platform(),
        "torch": torch.__version__,
    }
    (out / "settings.json").write_text(json.dumps(settings, indent=2))
    bar = tqdm(total=frames, unit="frame", desc=f"{algo} seed {seed}") if progress_bar else None
    curve = Curve(out / "curve.csv", bar)
    model = MlpConfig.get_from_yaml()
    model.num_cells = [64, 64]
    task_config = {
        "decision_interval": decision_interval,
        "coordination": coordination,
        "setup": setup,
        "escape_structure": structure,
    }
    task = LearningTask.TRAINING.get_task(task_config)  # type: ignore[attr-defined]
    exp = Experiment(
        task=task,
        algorithm_config=algorithm_config(algo, 0.2 if setup in OVER_BASELINE else 0.35),
        model_config=model,
        critic_model_config=copy.deepcopy(model),
        seed=seed,
        config=experiment_config(frames, out, n_worlds, algo),
        callbacks=[curve],
    )
    t0 = time.perf_counter()
    exp.run()
    if bar is not None:
        bar.close()
    settings.update(
        {
            "algorithm_config": {k: str(v) for k, v in vars(exp.algorithm_config).items()},
            "trained_frames": int(exp.total_frames),
            "iterations": int(exp.n_iters_performed),
            "wall_s": time.perf_counter() - t0,
        }
    )
    torch.save({"policy": exp.policy, "n_agents": DEFAULT_TASK["num_agents"]}, out / "policy.pt")
    (out / "settings.json").write_text(json.dumps(settings, indent=2))
    plot_curve(out)
    return out / "policy.pt"


def plot_curve(out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [r for r in csv.DictReader((out / "curve.csv").open()) if r["return"]]
    if not rows:
        from uavspoof_env.agents.train import no_episode_message

        print(no_episode_message(out))
        return
    x = [float(r["decisions"]) for r in rows]
    fig, axes = plt.subplots(1, 2, figsize=(10, 3))
    axes[0].plot(x, [float(r["return"]) for r in rows])
    axes[1].plot(x, [float(r["cost"]) for r in rows])
    for ax, label in zip(axes, ("mean episode return per UAV", "mean episodic cost per UAV")):
        ax.set_xlabel("agent-steps (decisions of every UAV)")
        ax.set_ylabel(label)
    fig.suptitle(out.name)
    fig.savefig(out / "training_curve.png", dpi=120, bbox_inches="tight")
    plt.close(fig)


def benchmarl_predict(model_path: Path, settings: dict) -> Callable[[np.ndarray], np.ndarray]:
    """The deterministic action of a saved BenchMARL policy for features ``(N, F)``, any ``N``:
    the policy shares its parameters across UAVs and is not centralised, so the UAVs are flown in
    groups of the training team's size (the last padded)."""
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    saved = torch.load(model_path, map_location="cpu", weights_only=False)
    module, n = saved["policy"], int(saved["n_agents"])

    def predict(x: np.ndarray) -> np.ndarray:
        N, F = x.shape
        groups = -(-N // n)
        padded = np.zeros((groups * n, F), np.float32)
        padded[:N] = x
        obs = torch.as_tensor(padded.reshape(groups, n, F))
        td = TensorDict({GROUP: TensorDict({"observation": obs}, [groups, n])}, [groups])
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            a = module(td).get((GROUP, "action"))
        return a.reshape(groups * n, -1)[:N].numpy().astype(float)

    return predict


def main(args) -> int:
    from uavspoof_env.agents.train import parse_escape

    frames = max(1, args.timesteps // DEFAULT_TASK["num_agents"])  # --timesteps counts agent-steps
    train(
        args.algo,
        frames,
        args.seed,
        args.out,
        n_worlds=args.n_worlds,
        decision_interval=args.decision_interval,
        coordination=args.coordination,
        setup=args.setup,
        escape_structure=parse_escape(getattr(args, "escape", None)),
    )
    print(f"saved {args.out}/policy.pt")
    return 0
