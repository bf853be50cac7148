"""The client-library examples in ``examples/`` run, briefly, and do what they say.

Each test skips when its library is missing (``pip install -e ".[clients]"`` brings TorchRL,
BenchMARL and Tianshou; SB3 and SuperSuit come with ``[train]``).
"""

import importlib
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
sys.path.insert(0, str(EXAMPLES))  # the examples import each other as scripts do (torchrl_batched)


def _example(name: str):
    """``examples/NAME.py`` as module ``NAME`` (the folder is not a package): importable by name, so
    what it defines pickles (BenchMARL pickles its task)."""
    return importlib.import_module(name)


def _finite(values) -> bool:
    values = list(values)
    return bool(values) and all(math.isfinite(float(v)) for v in values)


# TorchRL ---------------------------------------------------------------------------------------------
def test_torchrl_pettingzoo_wrapper_policy_and_gym_ids():
    pytest.importorskip("torchrl")
    ex = _example("torchrl_pettingzoo")
    out = ex.main(steps=150, seed=0, max_steps=60)  # check_env_specs runs inside, on all three envs
    td = out["rollout"]
    assert td.batch_size == (150,)
    assert td["uav", "observation"].shape == (150, 3, 42)
    action = td["uav", "action"]
    assert action.shape == (150, 3, 3) and float(action.abs().max()) <= 1.0
    assert out["episodes"] == 2  # 150 steps of 60-step episodes: the rollout reset itself twice
    assert np.isfinite(td["next", "uav", "reward"].numpy()).all()
    assert out["gym"] == {"UAVSpoof-Centralized-v0": ((70, 126), (70, 9)), "UAVSpoof-SingleAgent-v0": ((70, 42), (70, 3))}


def test_torchrl_seeded_rollouts_repeat():
    torch = pytest.importorskip("torch")
    pytest.importorskip("torchrl")
    ex = _example("torchrl_pettingzoo")

    def rollout():
        torch.manual_seed(1)
        env = ex.make_env(seed=3, max_steps=40)
        policy = ex.make_policy(env)
        with torch.no_grad():
            return env.rollout(50, policy, break_when_any_done=False)

    a, b = rollout(), rollout()
    assert torch.equal(a["uav", "observation"], b["uav", "observation"])
    assert torch.equal(a["uav", "action"], b["uav", "action"])


def test_torchrl_batched_env_specs_and_partial_resets():
    pytest.importorskip("torchrl")
    ex = _example("torchrl_batched")
    out = ex.main(n_worlds=4, steps=120, seed=0, max_steps=50)  # check_env_specs inside
    td = out["rollout"]
    assert td.batch_size == (4, 120) and td["uav", "observation"].shape == (4, 120, 3, 42)
    assert td["state"].shape == (4, 120, 15) and td["uav", "info", "cost"].shape == (4, 120, 3)
    assert out["episodes"] == 8  # each world ended at steps 50 and 100 and was reset alone
    done = td["next", "done"][..., 0]
    assert done[:, 49].all() and done[:, 99].all() and int(done.sum()) == 8


def test_torchrl_batched_env_flies_the_pettingzoo_episode():
    """One world of the batched env, seeded like the parallel env, gives its observations and rewards."""
    torch = pytest.importorskip("torch")
    pytest.importorskip("torchrl")
    from tensordict import TensorDict

    from uavspoof_env import uav_spoof_v0

    ex = _example("torchrl_batched")
    rng = np.random.default_rng(7)
    actions = rng.uniform(-1, 1, (30, 3, 3)).astype(np.float32)
    par = uav_spoof_v0.parallel_env(r_effect=30.0)
    obs, _ = par.reset(seed=11)
    env = ex.UAVSpoofTorchEnv(n_worlds=1, seed=11, r_effect=30.0)
    td = env.reset()
    for a in actions:
        assert np.array_equal(td["uav", "observation"][0].numpy(), np.stack([obs[k] for k in par.possible_agents]))
        obs, rew, *_ = par.step(dict(zip(par.possible_agents, a)))
        td["uav", "action"] = torch.as_tensor(a)[None]
        nxt = env.step(td)["next"]
        assert np.allclose(nxt["uav", "reward"][0, :, 0].numpy(), [rew[k] for k in par.possible_agents], rtol=1e-6)
        td = TensorDict({"uav": nxt["uav"].exclude("reward")}, batch_size=[1])


# BenchMARL -------------------------------------------------------------------------------------------
def test_benchmarl_mappo_runs_through_the_experiment_runner(tmp_path):
    pytest.importorskip("benchmarl")
    ex = _example("benchmarl_task")
    log = ex.LossLog()
    cfg = ex.experiment_config(frames=400, out=tmp_path, frames_per_batch=200, n_envs=2)
    exp = ex.run("mappo", seed=0, config=cfg, callbacks=[log], max_steps=60)
    assert exp.n_iters_performed == 2 and exp.total_frames == 400
    assert exp.group_map == {"uav": ["uav_0", "uav_1", "uav_2"]}
    assert len(log.losses) == 2 and sorted(log.losses[0]["uav"]) == ["loss_critic", "loss_entropy", "loss_objective"]
    assert all(_finite(it["uav"].values()) for it in log.losses)
    assert math.isfinite(exp.mean_return)
    assert list(Path(exp.folder_name).rglob("*.csv"))  # BenchMARL's csv logger wrote its scalars


def test_benchmarl_mappo_on_the_batched_world(tmp_path):
    pytest.importorskip("benchmarl")
    ex = _example("benchmarl_task")
    log = ex.LossLog()
    cfg = ex.experiment_config(frames=1600, out=tmp_path, frames_per_batch=800, n_envs=16)
    exp = ex.run("mappo", seed=0, config=cfg, callbacks=[log], max_steps=40, batched=True)
    assert exp.test_env.batch_size == (cfg.evaluation_episodes,)  # BenchMARL took it as vectorised
    assert exp.n_iters_performed == 2 and exp.total_frames == 1600
    assert all(_finite(it["uav"].values()) for it in log.losses)
    assert math.isfinite(exp.mean_return)  # 50 steps per world per iteration: episodes of 40 ended


@pytest.mark.parametrize("batched", [False, True])
def test_benchmarl_task_normalises_observations_and_rewards(batched):
    torch = pytest.importorskip("torch")
    pytest.importorskip("benchmarl")
    from torchrl.envs import Compose, TransformedEnv

    ex = _example("benchmarl_task")
    task = ex.UAVSpoofTask.PAPER.get_task({"max_steps": 20, "batched": batched})
    raw = task.get_env_fun(num_envs=2, continuous_actions=True, seed=0, device="cpu")()
    env = TransformedEnv(raw, Compose(*task.get_env_transforms(raw)))

    def first_step(e):  # reset, then one step of zero actions (same seed: the same mission and noise)
        e.set_seed(0)
        td = e.reset()
        td["uav", "action"] = torch.zeros(e.full_action_spec["uav", "action"].shape)
        return td["uav", "observation"], e.step(td)["next", "uav", "reward"]

    (obs, reward), (raw_obs, raw_reward) = first_step(env), first_step(raw)
    scale = torch.as_tensor(ex.observation_scale(task.scenario()))
    assert torch.allclose(obs, raw_obs / scale) and torch.allclose(reward, raw_reward * ex.REWARD_SCALE)
    assert float(obs.abs().max()) < 10.0 < float(raw_obs.abs().max())  # O(1); raw positions are hundreds of metres
    assert task.max_steps(env) == 20


@pytest.mark.parametrize("algorithm", ["ippo", "masac", "isac", "maddpg", "iddpg"])
def test_benchmarl_other_continuous_algorithms_set_up(tmp_path, algorithm):
    pytest.importorskip("benchmarl")
    from benchmarl.algorithms import algorithm_config_registry
    from benchmarl.experiment import Experiment
    from benchmarl.models.mlp import MlpConfig

    ex = _example("benchmarl_task")
    exp = Experiment(
        task=ex.UAVSpoofTask.PAPER.get_task({"max_steps": 50}),
        algorithm_config=algorithm_config_registry[algorithm].get_from_yaml(),
        model_config=MlpConfig.get_from_yaml(),
        critic_model_config=MlpConfig.get_from_yaml(),
        seed=0,
        config=ex.experiment_config(frames=100, out=tmp_path, frames_per_batch=100),
    )
    assert exp.continuous_actions
    td = exp.policy(exp.test_env.reset())  # the algorithm's policy acts on the task's observations
    assert td["uav", "action"].shape == (3, 3)


def test_benchmarl_masac_one_iteration(tmp_path):
    pytest.importorskip("benchmarl")
    ex = _example("benchmarl_task")
    log = ex.LossLog()
    cfg = ex.experiment_config(frames=100, out=tmp_path, frames_per_batch=100, n_envs=1)
    cfg.off_policy_n_optimizer_steps = 2
    cfg.off_policy_train_batch_size = 32
    exp = ex.run("masac", seed=0, config=cfg, callbacks=[log], max_steps=50)
    assert exp.n_iters_performed == 1 and len(log.losses) == 1
    assert {"loss_actor", "loss_qvalue"} <= set(log.losses[0]["uav"]) and _finite(log.losses[0]["uav"].values())


def test_benchmarl_discrete_algorithms_refuse_the_task(tmp_path):
    pytest.importorskip("benchmarl")
    ex = _example("benchmarl_task")
    with pytest.raises(ValueError, match="not compatible"):
        ex.run("qmix", config=ex.experiment_config(frames=100, out=tmp_path, frames_per_batch=100), max_steps=50)


# Tianshou --------------------------------------------------------------------------------------------
def test_tianshou_ppo_on_the_centralised_id_in_subprocesses():
    pytest.importorskip("tianshou")
    ex = _example("tianshou_ppo")
    result, logger, algorithm = ex.centralised_ppo(steps=600, seed=0, n_envs=2, max_steps=100)
    assert result.train_step >= 600 and result.update_step == 2
    assert result.train_episode == 6  # 300 steps per worker in 100-step episodes
    assert _finite(ex.last_losses(logger).values())
    assert all(np.isfinite(p.detach().numpy()).all() for p in algorithm.parameters())


def test_tianshou_pettingzoo_wrapper_on_the_aec_env():
    pytest.importorskip("tianshou")
    ex = _example("tianshou_ppo")
    result, logger, marl = ex.pettingzoo_ppo(steps=600, seed=0, max_steps=50)
    assert result.train_step >= 600 and result.update_step == 2
    assert result.train_episode == 4  # 600 agent turns = 200 env steps = four 50-step episodes
    losses = ex.last_losses(logger)
    assert sorted(losses) == ["uav_0/loss", "uav_1/loss", "uav_2/loss"] and _finite(losses.values())


# SB3 ------------------------------------------------------------------------------------------------
def _params(model) -> np.ndarray:
    return np.concatenate([p.detach().numpy().ravel() for p in model.policy.parameters()])


def test_sb3_native_vecenv_ppo():
    pytest.importorskip("stable_baselines3")
    ex = _example("sb3_ppo")
    model = ex.native_ppo(steps=768, seed=0, n_worlds=2, max_steps=100)
    assert model.n_envs == 6 and model.num_timesteps == 768
    assert len(model.ep_info_buffer) == 6  # 128 steps each: every UAV of both worlds ended one episode
    assert np.isfinite(_params(model)).all()


def test_sb3_supersuit_seed_workaround_repeats_a_run():
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("supersuit")
    ex = _example("sb3_ppo")
    a, b = (ex.supersuit_ppo(steps=384, seed=5, n_copies=1, max_steps=100) for _ in range(2))
    assert a.n_envs == 3 and a.num_timesteps == 384
    assert np.array_equal(_params(a), _params(b))  # seeded by the workaround: the same run twice


def test_supersuit_still_refuses_ppo_seed():
    """The bug the SB3 example documents; if SuperSuit fixes it, the workaround can go."""
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("supersuit")
    from stable_baselines3 import PPO

    ex = _example("sb3_ppo")
    try:
        PPO("MlpPolicy", ex.supersuit_env(1, 50), seed=0, n_steps=64, batch_size=64)
    except AttributeError as err:
        assert "seed" in str(err)
    else:
        pytest.skip("SuperSuit now accepts PPO(seed=...): drop the workaround from examples/sb3_ppo.py and the README")


# As scripts ------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "script, module",
    [
        ("torchrl_pettingzoo", "torchrl"),
        ("torchrl_batched", "torchrl"),
        ("benchmarl_task", "benchmarl"),
        ("tianshou_ppo", "tianshou"),
        ("sb3_ppo", "supersuit"),
    ],
)
def test_scripts_show_their_help_in_a_fresh_process(script, module):
    pytest.importorskip(module)
    out = subprocess.run([sys.executable, str(EXAMPLES / f"{script}.py"), "--help"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "--seed" in out.stdout
