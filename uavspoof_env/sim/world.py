"""One batched simulation of ``n_worlds`` missions of ``num_agents`` UAVs.

The PettingZoo env is this world with one env in it, the vector envs are the same world with
many: the physics, sensors, spoofer and on-board monitor exist only in the compiled step
:func:`uavspoof_env.sim.kernel.step_worlds`, a pipeline of stages (:mod:`uavspoof_env.sim.stages`,
:mod:`uavspoof_env.sim.task`) on the paper's closed forms in :mod:`uavspoof_env.core`. This class
holds the state, loads missions, resets, draws the noise and runs the kernel (serially, or over
chunks of worlds on several threads).

The on-board monitor (estimator, detector, escape time) is part of the environment: a policy sees
its outputs in the observation, never the true state (which is in the infos, for evaluation).

Layout: agent-major. Each UAV's values are contiguous in the state arrays ``fields``, ``flags``,
``counters``, ``paths`` and ``zone_uav``, each world's in ``mission`` and ``zones``, the shared ones in ``params``
(:mod:`uavspoof_env.sim.kernel` lists the offsets); the named attributes below (``r``, ``v``,
``x_hat``, ``P``, ``alarm``, ...) are ``(E, N, ...)`` views or assemblies of that state. The
estimate covariance is kept as its per-axis entries ``(a, b, c)`` (see
:mod:`uavspoof_env.core.estimator`), each ``(E, N, 2)`` (x, y).
"""

from __future__ import annotations

import functools
import sys
import warnings
from concurrent.futures import ThreadPoolExecutor, wait

import numpy as np

from uavspoof_env.config import ScenarioConfig
from uavspoof_env.config.settings import MAX_WAYPOINTS
from uavspoof_env.config.validation import check_seed
from uavspoof_env.core import bezier, consensus, detector, estimator, localise, spoofer, team
from uavspoof_env.core.estimator import axis_gain, axis_prior, axis_update_covariance
from uavspoof_env.sim import kernel, normals
from uavspoof_env.sim.actions import action_dim, kernel_ready
from uavspoof_env.sim.observation import config_layout, obs_dim

assert kernel.W_MAX >= MAX_WAYPOINTS, "the kernel's zones table holds fewer waypoints than a setting may give"
RSS_POWER_DB = 30.0  # P_0: a spoofer's received power at 1 m (dB); the estimate does not depend on it
RSS_STREAM = 0x525353  # the readings' generators: seeded apart from the noise stream
RANGE_STREAM = 0x55574221  # the range measurements' generators, apart from the other streams
_NO_RANGING = np.zeros((0, 4), dtype=np.uint64)  # the step writes no ranging fields

# below this many normals per step numpy's call is cheaper than the compiled draw (same stream)
COMPILED_NOISE_MIN = 2048
_NO_STATE = np.empty(0, dtype=np.uint64)  # the kernel reads the noise buffer
# at most one thread per this many UAVs: for fewer, handing a chunk over to a thread costs more than
# the extra core gains (benchmarks/threads.py measures where threads start to pay)
MIN_UAVS_PER_THREAD = 3072
# time to draw one world's noise / time to step it (benchmarks/kernel_profile.py measures it); sizes the thread chunks
NOISE_COST = 0.35


@functools.lru_cache(maxsize=32)
def team_thresholds(onsets_per_uav_hour: float, dt: float, max_links: int, allowance: float) -> np.ndarray:
    """The team monitor's CUSUM threshold for each live-link count ``0 .. max_links`` (index 0
    unused), each at the false-alarm budget (:func:`uavspoof_env.core.team.threshold_for_budget`)."""
    h = np.zeros(max_links + 1)
    for df in range(1, max_links + 1):
        h[df] = team.threshold_for_budget(onsets_per_uav_hour, dt, df, allowance)
    return h


def _reverse_slots(neighbours: np.ndarray) -> np.ndarray:
    """``reverse[i, m]``: the slot of ``i`` in the neighbour list of ``j = neighbours[i, m]`` (the
    graph is undirected), -1 in padding."""
    reverse = np.full_like(neighbours, -1)
    for i, row in enumerate(neighbours):
        for m, j in enumerate(row):
            if j >= 0:
                reverse[i, m] = int(np.flatnonzero(neighbours[j] == i)[0])
    return reverse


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


def _field(offset: int, width: int = 2, array: str = "fields"):
    """A named ``(E, N, width)`` (or ``(E, N)``) view of the agent-major state."""
    sl = offset if width == 1 else slice(offset, offset + width)

    def get(self):
        return getattr(self, array)[..., sl]

    def set_(self, value):
        getattr(self, array)[..., sl] = value

    return property(get, set_)


def _zone(offset: int, width: int = 1):
    """A named ``(E, width)`` (or ``(E,)``) view of the first zone slot (the first spoofer)."""
    sl = offset if width == 1 else slice(offset, offset + width)
    return property(lambda self: self.zones[:, 0, sl])


@functools.cache
def _compiled_stream_is_numpys() -> bool:
    """Once per process: the compiled draw gives numpy's numbers (a numpy that changed its
    ziggurat or PCG64 would make it differ); if not, warn and let numpy draw."""
    rng, ref = np.random.default_rng(20261215), np.random.default_rng(20261215)
    st, out = normals.get_state(rng), np.empty(100_000)
    kernel.standard_normals(st, out)
    normals.set_state(rng, st)
    same = np.array_equal(out, ref.standard_normal(out.size)) and rng.standard_normal() == ref.standard_normal()
    if not same:
        msg = "uavspoof_env: the compiled noise draw differs from this numpy's stream; drawing with numpy"
        warnings.warn(msg, RuntimeWarning, stacklevel=2)
    return same


def thread_chunks(E: int, threads: int, noise_cost: float = NOISE_COST) -> np.ndarray:
    """Bounds ``(threads + 1,)`` of contiguous chunks of ``E`` worlds, one per thread, sized so that
    all threads finish together when the calling thread first draws the noise of every chunk in
    order (handing each worker its chunk once drawn) and then steps the last chunk: worker ``j``
    finishes at ``noise_cost * (m_1 + ... + m_j) + m_j``, the calling thread at ``noise_cost * E +
    m_last`` (in units of one world's step)."""
    c: list[float] = []  # worker chunk sizes per unit of the common finish time T
    for _ in range(threads - 1):
        c.append((1.0 - noise_cost * sum(c)) / (1.0 + noise_cost))
    T = E * (1.0 + noise_cost) / (sum(c) + 1.0)
    sizes = [max(0.0, T * x) for x in c]
    bounds = np.round(np.cumsum([0.0] + sizes)).astype(int).clip(0, E)
    return np.append(bounds, E)


class World:
    """Batched state and dynamics. Shared settings come from ``config``; per-world mission data
    (paths, spoofer, ``rho``, step limit) can differ between worlds (:meth:`set_mission`).

    ``num_threads > 1`` steps contiguous chunks of worlds on up to that many threads (the kernel
    runs without the GIL), at most one thread per :data:`MIN_UAVS_PER_THREAD` UAVs;
    ``self.num_threads`` is the number used. The world's generators must not be drawn from by
    another thread during a step (the compiled draw copies the state out and back). The noise stays one stream, drawn in world order by the calling thread: it
    draws each worker's chunk, hands it over and draws the next while the workers step, then steps
    the last chunk itself (:func:`thread_chunks` sizes them so all finish together). So results do
    not depend on the number of threads.
    """

    def __init__(self, config: ScenarioConfig, n_worlds: int = 1, num_threads: int = 1, *, num_envs: int | None = None):
        if num_envs is not None:  # the earlier name of n_worlds
            warnings.warn(
                "World(num_envs=...) is now World(n_worlds=...); num_envs goes in the next release", FutureWarning, stacklevel=2
            )
            n_worlds = num_envs
        for name, value in (("n_worlds", n_worlds), ("num_threads", num_threads)):
            if not (isinstance(value, (int, np.integer)) and not isinstance(value, bool) and value >= 1):
                raise ValueError(f"{name}: must be a positive int, got {value!r}")
        self.config = c = config
        self.E, self.N = E, N = int(n_worlds), c.num_agents
        self.dt = c.dt
        q, p0 = np.diag(c.array("Sigma_w")), np.diag(c.array("P0"))
        self.q_r, self.q_v = q[:2], q[2:]
        self.sigma_G, self.sigma_I = np.diag(c.array("Sigma_G")), np.diag(c.array("Sigma_I"))
        self.a0, self.c0 = p0[:2], p0[2:]
        self.kappa = estimator.axis_imu_gain(self.q_v, self.sigma_I)
        self.q_c = estimator.axis_velocity_noise(self.kappa, self.q_v, self.sigma_I)  # GPS-denied growth of c
        self.P0_scale = np.sqrt(p0)
        self.threshold = detector.cusum_threshold(c.alpha, c.delta, df=2)
        self.neighbours = consensus.neighbour_lists(c.adjacency)  # (N, max degree), padded with -1
        self.reverse = _reverse_slots(self.neighbours)  # i's slot in the list of its m-th neighbour
        self.obs_dim = obs_dim(N, self.neighbours.shape[1], c.zone_slots, c.ranging, c.team_monitor)
        self.K_gps = self._gps_gain_table()
        self.params = self._parameters()
        self.rng = np.random.default_rng()
        self.rngs: list[np.random.Generator] | None = None  # one generator per world (seed a sequence)
        self._all = np.arange(E)
        # state (kernel layout), mission data
        self.fields = np.zeros((E, N, kernel.N_FIELDS))
        self.flags = np.zeros((E, N, kernel.N_FLAGS), dtype=bool)
        # (with GPS re-acquisition, a column more: each UAV's run of consistent alarmed steps)
        self.counters = np.full((E, N, kernel.N_COUNTERS + (c.reacquire_window > 0)), -1, dtype=np.int64)
        self.k = np.zeros(E, dtype=np.int64)
        self.terminated = np.zeros(E, dtype=bool)  # all UAVs of the world arrived
        self.paths = np.zeros((E, N, kernel.N_PATH))
        self.mission = np.zeros((E, kernel.N_MISSION))
        self.K = c.zone_slots  # zone slots: one per spoofer, or max_spoofers
        self.zones = np.zeros((E, self.K, kernel.N_ZONE))
        self.zone_uav = np.zeros((E, N, self.K), dtype=np.int32)  # 2 steps inside + known, per zone slot
        self.history = np.zeros((E, N, 0, 2))  # true positions for a replaying zone (grown by set_mission)
        # attacker_location="estimated": each zone's running sums of signal-strength readings, and the
        # readings' own generators (apart from the noise stream, so the other missions fly as before)
        self.locate = c.attacker_location == "estimated"
        self.rss = np.zeros((E, self.K, 3, 7))  # per zone: F (3 x 3), g (3), M (3 x 3) as columns
        self.rss_rng = np.random.default_rng()
        self.rss_rngs: list[np.random.Generator] | None = None
        # ranging: each UAV's GPS reading, which the kernel writes (empty when off: the kernel skips it),
        # and the range measurements' own generators
        self.ranging = c.ranging
        self.gps = np.zeros((E if c.ranging else 0, N, 2))
        # the team monitor: each UAV's CUSUM, each link's CUSUM and the step of its last alarm; the
        # UAV threshold by live-link count (empty when off: the kernel skips it)
        M = self.neighbours.shape[1]
        n = E if c.team_monitor else 0
        self.team_state = np.zeros((n, N, 1 + 2 * M - kernel.TS_CLEAR_RUN))
        self._team_work = (np.zeros((n, N, M)), np.zeros((n, N, M, 2)), np.zeros((n, N, M), dtype=bool))
        self.team_h = team_thresholds(c.team_false_alarms, c.dt, M, c.team_allowance).copy() if c.team_monitor else np.zeros(1)
        # (the PCG64 states of numpy generators seeded [seed, RANGE_STREAM]; one row, or one per world)
        self.range_states = normals.get_state(np.random.default_rng())[None]
        self.max_steps = np.zeros(E, dtype=np.int64)
        self.ctrl = np.zeros((E, N, 4, 2))
        self._noise = np.empty((E, N, 8))
        self._action_shape = (E, N, action_dim(c.coordination))
        self._obs: np.ndarray | None = None
        self._obs_pool: list[np.ndarray] = []  # step buffers, reused once nothing else refers to them
        self._out_pool: list[np.ndarray] = []
        self.num_threads = max(1, min(int(num_threads), E, E * N // MIN_UAVS_PER_THREAD))
        self._chunks = thread_chunks(E, self.num_threads)
        self._pool = ThreadPoolExecutor(self.num_threads - 1, thread_name_prefix="uavspoof") if self.num_threads > 1 else None
        self.flags[..., kernel.GPS_TRUSTED] = True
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
        # the variance of Est. 1's position innovation per axis at its fixed point, [A P A']_rr + q_r + sigma_G
        # (Eq. (9)'s P^d for Est. 1): what GPS re-acquisition tests a reading against (earlier P are larger)
        self.gps_innovation_var = detector.axis_attack_covariance(alpha, self.q_r, self.sigma_G)
        self.gps_fixed_P = np.concatenate([a, b, c])  # Est. 1's P at its fixed point (a, b, c per axis)
        return np.array(gains)

    def _parameters(self) -> np.ndarray:
        """The parameters every world shares, at the kernel's offsets (``kernel.DT``, ...)."""
        c, w = self.config, self.config.reward
        scalars = {
            kernel.DT: c.dt,
            kernel.V_MAX: c.v_max,
            kernel.U_MAX: c.u_max,
            kernel.THRESHOLD: self.threshold,
            kernel.DELTA: c.delta,
            kernel.ESC_THRESHOLD: detector.chi2_value(c.alpha, 2 if c.escape_test == "position" else 4),
            kernel.ESC_FULL: c.escape_test == "full",
            kernel.ESC_MAX: 100_000,
            kernel.DENY_KNOWN: c.deny_gps_in_known_zone,
            kernel.ARRIVAL_R2: c.arrival_radius**2,
            kernel.W_TRACK: w.track,
            kernel.W_COORD: w.coord,
            kernel.W_EFFORT: w.effort / c.u_max**2,
            kernel.W_ARRIVAL: w.arrival,
            kernel.K_E: c.k_e,
            kernel.K_S: c.k_s,
            kernel.ENV_COORD: c.coordination == "env",
            kernel.LOCATE: c.attacker_location == "estimated",
            kernel.RANGE_NOISE: c.range_noise,
            kernel.RANGE_MAX: c.range_max,
            kernel.RANGE_DROP: c.range_drop,
            kernel.TEAM_ALLOWANCE: c.team_allowance,
            kernel.TEAM_WINDOW: c.team_window,
            kernel.TEAM_MAX_SPOOFED: max(1, (self.N - 1) // 2),  # a strict minority (decision 20)
            kernel.TEAM_GATE: c.gps_monitor == "team",
            kernel.REACQ_WINDOW: c.reacquire_window,
            kernel.REACQ_THRESHOLD: detector.chi2_value(c.alpha, 2),
        }
        if c.team_monitor:
            scalars[kernel.TEAM_H_LINK] = team_thresholds(c.team_false_alarms, c.dt, 1, c.team_allowance)[1]
            scalars[kernel.O_TEAM] = config_layout(c)["team_S"].start
        if c.ranging:
            lay = config_layout(c)
            for col, name in ((kernel.O_GPS, "gps"), (kernel.O_RANGE, "neighbour_range"), (kernel.O_NEIGHBOUR_GPS, "neighbour_gps"),
                              (kernel.O_RANGE_MASK, "range_mask")):  # fmt: skip
                scalars[col] = lay[name].start
        vectors = {  # per axis (x, y); the noise's standard deviations w (4), v^G (2), v^I (2)
            kernel.Q_R: self.q_r,
            kernel.Q_V: self.q_v,
            kernel.SIGMA_G: self.sigma_G,
            kernel.SIGMA_I: self.sigma_I,
            kernel.KAPPA: self.kappa,
            kernel.Q_C: self.q_c,
            kernel.REACQ_VAR: self.gps_innovation_var,
            kernel.REACQ_P: self.gps_fixed_P,
            kernel.ZETA: c.zeta,
            kernel.NOISE_SCALE: np.sqrt(np.concatenate([np.diag(c.array("Sigma_w")), np.diag(c.Sigma_y)])),
        }
        params = np.zeros(kernel.N_PARAMS)
        for offset, value in scalars.items():
            params[offset] = value
        for offset, value in vectors.items():
            params[offset : offset + len(value)] = value
        return params

    # mission data --------------------------------------------------------------------------------
    def set_mission(self, config: ScenarioConfig, env_ids=slice(None)) -> None:
        """Load the paths, spoofers (``attacker``, ``r_effect``, ``known_zone_margin``, ``bias``,
        ``bias_ramp_time``, ..., and ``spoofers``), ``rho``, step limit and ``z_max`` of ``config``
        into the worlds ``env_ids``; a mission with more spoofers than the world's zone slots raises.
        A mission's ``z_max`` of None means the world's ``z_top`` (``3 rho`` of the world's config
        unless it sets ``z_max``), so sampled missions share the world's action scale; batched
        evaluation sets each mission's own.

        Every other setting is compiled for all worlds from the world's config (noise, ``dt``,
        limits, monitor, graph, reward weights; ``k_e``, ``k_s`` with ``coordination="env"``): a
        mission that differs in any of them raises ``ValueError`` naming each field, the
        mission's value and the world's, rather than being flown with the world's."""
        if not isinstance(config, ScenarioConfig):
            raise TypeError(f"mission: expected a ScenarioConfig, got {type(config).__name__}")
        if config.num_agents != self.N:
            raise ValueError(f"num_agents: world has {self.N} agents, mission has {config.num_agents}")
        differ = [] if config is self.config else config.world_differences(self.config)
        if differ:
            raise ValueError(
                f"mission {config.name!r}: settings the world compiles for all its worlds differ from the world's config, "
                f"mission value (world value): {'; '.join(differ)}; only paths, spoofer, rho and step limit change per env"
            )
        ids = np.arange(self.E)[env_ids]
        spoofers = config.spoofer_list
        if len(spoofers) > self.K:
            raise ValueError(
                f"spoofers: mission {config.name!r} has {len(spoofers)} spoofers, the world {self.K} zone slots; "
                "set max_spoofers on the world's config"
            )
        ctrl = np.asarray(config.control_points)
        coef = bezier.power_basis(ctrl)  # (N, 4, 2)
        self.ctrl[ids] = ctrl
        self.paths[ids, :, kernel.COEF_X : kernel.COEF_X + 4] = coef[:, :, 0]
        self.paths[ids, :, kernel.COEF_Y : kernel.COEF_Y + 4] = coef[:, :, 1]
        self.paths[ids, :, kernel.GOAL : kernel.GOAL + 2] = ctrl[:, 3]
        zones = np.zeros((self.K, kernel.N_ZONE))
        for j, sp in enumerate(spoofers):
            z = zones[j]
            z[kernel.Z_CENTRE : kernel.Z_CENTRE + 2] = sp.attacker
            z[kernel.Z_VEL : kernel.Z_VEL + 2] = sp.attacker_velocity
            z[kernel.Z_R_EFFECT] = sp.r_effect
            z[kernel.Z_R_DENY] = sp.r_effect + config.known_zone_margin
            z[kernel.Z_BIAS : kernel.Z_BIAS + 2] = sp.bias
            z[kernel.Z_RAMP] = sp.bias_ramp_time / config.dt
            z[kernel.Z_LAW] = spoofer.BIAS_LAWS.index(sp.bias_law)
            z[kernel.Z_CAPTURE : kernel.Z_CAPTURE + 2] = sp.capture_point
            z[kernel.Z_STEALTH] = (1.0 - sp.stealth_margin) * self.threshold
            z[kernel.Z_DELAY] = max(1, round(sp.meaconing_delay / config.dt))
            z[kernel.Z_START] = np.ceil(sp.start_time / config.dt - 1e-9)  # the first step at or after start_time
            z[kernel.Z_ON] = 1.0
            z[kernel.Z_N_WAYPOINTS] = len(sp.attacker_waypoints)
            z[kernel.Z_WAYPOINTS : kernel.Z_WAYPOINTS + 3 * len(sp.attacker_waypoints)] = np.ravel(sp.attacker_waypoints)
        self.zones[ids] = zones
        self._zones_now(ids)
        replay = [int(z[kernel.Z_DELAY]) for z, sp in zip(zones, spoofers) if sp.bias_law == "meaconing"]
        if replay and self.history.shape[2] <= max(replay):
            self._grow_history(max(replay) + 1)
        m = self.mission
        m[ids, kernel.RHO] = config.rho
        m[ids, kernel.W_PROGRESS] = self.config.reward.progress / np.full(len(ids), config.rho)
        # a mission's own z_max, or the world's z_top (3 rho of the world's config when z_max is None)
        m[ids, kernel.Z_TOP] = self.config.z_top if config.z_max is None else config.z_top
        self.max_steps[ids] = config.max_steps
        # keep the virtual target on the new paths
        s = self.fields[ids, :, kernel.COORD_S]
        for axis, offset in ((0, kernel.COEF_X), (1, kernel.COEF_Y)):
            coefs = [self.paths[ids, :, offset + j] for j in range(4)]
            self.fields[ids, :, kernel.TARGET + axis] = bezier.horner(coefs, s)
        self._obs = None

    def _zones_now(self, ids) -> None:
        """The zones' centres at each world's current step, as the kernel's step sets them."""
        self.zones[ids, :, kernel.Z_NOW : kernel.Z_NOW + 2] = self.zone_centres[ids]

    def _localise(self) -> None:
        """attacker_location="estimated": every UAV within ``rss_range`` r_effect of a transmitting
        spoofer reads its signal strength at its own estimate ``x_hat`` (:mod:`uavspoof_env.core.localise`);
        the team's readings of each zone add to its sums, and the zones table gets the estimate, its
        radius widened by twice the estimate's standard deviation, and the deny radius on that."""
        c = self.config
        on = (self.zones[..., kernel.Z_ON] > 0) & (self.k[:, None] >= self.zones[..., kernel.Z_START])  # (E, K)
        d = np.linalg.norm(self.r[:, :, None, :] - self.zone_centres[:, None], axis=-1)  # (E, N, K)
        hear = on[:, None] & (d <= c.rss_range * np.maximum(self.zones[:, None, :, kernel.Z_R_EFFECT], 1.0))
        noise = np.empty(d.shape)
        if self.rss_rngs is None:
            self.rss_rng.standard_normal(out=noise)
        else:
            for e, gen in enumerate(self.rss_rngs):
                gen.standard_normal(out=noise[e])
        power = localise.received_power(d, RSS_POWER_DB, c.path_loss_exponent, c.rss_shadowing * noise)
        d2 = np.where(hear, localise.range_squared(power, RSS_POWER_DB, c.path_loss_exponent, c.rss_shadowing), np.nan)
        points = np.broadcast_to(self.r_hat[:, :, None, :], (*d.shape, 2))
        F, g, M = localise.sums(np.moveaxis(points, 1, 2), np.moveaxis(d2, 1, 2), c.rss_shadowing, c.path_loss_exponent)
        self.rss += np.concatenate([F, g[..., None], M], axis=-1)
        worlds, slots = np.nonzero(hear.any(axis=1))
        if len(worlds) == 0:
            return
        s = self.rss[worlds, slots]
        x, Sigma, ok = localise.estimate(s[..., :3], s[..., 3], s[..., 4:])
        z = self.zones
        z[worlds[ok], slots[ok], kernel.Z_EST : kernel.Z_EST + 2] = x[ok]
        r = localise.widened_radius(z[worlds, slots, kernel.Z_R_EFFECT][ok], Sigma[ok])
        z[worlds[ok], slots[ok], kernel.Z_EST_R] = r
        z[worlds[ok], slots[ok], kernel.Z_EST_DENY] = r + c.known_zone_margin
        z[worlds[ok], slots[ok], kernel.Z_EST_OK] = 1.0

    def _grow_history(self, H: int) -> None:
        """A ring of ``H`` true positions per UAV for the meaconing law (step ``k`` at ``k % H``),
        keeping every world's last positions in their places (the rows before a world's start hold
        its start, as after a reset)."""
        old, H_old = self.history, self.history.shape[2]
        new = np.empty((self.E, self.N, H, 2))
        new[:] = self.fields[:, :, None, kernel.POS : kernel.POS + 2]  # where no older position is kept
        for e in range(self.E):
            k = int(self.k[e])
            for back in range(min(H_old, k + 1, H)):
                new[e, :, (k - back) % H] = old[e, :, (k - back) % H_old]
        self.history = new

    # (E, N, ...) views for policies, evaluation, rendering and tests ---------------------------------
    r, v, r_hat, v_hat = _field(kernel.POS), _field(kernel.VEL), _field(kernel.POS_HAT), _field(kernel.VEL_HAT)
    r_gps, v_gps, u, g = _field(kernel.POS_GPS), _field(kernel.VEL_GPS), _field(kernel.ACCEL), _field(kernel.TARGET)
    d, d_hat = _field(kernel.BIAS), _field(kernel.BIAS_HAT)
    Pa, Pb, Pc = _field(kernel.P_RR), _field(kernel.P_RV), _field(kernel.P_VV)  # per-axis entries of P, (E, N, 2)
    s, z, S = _field(kernel.COORD_S, 1), _field(kernel.COORD_Z, 1), _field(kernel.CUSUM, 1)
    steps_inside, disagreement = _field(kernel.STEPS_INSIDE, 1), _field(kernel.DISAGREEMENT, 1)
    alarm, gps_trusted = _field(kernel.ALARM, 1, "flags"), _field(kernel.GPS_TRUSTED, 1, "flags")
    in_zone, attacker_known = _field(kernel.IN_ZONE, 1, "flags"), _field(kernel.ATTACKER_KNOWN, 1, "flags")  # any zone
    arrived = _field(kernel.ARRIVED, 1, "flags")
    k_a, k_esc = _field(kernel.DETECTION_STEP, 1, "counters"), _field(kernel.ESCAPE_STEPS, 1, "counters")
    arrival_step = _field(kernel.ARRIVAL_STEP, 1, "counters")
    rho = _field(kernel.RHO, 1, "mission")
    goal = _field(kernel.GOAL, 2, "paths")

    @property
    def x(self) -> np.ndarray:
        """True state ``[r^x, r^y, v^x, v^y]``, ``(E, N, 4)``."""
        return self.fields[..., kernel.POS : kernel.POS + 4].copy()

    @property
    def x_hat(self) -> np.ndarray:
        """On-board estimate, ``(E, N, 4)``."""
        return self.fields[..., kernel.POS_HAT : kernel.POS_HAT + 4].copy()

    @property
    def x_hat_gps(self) -> np.ndarray:
        """Estimate of the always-GPS filter (Est. 1), ``(E, N, 4)``."""
        return self.fields[..., kernel.POS_GPS : kernel.POS_GPS + 4].copy()

    # the first spoofer's zone, (E, ...) views: the paper's one spoofer
    attacker, attacker_velocity = _zone(kernel.Z_CENTRE, 2), _zone(kernel.Z_VEL, 2)
    r_effect, bias, ramp_steps = _zone(kernel.Z_R_EFFECT), _zone(kernel.Z_BIAS, 2), _zone(kernel.Z_RAMP)

    @property
    def zone_centre(self) -> np.ndarray:
        """Where each world's first spoofer zone is now, ``x^a_k = x^a + v^a k dt``, ``(E, 2)``."""
        return self.zone_centres[:, 0]

    @property
    def zone_centres(self) -> np.ndarray:
        """Where every zone slot's centre is now, ``(E, K, 2)`` (unused slots: 0)."""
        t = (self.k * self.config.dt)[:, None, None]
        out = self.zones[..., kernel.Z_CENTRE : kernel.Z_CENTRE + 2] + self.zones[..., kernel.Z_VEL : kernel.Z_VEL + 2] * t
        for e, j in zip(*np.nonzero(self.zones[..., kernel.Z_N_WAYPOINTS] > 0)):  # zones on a route
            n = int(self.zones[e, j, kernel.Z_N_WAYPOINTS])
            out[e, j] = spoofer.route_point(self.zones[e, j], kernel.Z_CENTRE, kernel.Z_WAYPOINTS, n, t[e, 0, 0])
        return out

    @property
    def zone_known(self) -> np.ndarray:
        """Which zones each UAV knows, ``(E, N, K)`` bool."""
        return (self.zone_uav & kernel.KNOWN_BIT) > 0

    @property
    def zone_steps(self) -> np.ndarray:
        """Each UAV's steps inside each zone (0 outside), ``(E, N, K)``."""
        return self.zone_uav >> 1

    @property
    def P(self) -> np.ndarray:
        """``P_k`` as ``(E, N, 4, 4)`` in the state order ``[r^x, r^y, v^x, v^y]``."""
        abc = self.fields[..., kernel.P_AXES].reshape(-1, 6)
        return kernel.covariance_matrices(abc).reshape(self.E, self.N, 4, 4)

    # reset / step --------------------------------------------------------------------------------
    def seed(self, seed) -> None:
        """One generator for all worlds (``seed`` an int or None), or one per world (``seed`` a sequence
        of ``n_worlds`` seeds): then world ``e`` flies exactly the episode of a one-world World seeded
        with ``seed[e]``, which batched evaluation uses."""
        if isinstance(seed, (list, tuple, np.ndarray)):
            if len(seed) != self.E:
                raise ValueError(f"seed: expected one seed per world ({self.E}), got {len(seed)}")
            for e, s in enumerate(seed):
                if check_seed(s, f"seed[{e}]") is None:
                    raise TypeError(f"seed[{e}]: expected an int >= 0, got None (a seed per world, or one seed for all)")
            self.rngs = [np.random.default_rng(s) for s in seed]
            self.rng = self.rngs[0]
            self.rss_rngs = [np.random.default_rng([int(s), RSS_STREAM]) for s in seed]
            self.range_states = np.stack([normals.get_state(np.random.default_rng([int(s), RANGE_STREAM])) for s in seed])
        else:
            seed = check_seed(seed)
            self.rngs = None
            self.rng = np.random.default_rng(seed)
            self.rss_rngs = None
            self.rss_rng = np.random.default_rng(None if seed is None else [int(seed), RSS_STREAM])
            self.range_states = normals.get_state(np.random.default_rng(None if seed is None else [int(seed), RANGE_STREAM]))[
                None
            ]

    def _normals(self, out: np.ndarray, ids: np.ndarray) -> None:
        """Standard normals for the worlds ``ids`` into ``out`` (``(len(ids), N, m)``), from each world's
        own generator when there is one per world."""
        if self.rngs is None:
            self.rng.standard_normal(out=out)
        else:
            for j, e in enumerate(ids):
                self.rngs[e].standard_normal(out=out[j])

    def _compiled_draw(self, size: int) -> bool:
        """Whether ``size`` normals come from compiled code (:mod:`uavspoof_env.sim.normals`): one
        PCG64 generator, enough numbers to beat numpy's call, and numpy's stream reproduced by the
        compiled draw in this process (the same numbers either way)."""
        return self.rngs is None and size >= COMPILED_NOISE_MIN and normals.is_pcg64(self.rng) and _compiled_stream_is_numpys()

    def _draw_noise(self, lo: int, hi: int) -> None:
        """The step's standard normals of worlds ``[lo, hi)`` into the noise buffer, next in their stream."""
        out = self._noise[lo:hi]
        if self._compiled_draw(out.size):
            st = normals.get_state(self.rng)
            kernel.standard_normals(st, out)
            normals.set_state(self.rng, st)
        else:
            self._normals(out, self._all[lo:hi])

    def reset(self, env_ids=slice(None)) -> None:
        """Put the worlds ``env_ids`` at the start of their mission: UAVs at rest on ``P^(0)``,
        estimate drawn from ``N(x_0, P0)``, detector cleared, coordination states at 0.

        A reset of every world writes a fresh observation buffer; a reset of some worlds (the vector
        envs' autoreset) rewrites their rows in the current one."""
        ids = np.arange(self.E)[env_ids]
        start = self.ctrl[ids, :, 0]  # (n, N, 2)
        e = np.empty((len(ids), self.N, 4))
        self._normals(e, ids)
        e *= self.P0_scale
        f = np.zeros((len(ids), self.N, kernel.N_FIELDS))
        f[..., kernel.POS : kernel.POS + 2] = f[..., kernel.TARGET : kernel.TARGET + 2] = start  # g_i(0)
        f[..., kernel.POS_HAT : kernel.POS_HAT + 2] = f[..., kernel.POS_GPS : kernel.POS_GPS + 2] = start + e[..., :2]
        f[..., kernel.VEL_HAT : kernel.VEL_HAT + 2] = f[..., kernel.VEL_GPS : kernel.VEL_GPS + 2] = e[..., 2:]
        f[..., kernel.P_RR : kernel.P_RR + 2], f[..., kernel.P_VV : kernel.P_VV + 2] = self.a0, self.c0
        self.fields[ids] = f
        if self.ranging:  # no reading before the first step: the broadcast is the initial estimate
            self.gps[ids] = f[..., kernel.POS_HAT : kernel.POS_HAT + 2]
        self.flags[ids] = False
        self.flags[ids, :, kernel.GPS_TRUSTED] = True
        self.counters[ids] = -1
        self.zone_uav[ids] = 0.0
        self.rss[ids] = 0.0
        self.zones[ids, :, kernel.Z_EST_OK] = 0.0
        self.k[ids] = 0
        self._zones_now(ids)
        self.history[ids] = start[:, :, None, :]  # r_{k - tau} before the start: the start
        self.terminated[ids] = False
        if len(ids) == self.E or self._obs is None:
            self._obs = None  # a fresh buffer, written for every world
            self.observations()
            return
        for e0 in ids:  # usually one world
            self._write_observations(e0, e0 + 1, self._obs)

    def observations(self) -> np.ndarray:
        """Observation of every agent, ``(E, N, obs_dim)`` float32, layout :data:`observation.FIELDS`.
        A fresh buffer after every step and full reset, never written again by a later step."""
        if self._obs is None:
            self._obs = _recycled(self._obs_pool, (self.E, self.N, self.obs_dim), np.float32)
            self._write_observations(0, self.E, self._obs)
        return self._obs

    def _write_observations(self, e0: int, e1: int, obs: np.ndarray, ranging: bool = True) -> None:
        state = (self.fields, self.flags, self.counters, self.k, self.paths, self.zones, self.zone_uav, self.params)
        kernel.write_observations(e0, e1, *state, self.neighbours, obs)
        if ranging and self.ranging:
            self._write_ranging(e0, e1, obs)

    def _write_ranging(self, e0: int, e1: int, obs: np.ndarray) -> None:
        """ranging, outside the step (after a reset, or after a threaded step): the ranging fields of
        worlds ``[e0, e1)`` (:func:`~uavspoof_env.sim.kernel.write_ranging`, which the serial step
        calls itself). Ranging draws from :attr:`range_states` alone, apart from every other stream,
        so that turning it on changes no other number."""
        state = (
            self.range_states,
            self.fields,
            self.gps,
            self.neighbours,
            self.reverse,
            self.params,
            obs,
            self.k,
            self.team_state,
            self.team_h,
        )
        kernel.write_ranging(e0, e1, *state, *self._team_work, self.flags)

    def step(self, actions: np.ndarray) -> dict[str, np.ndarray]:
        """Advance every world one step with the normalised actions ``(E, N, action_dim)`` (mapped by
        :mod:`uavspoof_env.sim.actions`). Returns the step's reward, costs and tracking error ``(E, N)``
        and the episode flags ``terminated``, ``truncated`` ``(E,)``; :meth:`observations` then
        holds the new observations. Actions must be finite (the envs check them); float32 actions
        are widened in the kernel (exactly, as a float64 copy would be)."""
        a = actions
        if type(a) is not np.ndarray or not kernel_ready(a):
            a = np.ascontiguousarray(actions, dtype=np.float64)
        E, N = self.E, self.N
        if a.shape != self._action_shape:
            raise ValueError(f"actions: expected shape {self._action_shape}, got {a.shape}")
        out = _recycled(self._out_pool, (len(kernel.OUTCOME_KEYS), E, N), np.float64)
        truncated = np.empty(E, dtype=bool)
        self._obs = None  # so the last buffer is reused (still in cache) unless a caller holds it
        obs = _recycled(self._obs_pool, (E, N, self.obs_dim), np.float32)
        args: tuple[np.ndarray, ...] = (a, self._noise, self.fields, self.flags, self.counters, self.k, self.terminated)
        args += (self.paths, self.mission, self.zones, self.zone_uav, self.history, self.max_steps, self.params, self.K_gps)
        range_st = self.range_states if self.ranging and self._pool is None else _NO_RANGING
        args += (self.neighbours, self.gps, self.reverse, range_st, self.team_state, self.team_h, *self._team_work)
        args += (out, truncated, obs)
        if self._pool is None:
            if self._compiled_draw(self._noise.size):  # the kernel draws as it goes
                st = normals.get_state(self.rng)
                kernel.step_worlds(0, E, st, *args)
                normals.set_state(self.rng, st)
            else:  # a few normals: numpy's call into the buffer is cheaper
                self._normals(self._noise, self._all)
                kernel.step_worlds(0, E, _NO_STATE, *args)
        else:  # threads: noise drawn into the buffer chunk by chunk, each handed over once drawn
            bounds, jobs = self._chunks, []
            try:
                for t in range(self.num_threads):  # the workers' chunks first, the calling thread's last
                    lo, hi = bounds[t], bounds[t + 1]
                    self._draw_noise(lo, hi)
                    if t < self.num_threads - 1:
                        jobs.append(self._pool.submit(kernel.step_worlds, lo, hi, _NO_STATE, *args))
                    else:
                        kernel.step_worlds(lo, hi, _NO_STATE, *args)
            finally:  # an interrupt (Ctrl-C) still waits for the workers: none writes after step returns
                wait(jobs)
            for job in jobs:
                job.result()
        if self.ranging and range_st.shape[0] == 0:  # the threaded step leaves the ranging fields to this pass
            self._write_ranging(0, E, obs)
        if self.locate:  # the step's signal-strength readings, then the observations with the new estimates
            self._localise()
            self._write_observations(0, E, obs, ranging=False)
        self._obs = obs
        result = dict(zip(kernel.OUTCOME_KEYS, out))
        result["terminated"] = self.terminated.copy()
        result["truncated"] = truncated
        return result

    def close(self) -> None:
        """Stop the worker threads (``num_threads > 1``); the world steps serially after it."""
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
        self.num_threads, self._chunks = 1, thread_chunks(self.E, 1)
