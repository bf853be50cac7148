"""TorchRL: the parallel env through ``PettingZooWrapper``, a ``MultiAgentMLP`` policy, and ``GymEnv`` on the ids.

    pip install -e ".[clients]" torch==2.13.0   # torch pinned on the same line (docs/integrations.md#install)
    python examples/torchrl_pettingzoo.py --steps 200

The wrapper groups ``uav_0 ... uav_{N-1}`` as one group ``"uav"``: observations are
``td["uav", "observation"]`` of shape ``(N, obs_dim)``, actions ``td["uav", "action"]`` of shape
``(N, 3)``, and the per-agent infos that are numbers (``cost``, ``s``, ``alarm``, ...) appear under
``td["uav", "info"]``. All UAVs end together, so no action mask is needed (``use_mask=False``).
"""

from __future__ import annotations

import argparse

import torch
from tensordict.nn import NormalParamExtractor, TensorDictModule
from torch import nn
from torchrl.envs import GymEnv
from torchrl.envs.libs.pettingzoo import PettingZooWrapper
from torchrl.envs.utils import check_env_specs
from torchrl.modules import MultiAgentMLP, ProbabilisticActor, TanhNormal

import uavspoof_env  # noqa: F401  (registers the Gymnasium ids)
from uavspoof_env import uav_spoof_v0


def make_env(seed: int = 0, max_steps: int = 100, **settings) -> PettingZooWrapper:
    """The parallel env as a TorchRL env; ``settings`` are any scenario settings (``r_effect=30.0``)."""
    return PettingZooWrapper(uav_spoof_v0.parallel_env(max_steps=max_steps, **settings), use_mask=False, seed=seed)


def make_policy(env: PettingZooWrapper, share_params: bool = True) -> ProbabilisticActor:
    """A decentralised Gaussian policy: one MLP per UAV (shared weights), tanh-squashed into [-1, 1]."""
    n_agents = len(env.group_map["uav"])
    obs_dim = env.observation_spec["uav", "observation"].shape[-1]
    action_spec = env.full_action_spec["uav", "action"]
    net = nn.Sequential(
        MultiAgentMLP(
            n_agent_inputs=obs_dim,
            n_agent_outputs=2 * action_spec.shape[-1],
            n_agents=n_agents,
            centralized=False,
            share_params=share_params,
            depth=2,
            num_cells=64,
            activation_class=nn.Tanh,
        ),
        NormalParamExtractor(),  # (..., 2 * dim) -> loc, scale
    )
    module = TensorDictModule(net, in_keys=[("uav", "observation")], out_keys=[("uav", "loc"), ("uav", "scale")])
    return ProbabilisticActor(
        module,
        spec=action_spec,
        in_keys=[("uav", "loc"), ("uav", "scale")],
        out_keys=[("uav", "action")],
        distribution_class=TanhNormal,
        distribution_kwargs={"low": action_spec.space.low, "high": action_spec.space.high},
        return_log_prob=True,
    )


def main(steps: int = 200, seed: int = 0, max_steps: int = 100) -> dict:
    torch.manual_seed(seed)
    env = make_env(seed=seed, max_steps=max_steps)
    check_env_specs(env)  # reset/step agree with the declared specs

    policy = make_policy(env)
    with torch.no_grad():
        rollout = env.rollout(steps, policy, break_when_any_done=False)  # resets itself at each episode end
    reward = rollout["next", "uav", "reward"]  # (steps, N, 1)
    episodes = int(rollout["next", "done"].sum())
    print(
        f"PettingZooWrapper: rollout {tuple(rollout.batch_size)}, obs {tuple(rollout['uav', 'observation'].shape)}, "
        f"mean reward {reward.mean().item():.3f}, episodes ended {episodes}"
    )

    # The Gymnasium ids, through GymEnv ("uavspoof_env:..." also works where the package is not imported)
    gym_specs = {}
    for env_id in ("UAVSpoof-Centralized-v0", "UAVSpoof-SingleAgent-v0"):
        genv = GymEnv(env_id, max_steps=max_steps)
        genv.set_seed(seed)
        check_env_specs(genv)
        td = genv.rollout(max_steps + 10, break_when_any_done=False)  # random actions
        gym_specs[env_id] = (tuple(td["observation"].shape), tuple(td["action"].shape))
        print(f"GymEnv({env_id!r}): rollout obs {gym_specs[env_id][0]}, action {gym_specs[env_id][1]}")
        genv.close()
    env.close()
    return {"rollout": rollout, "episodes": episodes, "gym": gym_specs}


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=200, help="rollout length (default 200)")
    p.add_argument("--seed", type=int, default=0, help="seed of the env and the policy (default 0)")
    p.add_argument("--max-steps", type=int, default=100, help="episode step limit (default 100; the paper scenario's is 3000)")
    a = p.parse_args()
    main(a.steps, a.seed, a.max_steps)
