"""One batched simulation of ``num_envs`` missions of ``num_agents`` UAVs.

The PettingZoo env is this world with one env in it, the vector envs are the same world with
many: the physics, sensors, spoofer and on-board monitor exist only in the compiled step
:func:`uavspoof_env.kernel.step_worlds`, a pipeline of :mod:`uavspoof_env.core` calls. This class
holds the state, loads missions, resets, draws the noise and runs the kernel (serially, or over
chunks of worlds on several threads).

The on-board monitor (estimator, detector, escape time) is part of the environment: a policy sees
its outputs in the observation, never the true state (which is in the infos, for evaluation).

Layout: agent-major. Each UAV's fields are contiguous (:mod:`uavspoof_env.kernel` lists the
offsets); the named attributes below (``r``, ``v``, ``x_hat``, ``P``, ``alarm``, ...) are
``(E, N, ...)`` views or assemblies of that state. The estimate covariance is kept as its per-axis
entries ``(a, b, c)`` (see :mod:`uavspoof_env.core.estimator`), each ``(E, N, 2)`` (x, y).
"""

from __future__ import annotations

import functools
import sys
import warnings
from concurrent.futures import ThreadPoolExecutor, wait

import numpy as np

from uavspoof_env import kernel as K
from uavspoof_env import normals
from uavspoof_env.actions import kernel_ready
from uavspoof_env.config import ScenarioConfig
from uavspoof_env.core import bezier, consensus, detector, estimator
from uavspoof_env.core.estimator import axis_gain, axis_prior, axis_update_covariance
from uavspoof_env.observation import obs_dim

# below this many normals per step numpy's call is cheaper than the compiled draw (same stream)
COMPILED_NOISE_MIN = 2048
_NO_STATE = np.empty(0, dtype=np.uint64)  # the kernel reads the noise buffer
# at most one thread per this many UAVs: for fewer, handing a chunk over costs more than the core gains
# (2-core VM: 2 threads 0.69-0.94x at 1024 worlds of 3 UAVs, 1.09x at 2048, 1.25x at 4096, 1.3-1.4x at 8192)
MIN_UAVS_PER_THREAD = 3072
# time to draw one world's noise / time to step it (benchmarks/kernel_profile.py: 0.3-0.4); sizes the thread chunks
NOISE_COST = 0.35


def _recycled(pool: list[np.ndarray], shape: tuple, dtype) -> np.ndarray:
    """A buffer for a step's outputs: one of ``pool`` that nothing outside the pool refers to any
    more (no array, view or row of it is alive), else a new one. Reuse avoids the page faults of
    fresh large allocations, and a buffer a caller still holds is never written again."""
    for buf in pool:
        if sys.getrefcount(buf) == 3:  # the pool, the loop variable and getrefcount's argument
            return buf
    buf = np.empty(shape, dtype=dtype)
    if len(pool) < 4:
        pool.append(buf)
    return buf


def _field(offset: int, width: int = 2, array: str = "X"):
    """A named ``(E, N, width)`` (or ``(E, N)``) view of the agent-major state."""
    sl = offset if width == 1 else slice(offset, offset + width)

    def get(self):
        return getattr(self, array)[..., sl]

    def set_(self, value):
        getattr(self, array)[..., sl] = value

    return property(get, set_)


@functools.cache
def _compiled_stream_is_numpys() -> bool:
    """Once per process: the compiled draw gives numpy's numbers (a numpy that changed its
    ziggurat or PCG64 would make it differ); if not, warn and let numpy draw."""
    rng, ref = np.random.default_rng(20261215), np.random.default_rng(20261215)
    st, out = normals.get_state(rng), np.empty(100_000)
    K.standard_normals(st, out)
    normals.set_state(rng, st)
    same = np.array_equal(out, ref.standard_normal(out.size)) and rng.standard_normal() == ref.standard_normal()
    if not same:
        warnings.warn("uavspoof_env: the compiled noise draw differs from this numpy's stream; drawing with numpy", RuntimeWarning)
    return same


def thread_chunks(E: int, threads: int, noise_cost: float = NOISE_COST) -> np.ndarray:
    """Bounds ``(threads + 1,)`` of contiguous chunks of ``E`` worlds, one per thread, sized so that
    all threads finish together when the calling thread first draws the noise of every chunk in
    order (handing each worker its chunk once drawn) and then steps the last chunk: worker ``j``
    finishes at ``noise_cost * (m_1 + ... + m_j) + m_j``, the calling thread at ``noise_cost * E +
    m_last`` (in units of one world's step)."""
    c = []  # worker chunk sizes per unit of the common finish time T
    for _ in range(threads - 1):
        c.append((1.0 - noise_cost * sum(c)) / (1.0 + noise_cost))
    T = E * (1.0 + noise_cost) / (sum(c) + 1.0)
    sizes = [max(0.0, T * x) for x in c]
    bounds = np.round(np.cumsum([0.0] + sizes)).astype(int).clip(0, E)
    return np.append(bounds, E)


class World:
    """Batched state and dynamics. Shared settings come from ``config``; per-env mission data
    (paths, spoofer, ``rho``, step limit) can differ between envs (:meth:`set_mission`).

    ``num_threads > 1`` steps contiguous chunks of worlds on up to that many threads (the kernel
    runs without the GIL), at most one thread per :data:`MIN_UAVS_PER_THREAD` UAVs;
    ``self.num_threads`` is the number used. The world's generators must not be drawn from by
    another thread during a step (the compiled draw copies the state out and back). The noise stays one stream, drawn in world order by the calling thread: it
    draws each worker's chunk, hands it over and draws the next while the workers step, then steps
    the last chunk itself (:func:`thread_chunks` sizes them so all finish together). So results do
    not depend on the number of threads.
    """

    def __init__(self, config: ScenarioConfig, num_envs: int = 1, num_threads: int = 1):
        for name, value in (("num_envs", num_envs), ("num_threads", num_threads)):
            if not (isinstance(value, (int, np.integer)) and not isinstance(value, bool) and value >= 1):
                raise ValueError(f"{name}: must be a positive int, got {value!r}")
        self.config = c = config
        self.E, self.N = E, N = int(num_envs), c.num_agents
        self.dt = c.dt
        q, p0 = np.diag(c.array("Sigma_w")), np.diag(c.array("P0"))
        self.q_r, self.q_v = q[:2], q[2:]
        self.sigma_G, self.sigma_I = np.diag(c.array("Sigma_G")), np.diag(c.array("Sigma_I"))
        self.a0, self.c0 = p0[:2], p0[2:]
        self.kappa = estimator.axis_imu_gain(self.q_v, self.sigma_I)
        self.q_c = (1.0 - self.kappa) ** 2 * self.q_v + self.kappa**2 * self.sigma_I  # GPS-denied growth of c
        self.P0_scale = np.sqrt(p0)
        self.threshold = detector.cusum_threshold(c.alpha, c.delta, df=2)
        self.neighbours = consensus.neighbour_lists(c.adjacency)  # (N, max degree), padded with -1
        self.obs_dim = obs_dim(N, self.neighbours.shape[1])
        self.K_gps = self._gps_gain_table()
        self.Q = self._parameters()
        self.rng = np.random.default_rng()
        self.rngs: list[np.random.Generator] | None = None  # one generator per env (seed a sequence)
        self._all = np.arange(E)
        # state (kernel layout), mission data
        self.X = np.zeros((E, N, K.NX))
        self.B = np.zeros((E, N, K.NB), dtype=bool)
        self.I = np.full((E, N, K.NI), -1, dtype=np.int64)
        self.k = np.zeros(E, dtype=np.int64)
        self.terminated = np.zeros(E, dtype=bool)  # all UAVs of the env arrived
        self.C = np.zeros((E, N, K.NC))
        self.W = np.zeros((E, K.NW))
        self.max_steps = np.zeros(E, dtype=np.int64)
        self.ctrl = np.zeros((E, N, 4, 2))
        self._noise = np.empty((E, N, 8))
        self._action_shape = (E, N, 2 if c.coordination == "env" else 3)
        self._obs: np.ndarray | None = None
        self._obs_pool: list[np.ndarray] = []  # step buffers, reused once nothing else refers to them
        self._out_pool: list[np.ndarray] = []
        self.num_threads = max(1, min(int(num_threads), E, E * N // MIN_UAVS_PER_THREAD))
        self._chunks = thread_chunks(E, self.num_threads)
        self._pool = ThreadPoolExecutor(self.num_threads - 1, thread_name_prefix="uavspoof") if self.num_threads > 1 else None
        self.B[..., K.TRUSTED] = True
        self.set_mission(c)

    def _gps_gain_table(self, max_len: int = 5000) -> np.ndarray:
        """Gains ``(k_r^x, k_r^y, k_v^x, k_v^y)`` of the always-GPS filter (the paper's Est. 1) from
        ``P0``, shape ``(L, 4)``: its covariance does not depend on the data, so every UAV shares
        this table, indexed by steps since reset (the last entry is the fixed point)."""
        a, b, c = self.a0, np.zeros(2), self.c0
        gains = []
        for _ in range(max_len):
            alpha, beta = axis_prior(a, b, c, self.dt)
            k_r, k_v = axis_gain(alpha, beta, 1.0, self.q_r, self.sigma_G)
            gains.append(np.concatenate([k_r, k_v]))
            nxt = axis_update_covariance(alpha, beta, c, k_r, k_v, self.kappa, self.q_r, self.q_v, self.sigma_G, self.sigma_I)
            if all(np.array_equal(x, y) for x, y in zip(nxt, (a, b, c))):
                break
            a, b, c = nxt
        return np.array(gains)

    def _parameters(self) -> np.ndarray:
        c, w = self.config, self.config.reward
        Q = np.zeros(K.NQ)
        Q[[K.DT, K.V_MAX, K.U_MAX, K.THRESHOLD, K.DELTA]] = c.dt, c.v_max, c.u_max, self.threshold, c.delta
        Q[K.ESC_THRESHOLD] = detector.chi2_value(c.alpha, 2 if c.escape_test == "position" else 4)
        Q[K.ESC_FULL] = c.escape_test == "full"
        Q[K.ESC_MAX] = 100_000
        Q[K.DENY_KNOWN] = c.deny_gps_in_known_zone
        Q[K.ARRIVAL_R2] = c.arrival_radius**2
        Q[[K.W_TRACK, K.W_COORD, K.W_EFFORT, K.W_ARRIVAL]] = w.track, w.coord, w.effort / c.u_max**2, w.arrival
        Q[[K.Z_TOP, K.K_E, K.K_S, K.ENV_COORD]] = c.z_top, c.k_e, c.k_s, c.coordination == "env"
        for offset, pair in ((K.Q_R, self.q_r), (K.Q_V, self.q_v), (K.SIGMA_G, self.sigma_G), (K.SIGMA_I, self.sigma_I)):
            Q[offset : offset + 2] = pair
        Q[K.KAPPA : K.KAPPA + 2], Q[K.Q_C : K.Q_C + 2] = self.kappa, self.q_c
        Q[K.ZETA : K.ZETA + len(c.zeta)] = c.zeta
        Q[K.NOISE_SCALE : K.NOISE_SCALE + 8] = np.sqrt(np.concatenate([np.diag(c.array("Sigma_w")), np.diag(c.Sigma_y)]))
        return Q

    # mission data --------------------------------------------------------------------------------
    def set_mission(self, config: ScenarioConfig, env_ids=slice(None)) -> None:
        """Load the paths, spoofer (``attacker``, ``r_effect``, ``known_zone_margin``, ``bias``,
        ``bias_ramp_time``), ``rho`` and step limit of ``config`` into the envs ``env_ids``.

        Every other setting is compiled for all envs from the world's config (noise, ``dt``,
        limits, monitor, graph, reward weights; ``k_e``, ``k_s`` with ``coordination="env"``,
        ``z_max`` with ``"policy"``: so ``z_max=None`` means ``3 rho`` of the world's config in
        every env): a mission that differs in any of them raises ``ValueError`` naming each
        field, the mission's value and the world's, rather than being flown with the world's."""
        if not isinstance(config, ScenarioConfig):
            raise TypeError(f"mission: expected a ScenarioConfig, got {type(config).__name__}")
        if config.num_agents != self.N:
            raise ValueError(f"num_agents: world has {self.N} agents, mission has {config.num_agents}")
        differ = [] if config is self.config else config.world_differences(self.config)
        if differ:
            raise ValueError(
                f"mission {config.name!r}: settings the world compiles for all its envs differ from the world's config, "
                f"mission value (world value): {'; '.join(differ)}; only paths, spoofer, rho and step limit change per env"
            )
        ids = np.arange(self.E)[env_ids]
        ctrl = np.asarray(config.control_points)
        coef = bezier.power_basis(ctrl)  # (N, 4, 2)
        self.ctrl[ids] = ctrl
        self.C[ids, :, K.COEF_X : K.COEF_X + 4] = coef[:, :, 0]
        self.C[ids, :, K.COEF_Y : K.COEF_Y + 4] = coef[:, :, 1]
        self.C[ids, :, K.GOAL : K.GOAL + 2] = ctrl[:, 3]
        W = self.W
        W[ids, K.XA : K.XA + 2] = config.attacker
        W[ids, K.R_EFF] = config.r_effect
        W[ids, K.R_DENY] = config.r_effect + config.known_zone_margin
        W[ids, K.BIAS : K.BIAS + 2] = config.bias
        W[ids, K.RAMP] = config.bias_ramp_time / config.dt
        W[ids, K.RHO] = config.rho
        W[ids, K.W_PROGRESS] = self.config.reward.progress / np.full(len(ids), config.rho)
        self.max_steps[ids] = config.max_steps
        # keep the virtual target on the new paths
        s = self.X[ids, :, K.S]
        for axis, offset in ((0, K.COEF_X), (1, K.COEF_Y)):
            coefs = [self.C[ids, :, offset + j] for j in range(4)]
            self.X[ids, :, K.G + axis] = bezier.horner(coefs, s)
        self._obs = None

    # (E, N, ...) views for policies, evaluation, rendering and tests ---------------------------------
    r, v, r_hat, v_hat = _field(K.R), _field(K.V), _field(K.RH), _field(K.VH)
    r_gps, v_gps, u, g, d, d_hat = _field(K.RG), _field(K.VG), _field(K.U), _field(K.G), _field(K.D), _field(K.DH)
    Pa, Pb, Pc = _field(K.PA), _field(K.PB), _field(K.PC)  # per-axis entries of P, (E, N, 2)
    s, z, S = _field(K.S, 1), _field(K.Z, 1), _field(K.CUSUM, 1)
    steps_inside, disagreement = _field(K.INSIDE, 1), _field(K.DIS, 1)
    alarm, gps_trusted, in_zone = _field(K.ALARM, 1, "B"), _field(K.TRUSTED, 1, "B"), _field(K.IN_ZONE, 1, "B")
    attacker_known, arrived = _field(K.KNOWN, 1, "B"), _field(K.ARRIVED, 1, "B")
    k_a, k_esc, arrival_step = _field(K.K_A, 1, "I"), _field(K.K_ESC, 1, "I"), _field(K.ARRIVAL, 1, "I")
    attacker, r_effect, bias = _field(K.XA, 2, "W"), _field(K.R_EFF, 1, "W"), _field(K.BIAS, 2, "W")
    ramp_steps, rho = _field(K.RAMP, 1, "W"), _field(K.RHO, 1, "W")
    goal = _field(K.GOAL, 2, "C")

    @property
    def x(self) -> np.ndarray:
        """True state ``[r^x, r^y, v^x, v^y]``, ``(E, N, 4)``."""
        return self.X[..., K.R : K.R + 4].copy()

    @property
    def x_hat(self) -> np.ndarray:
        """On-board estimate, ``(E, N, 4)``."""
        return self.X[..., K.RH : K.RH + 4].copy()

    @property
    def x_hat_gps(self) -> np.ndarray:
        """Estimate of the always-GPS filter (Est. 1), ``(E, N, 4)``."""
        return self.X[..., K.RG : K.RG + 4].copy()

    @property
    def P(self) -> np.ndarray:
        """``P_k`` as ``(E, N, 4, 4)`` in the state order ``[r^x, r^y, v^x, v^y]``."""
        return K.covariance_matrices(self.X[..., K.PA : K.PC + 2].reshape(-1, 6)).reshape(self.E, self.N, 4, 4)

    # reset / step --------------------------------------------------------------------------------
    def seed(self, seed) -> None:
        """One generator for all envs (``seed`` an int or None), or one per env (``seed`` a sequence
        of ``num_envs`` seeds): then env ``e`` flies exactly the episode of a one-env world seeded
        with ``seed[e]``, which batched evaluation uses."""
        if isinstance(seed, (list, tuple, np.ndarray)):
            if len(seed) != self.E:
                raise ValueError(f"seed: expected one seed per env ({self.E}), got {len(seed)}")
            self.rngs = [np.random.default_rng(s) for s in seed]
            self.rng = self.rngs[0]
        else:
            self.rngs = None
            self.rng = np.random.default_rng(seed)

    def _normals(self, out: np.ndarray, ids: np.ndarray) -> None:
        """Standard normals for the envs ``ids`` into ``out`` (``(len(ids), N, m)``), from each env's
        own generator when there is one per env."""
        if self.rngs is None:
            self.rng.standard_normal(out=out)
        else:
            for j, e in enumerate(ids):
                self.rngs[e].standard_normal(out=out[j])

    def _compiled_draw(self, size: int) -> bool:
        """Whether ``size`` normals come from compiled code (:mod:`uavspoof_env.normals`): one
        PCG64 generator, enough numbers to beat numpy's call, and numpy's stream reproduced by the
        compiled draw in this process (the same numbers either way)."""
        return self.rngs is None and size >= COMPILED_NOISE_MIN and normals.is_pcg64(self.rng) and _compiled_stream_is_numpys()

    def _draw_noise(self, lo: int, hi: int) -> None:
        """The step's standard normals of worlds ``[lo, hi)`` into the noise buffer, next in their stream."""
        out = self._noise[lo:hi]
        if self._compiled_draw(out.size):
            st = normals.get_state(self.rng)
            K.standard_normals(st, out)
            normals.set_state(self.rng, st)
        else:
            self._normals(out, self._all[lo:hi])

    def reset(self, env_ids=slice(None)) -> None:
        """Put the envs ``env_ids`` at the start of their mission: UAVs at rest on ``P^(0)``,
        estimate drawn from ``N(x_0, P0)``, detector cleared, coordination states at 0.

        A reset of every env writes a fresh observation buffer; a reset of some envs (the vector
        envs' autoreset) rewrites their rows in the current one."""
        ids = np.arange(self.E)[env_ids]
        start = self.ctrl[ids, :, 0]  # (n, N, 2)
        e = np.empty((len(ids), self.N, 4))
        self._normals(e, ids)
        e *= self.P0_scale
        X = np.zeros((len(ids), self.N, K.NX))
        X[..., K.R : K.R + 2] = X[..., K.G : K.G + 2] = start  # g_i(0)
        X[..., K.RH : K.RH + 2] = X[..., K.RG : K.RG + 2] = start + e[..., :2]
        X[..., K.VH : K.VH + 2] = X[..., K.VG : K.VG + 2] = e[..., 2:]
        X[..., K.PA : K.PA + 2], X[..., K.PC : K.PC + 2] = self.a0, self.c0
        self.X[ids] = X
        self.B[ids] = False
        self.B[ids, :, K.TRUSTED] = True
        self.I[ids] = -1
        self.k[ids] = 0
        self.terminated[ids] = False
        if len(ids) == self.E or self._obs is None:
            self._obs = None  # a fresh buffer, written for every world
            self.observations()
            return
        for e0 in ids:  # usually one world
            K.write_observations(e0, e0 + 1, self.X, self.B, self.I, self.k, self.C, self.W, self.Q, self.neighbours, self._obs)

    def observations(self) -> np.ndarray:
        """Observation of every agent, ``(E, N, obs_dim)`` float32, layout :data:`observation.FIELDS`.
        A fresh buffer after every step and full reset, never written again by a later step."""
        if self._obs is None:
            self._obs = _recycled(self._obs_pool, (self.E, self.N, self.obs_dim), np.float32)
            K.write_observations(0, self.E, self.X, self.B, self.I, self.k, self.C, self.W, self.Q, self.neighbours, self._obs)
        return self._obs

    def step(self, actions: np.ndarray) -> dict[str, np.ndarray]:
        """Advance every env one step with the normalised actions ``(E, N, action_dim)`` (mapped by
        :mod:`uavspoof_env.actions`). Returns the step's reward, costs and tracking error ``(E, N)``
        and the episode flags ``terminated``, ``truncated`` ``(E,)``; :meth:`observations` then
        holds the new observations. Actions must be finite (the envs check them); float32 actions
        are widened in the kernel (exactly, as a float64 copy would be)."""
        a = actions
        if type(a) is not np.ndarray or not kernel_ready(a):
            a = np.ascontiguousarray(actions, dtype=np.float64)
        E, N = self.E, self.N
        if a.shape != self._action_shape:
            raise ValueError(f"actions: expected shape {self._action_shape}, got {a.shape}")
        out = _recycled(self._out_pool, (len(K.OUTCOME_KEYS), E, N), np.float64)
        truncated = np.empty(E, dtype=bool)
        self._obs = None  # so the last buffer is reused (still in cache) unless a caller holds it
        obs = _recycled(self._obs_pool, (E, N, self.obs_dim), np.float32)
        args = (a, self._noise, self.X, self.B, self.I, self.k, self.terminated, self.C, self.W, self.max_steps, self.Q)
        args += (self.K_gps, self.neighbours, out, truncated, obs)
        if self._pool is None:
            if self._compiled_draw(self._noise.size):  # the kernel draws as it goes
                st = normals.get_state(self.rng)
                K.step_worlds(0, E, st, *args)
                normals.set_state(self.rng, st)
            else:  # a few normals: numpy's call into the buffer is cheaper
                self._normals(self._noise, self._all)
                K.step_worlds(0, E, _NO_STATE, *args)
        else:  # threads: noise drawn into the buffer chunk by chunk, each handed over once drawn
            bounds, jobs = self._chunks, []
            try:
                for t in range(self.num_threads):  # the workers' chunks first, the calling thread's last
                    lo, hi = bounds[t], bounds[t + 1]
                    self._draw_noise(lo, hi)
                    if t < self.num_threads - 1:
                        jobs.append(self._pool.submit(K.step_worlds, lo, hi, _NO_STATE, *args))
                    else:
                        K.step_worlds(lo, hi, _NO_STATE, *args)
            finally:  # an interrupt (Ctrl-C) still waits for the workers: none writes after step returns
                wait(jobs)
            for job in jobs:
                job.result()
        self._obs = obs
        result = dict(zip(K.OUTCOME_KEYS, out))
        result["terminated"] = self.terminated.copy()
        result["truncated"] = truncated
        return result

    def close(self) -> None:
        """Stop the worker threads (``num_threads > 1``); the world steps serially after it."""
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
        self.num_threads, self._chunks = 1, thread_chunks(self.E, 1)
