"""PettingZoo parallel environment over a one-env :class:`~uavspoof_env.sim.world.World`.

The class docstring is the env card; docs/environment.md expands it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle
from pettingzoo import ParallelEnv

from uavspoof_env.config import ScenarioConfig
from uavspoof_env.config.validation import check_options, check_seed
from uavspoof_env.sim import actions as act
from uavspoof_env.sim import kernel
from uavspoof_env.sim.batch import scenario_config
from uavspoof_env.sim.world import World

if TYPE_CHECKING:
    from uavspoof_env.render import Renderer  # matplotlib: imported when rendering starts


# what the infos read of the fields, by name, so that no slice depends on how the kernel orders the
# fields: one copy of the span that holds them all, and each info's place in it
_INFO_FIELDS = {
    "x": (kernel.POS, 4), "x_hat": (kernel.POS_HAT, 4), "x_hat_gps": (kernel.POS_GPS, 4), "d": (kernel.BIAS, 2),
    "u": (kernel.ACCEL, 2), "s": (kernel.COORD_S, 1), "z": (kernel.COORD_Z, 1), "S": (kernel.CUSUM, 1),
}  # fmt: skip
_LOW = min(offset for offset, _ in _INFO_FIELDS.values())
_INFO_SPAN = slice(_LOW, max(offset + size for offset, size in _INFO_FIELDS.values()))
_INFO_VECTORS = [slice(o - _LOW, o - _LOW + n) for o, n in (_INFO_FIELDS[k] for k in ("x", "x_hat", "x_hat_gps", "d", "u"))]
_scalars = [_INFO_FIELDS[k][0] - _LOW for k in ("s", "z", "S")]
# a slice where the kernel keeps the three adjacent, as it does (a gather costs about 2 us a step)
_INFO_SCALARS = (
    slice(_scalars[0], _scalars[0] + 3) if _scalars == list(range(_scalars[0], _scalars[0] + 3)) else np.array(_scalars)
)


class _AgentDict(dict):
    """Per-agent dict whose unknown key raises :class:`~uavspoof_env.sim.actions.UnknownAgentError`
    (a ``KeyError`` listing the valid agents) instead of a bare ``KeyError: 'uav_99'``."""

    def __missing__(self, key):
        raise act.unknown_agent(key, list(self))


class UAVSpoofParallelEnv(ParallelEnv, EzPickle):
    """Multi-UAV time coordination under GPS spoofing (Wan et al., arXiv:2005.07697).

    ``N`` double-integrator UAVs follow cubic Bezier paths and must arrive together. Each carries
    the paper's attack-resilient monitor (Kalman-like estimator, chi-square CUSUM detector, escape
    time); a spoofer adds a bias to the GPS of any UAV inside its effective range.

    **Agents** ``uav_0 ... uav_{N-1}``.

    **Observation** ``Box(-inf, inf, (obs_dim,), float32)``, raw SI units, what the UAV has on
    board (never the true state): see ``uavspoof_env.sim.observation.FIELDS`` and the table in docs/environment.md.

    **Action** ``Box(-1, 1, (3,))``: normalised acceleration (mapped to the disk ``||u|| <= 2``)
    and the coordination input ``z_i >= 0``; ``(2,)`` with ``coordination="env"``, where the env
    applies the consensus law. See :mod:`uavspoof_env.sim.actions`. Only real numbers are actions: any
    other input raises ``ValueError``/``TypeError`` naming the agent, before any state changes.

    **Reward** per agent ``r_i = -w_track ||g_i(s_i) - r_i|| - w_coord |sum_j a_ij (s_i - s_j)|
    + w_progress min(Δs_i, rho) / rho - w_effort (||u_i|| / u_max)^2 + w_arrival 1[all arrived now]``.
    **Safety cost** (``infos[agent]["cost"]``, not in the reward): ``1[in zone after k^a + k^esc]
    + 1[any |r_i - r_hat_i| > zeta]``.

    **Episode end**: terminated for every agent when all UAVs have arrived (``s_i = 1`` and within
    ``arrival_radius`` of the goal); truncated at ``max_steps`` (3000 for ``paper``).

    **Arguments** ``scenario`` (``"paper"``, ``"paper_literal"``, ``"random"``, a ``.toml`` path or
    a :class:`ScenarioConfig`), ``render_mode`` (``None``, ``"rgb_array"``, ``"human"``) and any
    :class:`ScenarioConfig` field by keyword; ``max_cycles`` is accepted as PettingZoo's name for
    ``max_steps``.

    **Copies** ``copy.deepcopy`` and ``pickle`` keep the episode: the copy steps on bit-identically
    (its renderer, if any, is made anew). After ``close()``, ``reset`` and ``step`` raise ``RuntimeError``.

    **Version history** v0: initial release.
    """

    metadata: dict[str, Any] = {
        "name": "uav_spoof_v0",
        "render_modes": ["human", "rgb_array"],
        "render_fps": 10,
        "is_parallelizable": True,
    }

    def __init__(self, scenario: str | ScenarioConfig = "paper", render_mode: str | None = None, **overrides: Any):
        EzPickle.__init__(self, scenario=scenario, render_mode=render_mode, **overrides)
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode: must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.config = scenario_config(scenario, overrides)  # max_cycles: PettingZoo's (and MPE's) name for max_steps
        self.render_mode = render_mode
        self.world = World(self.config, n_worlds=1)
        n = self.config.num_agents
        self.possible_agents = [f"uav_{i}" for i in range(n)]
        self.agents: list[str] = []
        self._dim = act.action_dim(self.config.coordination)
        self._obs_space = spaces.Box(-np.inf, np.inf, (self.world.obs_dim,), np.float32)
        self._act_space = spaces.Box(-1.0, 1.0, (self._dim,), np.float32)
        self.observation_spaces = _AgentDict((a, self._obs_space) for a in self.possible_agents)
        self.action_spaces = _AgentDict((a, self._act_space) for a in self.possible_agents)
        self._renderer: Renderer | None = None
        self._seeded = False
        self.closed = False

    def __getstate__(self) -> dict:
        """The whole state, world and generator included, so a copy or an unpickled env continues
        the episode (``EzPickle``'s state, the constructor's arguments, would make a fresh env)."""
        state = self.__dict__.copy()
        state["_renderer"] = None  # a matplotlib figure: the copy draws its own when it renders
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)

    def observation_space(self, agent: str) -> spaces.Box:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        return self.action_spaces[agent]

    # API -------------------------------------------------------------------------------------------
    def check_open(self) -> None:
        if self.closed:
            raise RuntimeError("the env is closed (close() was called); make a new one")

    def reset(self, seed: int | None = None, options: dict | None = None):
        self.check_open()
        seed = check_seed(seed)
        check_options(options)
        if seed is not None or not self._seeded:
            self.world.seed(seed)
            self._seeded = True
        self.world.reset()
        self.agents = list(self.possible_agents)
        obs = self._observations()
        infos = self._infos({})
        if self.render_mode == "human":
            self.render()
        return obs, infos

    def step(self, actions: dict[str, Any]):
        self.check_open()
        if not self.agents:
            raise RuntimeError("step(): no episode running (not reset yet, or finished); call reset() first")
        a = act.from_dict(actions, self.possible_agents, self._dim)  # refuses bad input before any state changes
        out = self.world.step(a[None])
        obs = self._observations()
        rewards = dict(zip(self.possible_agents, out["reward"][0].tolist()))
        term = bool(out["terminated"][0])
        trunc = bool(out["truncated"][0])
        terminations = {a: term for a in self.agents}
        truncations = {a: trunc for a in self.agents}
        infos = self._infos(out)
        if term or trunc:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return obs, rewards, terminations, truncations, infos

    def _observations(self) -> dict[str, np.ndarray]:
        # rows of the step's fresh buffer, which no later step or reset writes again
        return dict(zip(self.possible_agents, self.world.observations()[0]))

    def _infos(self, out: dict) -> dict[str, dict]:
        w = self.world
        f = w.fields[0, :, _INFO_SPAN].copy()  # one copy; each agent's arrays are views of its row
        x, x_hat, x_gps, d, u = (list(f[:, s]) for s in _INFO_VECTORS)
        P = list(kernel.covariance_matrices(w.fields[0, :, kernel.P_AXES]))
        scalars = f[:, _INFO_SCALARS].tolist()  # s, z, S per agent
        flags, counters = w.flags[0].tolist(), w.counters[0].tolist()
        zero = [0.0] * self.num_agents
        cost, cz, ce = ((out[key][0].tolist() if out else zero) for key in ("cost", "cost_zone", "cost_estimation"))
        infos = {}
        for i, agent in enumerate(self.possible_agents):
            b, c, (s_i, z_i, S_i) = flags[i], counters[i], scalars[i]
            infos[agent] = {
                "x": x[i],
                "x_hat": x_hat[i],
                "x_hat_gps": x_gps[i],
                "P": P[i],
                "S": S_i,
                "alarm": b[kernel.ALARM],
                "gps_trusted": b[kernel.GPS_TRUSTED],
                "in_zone": b[kernel.IN_ZONE],
                "d": d[i],
                "k_a": c[kernel.DETECTION_STEP],
                "k_esc": c[kernel.ESCAPE_STEPS],
                "s": s_i,
                "z": z_i,
                "u": u[i],
                "arrived": b[kernel.ARRIVED],
                "arrival_step": c[kernel.ARRIVAL_STEP],
                "cost": cost[i],
                "cost_zone": cz[i],
                "cost_estimation": ce[i],
            }
        return infos

    def state(self) -> np.ndarray:
        """Global true state: every UAV's ``x`` then every ``s`` (for centralised critics)."""
        return np.concatenate([self.world.x[0].ravel(), self.world.s[0]]).astype(np.float32)

    @property
    def state_space(self) -> spaces.Box:
        n = self.config.num_agents
        return spaces.Box(-np.inf, np.inf, (5 * n,), np.float32)

    # rendering ---------------------------------------------------------------------------------------
    def render(self):
        if self.render_mode is None:
            return None
        if self._renderer is None:
            from uavspoof_env.render import Renderer

            self._renderer = Renderer(self.world, human=self.render_mode == "human")
        return self._renderer.draw()

    def close(self):
        self.closed = True
        self.world.close()
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
