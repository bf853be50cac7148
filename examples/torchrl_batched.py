"""TorchRL: a batched TorchRL env over the project's one batched world (``uavspoof_env.sim.world.World``).

    pip install -e ".[clients]" torch==2.13.0   # torch pinned on the same line (docs/integrations.md#install)
    python examples/torchrl_batched.py --worlds 32 --steps 200 [--compare]

``PettingZooWrapper`` (``torchrl_pettingzoo.py``) steps one mission per env and pays TorchRL's
per-step cost (about 2 ms here) on every step; this env steps ``n_worlds`` missions in one compiled
call, like TorchRL's VMAS env, so that cost is paid once per ``n_worlds`` missions. Its tensordicts
have ``batch_size = (n_worlds,)`` and the PettingZoo layout of the other example: group ``"uav"``
with ``("uav", "observation")`` ``(n_worlds, N, obs_dim)``, ``("uav", "action")`` ``(n_worlds, N, 3)``,
``("uav", "reward")`` ``(n_worlds, N, 1)``, the numeric infos under ``("uav", "info")``, the global
true state ``"state"`` ``(n_worlds, 5 N)`` (every ``x`` then every ``s``, as ``env.state()``), and
``done``/``terminated``/``truncated`` ``(n_worlds, 1)`` at the root (all UAVs of a world end
together). Worlds reset one by one through TorchRL's ``"_reset"`` mask.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase
from torchrl.envs.utils import check_env_specs

from uavspoof_env.sim import actions as act
from uavspoof_env.sim.batch import scenario_config
from uavspoof_env.sim.world import World

GROUP = "uav"
INFO_KEYS = ("cost", "cost_zone", "cost_estimation", "tracking_error")


class UAVSpoofTorchEnv(EnvBase):
    """``n_worlds`` missions of ``scenario`` (any scenario settings by keyword, ``max_cycles`` too)."""

    def __init__(self, n_worlds: int = 8, scenario="paper", seed: int | None = None, device="cpu", **settings):
        super().__init__(device=device, batch_size=torch.Size([n_worlds]))
        self.config = scenario_config(scenario, settings)
        self.world = World(self.config, n_worlds=n_worlds)
        self.world.seed(seed)
        E, N, D = n_worlds, self.config.num_agents, self.world.obs_dim
        A = act.action_dim(self.config.coordination)
        self.agent_names = [f"uav_{i}" for i in range(N)]
        self.group_map = {GROUP: list(self.agent_names)}
        info = Composite({k: Unbounded((E, N), dtype=torch.float32, device=device) for k in INFO_KEYS}, shape=(E, N))
        self.observation_spec = Composite(
            {
                GROUP: Composite(
                    {"observation": Unbounded((E, N, D), dtype=torch.float32, device=device), "info": info}, shape=(E, N)
                ),
                "state": Unbounded((E, 5 * N), dtype=torch.float32, device=device),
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

    # EnvBase ---------------------------------------------------------------------------------------
    def _set_seed(self, seed: int | None):
        self.world.seed(seed)
        return seed

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        mask = None if tensordict is None else tensordict.get("_reset", None)
        if mask is None or bool(mask.all()):
            self.world.reset()
        else:
            self.world.reset(np.flatnonzero(mask.reshape(-1).cpu().numpy()))  # only the worlds that ended
        zeros = {k: np.zeros(self.world.s.shape, np.float32) for k in INFO_KEYS}
        out = self._data(zeros)
        no = torch.zeros((*self.batch_size, 1), dtype=torch.bool, device=self.device)
        out.update({"done": no, "terminated": no.clone(), "truncated": no.clone()})
        return out

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        a = tensordict.get((GROUP, "action")).detach().cpu().numpy().astype(np.float64)
        if not np.isfinite(a).all():
            raise ValueError("action: must be finite (got NaN or inf)")
        res = self.world.step(np.clip(a, -1.0, 1.0))
        out = self._data({k: res[k] for k in INFO_KEYS})
        out.set((GROUP, "reward"), self._tensor(res["reward"][..., None]))
        term = torch.as_tensor(res["terminated"], device=self.device).reshape(-1, 1)
        trunc = torch.as_tensor(res["truncated"], device=self.device).reshape(-1, 1)
        out.update({"done": term | trunc, "terminated": term, "truncated": trunc})
        return out

    # helpers ---------------------------------------------------------------------------------------
    def _tensor(self, x) -> torch.Tensor:
        return torch.as_tensor(np.asarray(x, dtype=np.float32), device=self.device)

    def _data(self, info: dict[str, np.ndarray]) -> TensorDict:
        w = self.world
        E = self.batch_size[0]
        state = np.concatenate([w.x.reshape(E, -1), w.s], axis=1)  # env.state() of every world
        group = TensorDict(
            {
                "observation": self._tensor(w.observations()),
                "info": TensorDict({k: self._tensor(v) for k, v in info.items()}, (E, w.N)),
            },
            batch_size=(E, w.N),
        )
        return TensorDict({GROUP: group, "state": self._tensor(state)}, batch_size=self.batch_size, device=self.device)


def compare(n_worlds: int = 32, steps: int = 200, rounds: int = 3) -> dict:
    """World-steps per second of random-action rollouts: this env against ``n_worlds``
    ``PettingZooWrapper`` envs in a ``SerialEnv`` (what BenchMARL builds for a non-vectorised task),
    in alternating rounds; the median of the per-round ratios."""
    import time

    from torchrl.envs import SerialEnv
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper

    from uavspoof_env import uav_spoof_v0

    batched = UAVSpoofTorchEnv(n_worlds=n_worlds, seed=0, max_steps=100)
    serial = SerialEnv(
        n_worlds, lambda: PettingZooWrapper(uav_spoof_v0.parallel_env(max_steps=100), use_mask=False, return_state=True)
    )
    speeds = {"batched": [], "serial": []}
    for _ in range(rounds):
        for name, env in (("batched", batched), ("serial", serial)):
            env.rollout(2, break_when_any_done=False)  # warm
            t = time.perf_counter()
            env.rollout(steps, break_when_any_done=False)
            speeds[name].append(n_worlds * steps / (time.perf_counter() - t))
    ratio = float(np.median(np.array(speeds["batched"]) / np.array(speeds["serial"])))
    print(
        f"{n_worlds} worlds: batched {np.median(speeds['batched']):,.0f} world-steps/s, "
        f"PettingZooWrapper x SerialEnv {np.median(speeds['serial']):,.0f}, ratio {ratio:.0f}x"
    )
    serial.close()
    return {"speeds": speeds, "ratio": ratio}


def main(n_worlds: int = 32, steps: int = 200, seed: int = 0, max_steps: int = 100) -> dict:
    env = UAVSpoofTorchEnv(n_worlds=n_worlds, seed=seed, max_steps=max_steps)
    check_env_specs(env)
    td = env.rollout(steps, break_when_any_done=False)  # random actions; worlds reset as they end
    episodes = int(td["next", "done"].sum())
    print(
        f"UAVSpoofTorchEnv x{n_worlds}: rollout {tuple(td.batch_size)}, obs {tuple(td['uav', 'observation'].shape)}, "
        f"mean reward {td['next', 'uav', 'reward'].mean().item():.3f}, episodes ended {episodes}"
    )
    return {"rollout": td, "episodes": episodes}


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--worlds", type=int, default=32, help="missions stepped together (default 32)")
    p.add_argument("--steps", type=int, default=200, help="rollout length (default 200)")
    p.add_argument("--seed", type=int, default=0, help="default 0")
    p.add_argument("--max-steps", type=int, default=100, help="episode step limit (default 100; the paper scenario's is 3000)")
    p.add_argument("--compare", action="store_true", help="also time it against PettingZooWrapper envs in a SerialEnv")
    a = p.parse_args()
    main(a.worlds, a.steps, a.seed, a.max_steps)
    if a.compare:
        compare(a.worlds, a.steps)
