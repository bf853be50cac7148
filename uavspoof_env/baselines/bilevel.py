"""The paper's safety-constrained bi-level controller (Sec. "Safety Constrained Bi-level Control
Framework").

Coordination level: Eq. (5) with the attack term ``z_hat`` over the communication graph.
Safety-critical level, per UAV, switched by the detector's alarm:

- robust controller: PD tracking with velocity feed-forward (:mod:`uavspoof_env.baselines.pd`); once the
  attacker's zone is known its reference walks around the zone (:mod:`uavspoof_env.baselines.avoid`,
  docs/decisions.md#after-the-escape), so the UAV does not re-enter it;
- escape controller (ESC, :mod:`uavspoof_env.baselines.esc`) while the alarm is up and the attacker is known:
  Program III.1 with horizon ``N = k_esc + 50`` (any length: 40 blocked stages, built once per
  process) and the deadline ``k_a + k_esc`` fixed in absolute time, re-solved every step,
  warm-started, by FATROP (``solver="ipopt"`` for the reference). A failed solve never raises: the
  UAV accelerates straight away from the attacker for that step and the failure is counted.

A detection long after the zone entry (a slowly ramped bias absorbed by the GPS-fusing filter,
docs/decisions.md#late-detections) leaves the env's estimate far off and the alarm clearing on it
while the UAV is deep inside. Then (:mod:`uavspoof_env.baselines.rollback`) the policy flies on an estimate rolled back to its zone
entry and, alarm or not, dashes out at ``u_max`` in the direction that leaves
``r_effect + margin`` soonest (:meth:`BiLevel._dash`, in place of the ESC) until that estimate is
first out of it. A prompt detection (every ``paper`` episode) changes nothing.

A moving zone (``attacker_velocity``, docs/decisions.md#moving-spoofer): its velocity comes from
the centre the UAV is told on two successive steps; while it moves, the UAV dashes out of where
the zone goes in place of the ESC, and its robust controller walks round the zone ``LOOKAHEAD_S``
ahead. A static zone (the paper's) is flown exactly as above.

Several spoofers (``spoofers``, docs/decisions.md#spoofer-list): each UAV flies the logic above
against the known zone nearest its estimate (by the distance to its edge), re-chosen every step,
with each zone's velocity tracked in its own slot; the coordination law's attack term counts every
known zone. Where other known zones come within ``avoid_margin`` of it (overlapping or chained
zones), the UAV dashes out of all of them at once (the fastest exit from their union, in place of
the ESC, whose program holds one zone), and its robust controller walks round the smallest circle
that holds them. A zone not yet known cannot be avoided.

The held escape (``escape="held"``; ``"auto"``, the default, holds it exactly when the world has
several zone slots or the team monitor's verdict gates GPS, docs/decisions.md#spoofer-list): every
escape is the dash, out of each zone
near the UAV by the ESC margin plus twice the estimate's largest position standard deviation, and
it stays on until the estimate is out, whether or not the alarm has cleared; the robust controller
closes on no known zone faster than it could stop at half ``u_max`` before its ``r_effect + margin``
(:func:`uavspoof_env.baselines.avoid.keep_out`); its walk round keeps the side it took, so a target straight
across the circle does not hold it where it is; and a target inside the circle the UAV walks round
counts as attacked in Eq. (5), so it moves on instead of waiting for a UAV that cannot reach it. ``escape="paper"`` keeps the paper's handover: the robust controller takes
over when the alarm clears. With one zone ``"auto"`` is the paper's, so every one-spoofer flight
on the paper's monitor is as before.

Either monitor (``gps_monitor``, docs/decisions.md#gps-re-acquisition): the alarm the policy reads
is the one that gates GPS in the environment's on-board estimator, the paper's CUSUM or the team
monitor's verdict, so the escape, the deadline and the walk round are the same on both.
``BiLevel(env, monitor="team")`` says which one it is meant for and refuses an environment that
gates GPS with the other.

Per-row overrides of the escape's four decisions (:meth:`BiLevel.override`; the escape-structured
set-up, docs/learned-policies.md#the-escape-structured-set-up): each UAV's escape margin (in place
of ``weights.margin`` where the escape is decided: whether the UAV is still inside, the ESC's
potential radius and the dash's exit radius; the robust controller's ``keep_out`` keeps the
weights' margin), whether its escape is held (the held escape's latch and dash for that UAV, or
the paper's handover), a heading offset of its dash, and the side of the walk round that follows
its escape (:meth:`BiLevel._walk_round`). Their defaults are today's values, and with them every
flight is the one above, bit for bit.

After every act, ``BiLevel.guard`` marks the UAVs whose safety level is engaged: the alarm is
up, the UAV escapes or flies on a rolled-back estimate, or a known zone lies within its avoidance
radius plus ``GUARD_MARGIN``. A shielded residual (docs/learned-policies.md#learners-and-set-ups) adds its
correction only where it is clear.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from uavspoof_env.baselines.avoid import _segment_hits_circle, avoid_reference, keep_out
from uavspoof_env.baselines.esc import EscapeController, ESCWeights
from uavspoof_env.baselines.pd import pd_law
from uavspoof_env.baselines.rollback import RollbackMonitor
from uavspoof_env.baselines.scripted import CoordinatedPD
from uavspoof_env.core import bezier, model, spoofer

LOOKAHEAD_S = 4.0  # s: how far ahead the robust controller meets a moving zone
GUARD_MARGIN = 20.0  # m beyond the avoidance radius where the safety level still counts as engaged
ESCAPES = ("auto", "paper", "held")
HOLDS = (-1, 0, 1)  # BiLevel.override(hold=...): the paper's handover, bilevel's own choice, the held escape
SIDES = (-1, 0, 1)  # BiLevel.override(side=...): clockwise, bilevel's own (the shortest way), counter-clockwise
MAX_DASH_OFFSET = np.pi / 2  # rad: the largest heading offset of the dash (beyond it the dash would turn back in)


def rotate(u: np.ndarray, angle: float) -> np.ndarray:
    """The vector ``u (2,)`` turned counter-clockwise by ``angle`` (rad)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([c * u[0] - s * u[1], s * u[0] + c * u[1]])


def enclosing_circle(c1: np.ndarray, r1: float, c2: np.ndarray, r2: float) -> tuple[np.ndarray, float]:
    """The smallest circle that holds the circles ``(c1, r1)`` and ``(c2, r2)``."""
    d = float(np.linalg.norm(c2 - c1))
    if d + r2 <= r1:
        return c1, r1
    if d + r1 <= r2:
        return c2, r2
    R = (d + r1 + r2) / 2.0
    return c1 + (c2 - c1) / d * (R - r1), R


def position_std(P: np.ndarray) -> np.ndarray:
    """The largest standard deviation of the position estimate, from the observation's ``P``
    field ``(N, 10)`` (upper triangle of ``P_k``, row-major): the root of the larger eigenvalue of
    its position block ``[[P00, P01], [P01, P11]]``."""
    a, b, c = P[:, 0], P[:, 1], P[:, 4]
    return np.sqrt((a + c) / 2.0 + np.sqrt(((a - c) / 2.0) ** 2 + b**2))


class BiLevel(CoordinatedPD):
    name = "bilevel"
    stateless = False  # who is escaping, each ESC's warm start, the rollback monitor

    def __init__(
        self,
        env,
        weights: ESCWeights = ESCWeights(),  # noqa: B008  (frozen dataclass)
        horizon_extra: int = 50,
        solver: str = "fatrop",
        stages: int = 40,
        solver_options: dict | None = None,
        avoid_margin: float = 20.0,
        escape: str = "auto",
        monitor: str | None = None,
        **kw,
    ):
        if escape not in ESCAPES:
            raise ValueError(f"escape: {escape!r} is not one of {ESCAPES}")
        # whose alarm gates GPS is the on-board estimator's, a setting of the environment (gps_monitor):
        # the policy reacts to that alarm, and a monitor named here must be the one the env flies
        gate = env.config.gps_monitor
        if monitor is not None and monitor != gate:
            team = ", with ranging=True and team_monitor=True" if monitor == "team" else ""
            raise ValueError(
                f"monitor: {monitor!r} needs the environment made with gps_monitor={monitor!r}{team}; "
                f"this one has gps_monitor={gate!r}"
            )
        self.monitor = gate
        self.escape = escape
        m = model.system_matrices(env.config.dt)
        self.A, self.B = m["A"], m["B"]
        self.weights, self.horizon_extra = weights, horizon_extra
        self.esc_settings: dict[str, Any] = {"solver": solver, "stages": stages, "solver_options": solver_options}
        self._avoid_margin = avoid_margin
        self._esc: dict[int, EscapeController] = {}  # per row (UAV of a world)
        self._rows = 0
        super().__init__(env, **kw)  # flies env.config (set_missions)

    def set_mission(self, config) -> None:
        """Fly another mission with the same team (paths, spoofer, rho); keeps the built ESCs."""
        if config.num_agents != len(self.agents):
            raise ValueError(f"num_agents: policy flies {len(self.agents)} UAVs, mission has {config.num_agents}")
        self.set_missions([config])

    def set_missions(self, missions: list) -> None:
        """Fly one world per mission (:meth:`uavspoof_env.policy.Policy.set_missions`): every
        per-UAV state below has a row per UAV of each world; the ESCs already built are kept."""
        super().set_missions(missions)
        c, R = self.config, self.rows
        self.hold = self._holds(c)  # zone slots: the same in every world
        # the robust controller circles the zone outside the radius where the monitor denies GPS
        # (r_effect + known_zone_margin), or its estimate drifts while it circles
        margin = np.broadcast_to(self.per_row("known_zone_margin"), (R,))
        self.avoid_margin = np.maximum(self._avoid_margin, margin + 5.0)
        self.ctrl_points = np.concatenate([np.asarray(m.control_points) for m in self.missions])
        self.rho_rows = np.broadcast_to(self.rho, (R,))
        self.rollback = RollbackMonitor(R, c, self.A, self.B, margin)
        if R != self._rows:
            self._rows = R
            self._escaping = np.zeros(R, dtype=bool)
            self.guard = np.zeros(R, dtype=bool)  # safety level engaged at the last act
            self._latched = np.zeros(R, dtype=bool)  # ESC kept on after a rollback
            self._turn = np.zeros(R, dtype=int)  # held escape: the side each UAV walks round
            self._neutral_overrides(R)
            # the known zone's centre of the last step and its velocity, from what the UAV is told: a
            # moving spoofer is met where it will be at the deadline (0 for the paper's static one)
            self._centre = np.full((R, c.zone_slots, 2), np.nan)  # every zone slot's centre, for its velocity
            self._centre_velocity = np.zeros((R, 2))  # of the zone each UAV flies against
            self.active_rows = np.ones(R, dtype=bool)  # the rows of worlds still flying (act_batch)
            self._clear_stats()
        # several zones: per UAV the known zones near its nearest one, and the circle that holds them
        self._cluster: list[tuple[np.ndarray, np.ndarray]] | None = None
        self._round: tuple[np.ndarray, np.ndarray] | None = None
        # build the escape program now (once per process and setting, about 0.1-0.3 s), not at the
        # first detection, where it would hold up act() for several control periods; every
        # horizon N = k_esc + horizon_extra >= stages shares the program of `stages` blocked stages
        stages = self.esc_settings["stages"]
        if stages <= self.horizon_extra:
            for i in range(R):
                self._controller(i, stages)

    def _clear_stats(self) -> None:
        self.solve_times: list[float] = []
        self.solve_rows: list[int] = []  # the row of each solve
        # per row: escape solves, those whose first call failed (Ipopt finished them), failures
        self.row_solves, self.row_fallbacks, self.row_failures = (np.zeros(self.rows, dtype=int) for _ in range(3))

    solves = property(lambda self: int(self.row_solves.sum()), doc="Escape solves so far, every world's.")
    fallbacks = property(lambda self: int(self.row_fallbacks.sum()), doc="Solves Ipopt finished after FATROP.")
    failures = property(lambda self: int(self.row_failures.sum()), doc="Solves that failed (the UAV flew straight out).")

    def reset(self, seed: int | None = None) -> None:
        for esc in self._esc.values():
            esc.reset()
        self._escaping[:] = False
        self.guard[:] = False
        self.rollback.reset()
        self._latched[:] = False
        self._turn[:] = 0
        self._centre[:] = np.nan
        self._centre_velocity[:] = 0.0
        self.active_rows[:] = True
        self._neutral_overrides(self._rows)
        self._clear_stats()

    # per-row overrides of the escape's decisions (module docstring) ----------------------------------
    def _neutral_overrides(self, R: int) -> None:
        self.escape_margin = np.full(R, float(self.weights.margin))  # m, per row
        self.hold_override = np.zeros(R, dtype=int)  # one of HOLDS per row
        self.dash_offset = np.zeros(R)  # rad, per row
        self.side = np.zeros(R, dtype=int)  # one of SIDES per row: asked for the next walk round
        self.walk_side = np.zeros(R, dtype=int)  # the side of each row's walk round in progress (0: bilevel's own)
        self._togo = np.full(R, np.nan)  # its angle left to the target's bearing at the last step

    escaping = property(lambda self: self._escaping, doc="The rows that escaped at the last act (bool, read-only use).")
    held = property(lambda self: self._latched, doc="The rows whose escape is held on (held escape, rollback), at the last act.")

    def override(
        self,
        rows: Any = None,
        *,
        margin: Any = None,
        hold: Any = None,
        dash_offset: Any = None,
        side: Any = None,
    ) -> None:
        """Set the escape's decisions of the rows ``rows`` (default: every row), each a number or
        one per row; one left ``None`` keeps its value. ``margin``: the escape margin (m, finite,
        ``>= 0``; default ``weights.margin``); ``hold``: ``1`` the held escape, ``-1`` the paper's
        handover, ``0`` bilevel's own (held exactly where the mission has several zone slots, or
        ``escape="held"``); ``dash_offset``: the dash's heading offset (rad, counter-clockwise,
        ``|.| <= pi / 2``; 0 by default), acting where the escape is the dash; ``side``: the walk
        round's side (``1`` counter-clockwise, ``-1`` clockwise, ``0`` bilevel's own), taken by the
        walk round that follows the escape (:meth:`_walk_round`). A value out
        of its range raises ``ValueError`` naming the field, the row and the value; nothing is set
        then. docs/learned-policies.md#the-escape-structured-set-up"""
        idx = np.arange(self._rows)[slice(None) if rows is None else rows]
        new = {}
        for name, value, ok, what in (
            ("margin", margin, lambda v: np.isfinite(v) & (v >= 0.0), "a finite margin >= 0 m"),
            ("hold", hold, lambda v: np.isin(v, HOLDS), f"one of {HOLDS}"),
            (
                "dash_offset",
                dash_offset,
                lambda v: np.isfinite(v) & (np.abs(v) <= MAX_DASH_OFFSET),
                "a finite angle within +-pi/2 rad",
            ),
            ("side", side, lambda v: np.isin(v, SIDES), f"one of {SIDES}"),
        ):
            if value is None:
                continue
            v = np.asarray(value)
            if v.dtype == bool or not np.issubdtype(v.dtype, np.number):
                raise ValueError(f"{name}: {what}, got {value!r}")
            try:
                v = np.broadcast_to(v.astype(float), idx.shape)
            except ValueError:
                raise ValueError(f"{name}: a number or one per row ({len(idx)}), got shape {np.shape(value)}") from None
            bad = ~ok(v)
            if bad.any():
                j = int(np.argmax(bad))
                raise ValueError(f"{name}: {what}, got {float(v[j])!r} for row {int(idx[j])}")
            new[name] = v
        if "margin" in new:
            self.escape_margin[idx] = new["margin"]
        if "hold" in new:
            self.hold_override[idx] = new["hold"].astype(int)
        if "dash_offset" in new:
            self.dash_offset[idx] = new["dash_offset"]
        if "side" in new:
            self.side[idx] = new["side"].astype(int)

    def holds_rows(self) -> np.ndarray:
        """Per row, whether its escape is held: its ``hold`` override, or bilevel's own (``self.hold``)."""
        return np.where(self.hold_override > 0, True, np.where(self.hold_override < 0, False, self.hold))

    def act_batch(self, obs: np.ndarray, active: np.ndarray | None = None) -> np.ndarray:
        """:meth:`uavspoof_env.policy.Policy.act_batch`; no escape is solved in a world that has
        ended."""
        self.set_active(active, obs.shape[1])
        return super().act_batch(obs, active)

    def set_active(self, active: np.ndarray | None, n: int) -> None:
        """The worlds ``active (E,)`` of ``n`` UAVs each still fly (``None``: all)."""
        self.active_rows = np.ones(self.rows, dtype=bool) if active is None else np.repeat(active, n)

    def get_state(self) -> dict:
        """The policy's state across steps (who is escaping, each ESC's warm start), for checkpoints."""
        return {
            "escaping": self._escaping.copy(),
            "guard": self.guard.copy(),
            "latched": self._latched.copy(),
            "turn": self._turn.copy(),
            "rollback": self.rollback.get_state(),
            "centre": self._centre.copy(),
            "centre_velocity": self._centre_velocity.copy(),
            "esc": {i: esc.get_state() for i, esc in self._esc.items()},
            "overrides": {
                "margin": self.escape_margin.copy(),
                "hold": self.hold_override.copy(),
                "dash_offset": self.dash_offset.copy(),
                "side": self.side.copy(),
                "walk_side": self.walk_side.copy(),
                "togo": self._togo.copy(),
            },
        }

    def set_state(self, state: dict) -> None:
        """Restore :meth:`get_state` on a policy flying the same mission (call ``set_mission`` first)."""
        self._escaping[:] = state["escaping"]
        self.guard[:] = state.get("guard", False)
        self._latched[:] = state["latched"]
        self._turn[:] = state.get("turn", 0)
        self.rollback.set_state(state["rollback"])
        self._centre[:] = np.reshape(state["centre"], self._centre.shape) if "centre" in state else np.nan
        self._centre_velocity[:] = state.get("centre_velocity", 0.0)
        for i, saved in state["esc"].items():
            self._controller(i, saved["N"]).set_state(saved)  # built here (once per process and setting)
        self._neutral_overrides(self._rows)
        saved = state.get("overrides")  # none in a state saved before the overrides: the neutral ones
        if saved is not None:
            self.escape_margin[:], self.hold_override[:] = saved["margin"], saved["hold"]
            self.dash_offset[:], self.side[:] = saved["dash_offset"], saved["side"]
            self.walk_side[:], self._togo[:] = saved["walk_side"], saved["togo"]

    def stats(self, world: int | None = None) -> dict:
        """Solver counters and solve times, of every world or of world ``world`` (a batched flight)."""
        rows = slice(None) if world is None else slice(world * len(self.agents), (world + 1) * len(self.agents))
        times = np.asarray(self.solve_times)
        if world is not None:
            times = times[(np.asarray(self.solve_rows, dtype=int) // len(self.agents)) == world]
        t = times * 1e3
        return {
            "esc_solves": int(self.row_solves[rows].sum()),
            "esc_failures": int(self.row_failures[rows].sum()),
            "esc_fallbacks": int(self.row_fallbacks[rows].sum()),  # solves whose first call failed and Ipopt finished (or failed)
            "esc_solve_ms_median": float(np.median(t)) if t.size else None,
            "esc_solve_ms_p95": float(np.percentile(t, 95)) if t.size else None,
            "esc_solve_ms_max": float(t.max()) if t.size else None,
            "esc_solve_ms": np.round(t, 3).tolist(),
        }

    def _holds(self, config) -> bool:
        """Whether this mission flies the held escape (see the module's docstring)."""
        held = config.zone_slots > 1 or config.gps_monitor == "team"  # the team verdict does not clear inside
        return self.escape == "held" or (self.escape == "auto" and held)

    def _controller(self, i: int, horizon: int) -> EscapeController:
        """UAV ``i``'s ESC; one built for ``stages`` serves every horizon ``N >= stages``."""
        esc = self._esc.get(i)
        if esc is None or esc.M != min(self.esc_settings["stages"], horizon):
            c = self.config
            esc = EscapeController(self.A, self.B, horizon, c.v_max, c.u_max, self.weights, **self.esc_settings)
            self._esc[i] = esc
        return esc

    def _nearest_zone(self, obs: np.ndarray) -> np.ndarray:
        """The observation with, in the attacker fields of each UAV, the known zone nearest its
        estimate, swapped with the first slot (so the set of zones is kept; with one spoofer
        nothing changes); each slot's centre tracked for its velocity."""
        known, centres, radii = self.zones(obs)
        rows = np.arange(len(obs))
        j = np.zeros(len(obs), dtype=int)
        if known.shape[1] > 1:
            gap = np.linalg.norm(centres - self.field(obs, "x_hat")[:, None, :2], axis=2) - radii
            j = np.argmin(np.where(known, gap, np.inf), axis=1)
            order = np.tile(np.arange(known.shape[1]), (len(obs), 1))
            order[rows, j], order[:, 0] = 0, j  # swap slot j and slot 0
            slots = np.concatenate(
                [known[rows[:, None], order, None], centres[rows[:, None], order], radii[rows[:, None], order, None]], axis=2
            )
            obs = obs.copy()
            obs[:, self.layout["attacker_known"]] = slots[:, 0, :1]
            obs[:, self.layout["attacker"]] = slots[:, 0, 1:3]
            obs[:, self.layout["r_effect"]] = slots[:, 0, 3:]
            obs[:, self.layout["zones"]] = slots[:, 1:].reshape(len(obs), -1)
        self._track_zone(centres, known)
        self._centre_velocity = self._slot_velocity[rows, j]
        self._round = self._cluster = None
        if known.shape[1] > 1:
            self._cluster, self._round = self._clusters(known, centres, radii, j)
        return obs

    def _clusters(self, known: np.ndarray, centres: np.ndarray, radii: np.ndarray, j: np.ndarray):
        """Per UAV, zone ``j`` and every known zone whose edge comes within ``avoid_margin`` of
        the circle that holds those taken so far: their centres and radii (a list of ``(m, 2)``,
        ``(m,)``), and that circle (centres ``(N, 2)``, radii ``(N,)``)."""
        rows = np.arange(len(j))
        centre, radius = centres[rows, j].copy(), radii[rows, j].copy()
        cluster = []
        for i in rows.tolist():
            taken, todo = [int(j[i])], set(np.flatnonzero(known[i]).tolist()) - {int(j[i])}
            grown = True
            while todo and grown:
                grown = False
                for m in sorted(todo):
                    if np.linalg.norm(centres[i, m] - centre[i]) - radii[i, m] - radius[i] < self.avoid_margin[i]:
                        centre[i], radius[i] = enclosing_circle(centre[i], radius[i], centres[i, m], radii[i, m])
                        taken.append(m)
                        todo.discard(m)
                        grown = True
            cluster.append((centres[i, taken], radii[i, taken]))
        return cluster, (centre, radius)

    def act_array(self, obs: np.ndarray) -> np.ndarray:
        obs = self._nearest_zone(obs)
        sl, known = self.layout["x_hat"], self.field(obs, "attacker_known")[:, 0] > 0.5
        rolled = self.rollback.rolled.copy()
        x_hat = self.rollback.correct(obs[:, sl], known, self.field(obs, "attacker"), self.field(obs, "r_effect")[:, 0])
        if self.rollback.active.any():  # fly on the rolled-back estimate (a copy: obs is the caller's)
            obs = obs.copy()
            obs[:, sl] = x_hat
        self._latched |= self.rollback.rolled & ~rolled  # just rolled back: latch the ESC
        acts = super().act_array(obs)
        self.rollback.record(obs[:, sl], self._u)
        return acts

    def attacked(self, obs: np.ndarray, g: np.ndarray) -> np.ndarray:
        """Eq. (5)'s indicator; with zones near one another, a target inside the circle that holds
        them counts as attacked too (the UAV walks round that circle, so its target must move on
        through it); with the held escape, a target inside the circle the UAV walks round (that
        circle or the one zone, widened by ``avoid_margin``)."""
        attacked = super().attacked(obs, g)
        if self._round is None and not self.hold:
            return attacked
        if self._round is None:
            centre, radius = self.field(obs, "attacker"), self.field(obs, "r_effect")[:, 0]
        else:
            centre, radius = self._round
        if self.hold:  # the circle the UAV walks round: a target inside it cannot be reached
            radius = radius + self.avoid_margin
        known = self.zones(obs)[0]
        return attacked | (known.any(axis=1) & spoofer.in_zone(g[:, 0], g[:, 1], centre[:, 0], centre[:, 1], radius))

    def control(self, obs: np.ndarray, x_hat: np.ndarray) -> np.ndarray:
        c = self.config
        alarm = self.field(obs, "alarm")[:, 0] > 0.5
        known = self.field(obs, "attacker_known")[:, 0] > 0.5
        x_a = self.field(obs, "attacker")
        r_eff = self.field(obs, "r_effect")[:, 0]
        g, g_dot = self.field(obs, "target"), self.field(obs, "target_velocity")
        # a moving zone is walked round where it will be LOOKAHEAD_S ahead, widened by as far as it moves
        ahead = self._centre_velocity * LOOKAHEAD_S
        x_round, r_round = (x_a, r_eff) if self._round is None else self._round
        R_avoid = r_round + self.avoid_margin + np.linalg.norm(ahead, axis=1)
        turn = self._turn if self.hold else None
        ref, ref_vel = avoid_reference(x_hat[:, :2], g, g_dot, x_round + ahead, R_avoid, known, turn=turn)
        u = pd_law(ref, ref_vel, x_hat[:, :2], x_hat[:, 2:], self.k_p, self.k_d, c.u_max)
        if self.hold:  # never closes on a known zone faster than it could stop outside its margin
            zone_known, centres, radii = self.zones(obs)
            outside = np.linalg.norm(x_hat[:, None, :2] - centres, axis=2) >= radii
            u = keep_out(x_hat, u, centres, radii + self.weights.margin, zone_known & outside, c.dt, c.u_max)
        # ESC while the alarm is up and the UAV may still be inside; once its estimate is out by
        # the ESC margin the robust controller takes over (the alarm may persist on a drifted estimate)
        # per row: weights.margin unless overridden; an overridden one ends an escape (and the ESC's
        # potential and the dash act on it), and a narrower one starts it too (so it never restarts at once)
        margin = self.escape_margin
        margin_in = np.where(self._escaping, margin, np.minimum(margin, self.weights.margin))
        D_hat = np.linalg.norm(x_hat[:, :2] - x_a, axis=1)
        inside = D_hat < r_eff + margin_in
        if self._cluster is not None:  # inside any of the zones near one another
            inside = np.array([(np.linalg.norm(x_hat[i, :2] - cx, axis=1) < cr + margin_in[i]).any()
                               for i, (cx, cr) in enumerate(self._cluster)])  # fmt: skip
        self._latched &= inside  # released at the first exit
        holds = self.holds_rows()
        if holds.any():  # held until the estimate is out, whether or not the alarm clears
            self._latched |= holds & alarm & known & inside
        escape = (alarm | self._latched) & known & inside
        for i in np.flatnonzero(self._escaping & ~escape).tolist():
            if i in self._esc:
                self._esc[i].reset()  # back to the robust controller: next escape starts cold
        self._escaping = escape
        near = np.linalg.norm(x_hat[:, :2] - x_round, axis=1) < R_avoid + GUARD_MARGIN
        self.guard = alarm | escape | self.rollback.active | (known & near)
        if self.side.any() or self.walk_side.any():  # an overridden walk-round side
            u = self._walk_round(obs, x_hat, u, g, g_dot, x_round + ahead, R_avoid, known, escape)
        # the held dash keeps clear of each zone by the estimate's spread too: GPS is denied on the way out
        spread = np.zeros(len(obs))
        if holds.any():
            spread = np.where(holds, 2.0 * position_std(self.field(obs, "P")), 0.0)
        for i in np.flatnonzero(escape & self.active_rows).tolist():
            if self._cluster is not None and len(self._cluster[i][1]) > 1:  # zones near one another: out of them all
                cx, cr = self._cluster[i]
                u[i] = self._dash(x_hat[i], cx, cr + margin[i] + spread[i])
            elif self._latched[i] or self._centre_velocity[i].any():  # a moving zone: the fastest way out of where it goes
                u[i] = self._dash(x_hat[i], x_a[i], r_eff[i] + margin[i] + spread[i], self._centre_velocity[i])
            else:  # the ESC's potential acts on r_effect + margin: an overridden margin moves its radius
                extra = margin[i] - self.weights.margin
                u[i] = self._escape(i, obs[i], x_hat[i], x_a[i], r_eff[i] + extra if extra else r_eff[i])
                continue
            if self.dash_offset[i]:
                u[i] = rotate(u[i], self.dash_offset[i])
        self._u = u
        return u

    def _walk_round(self, obs, x_hat, u, g, g_dot, centre, R_avoid, known, escape) -> np.ndarray:
        """The robust controller's acceleration ``u`` with the rows whose walk round takes an
        overridden side (:meth:`override`) flown round that side. A side asked for is taken at the
        first step after the escape: it starts the walk round if the UAV's line to its target
        crosses the circle, and is dropped otherwise. The walk round keeps it, the long way round
        if need be, until the line clears, the UAV passes its target's bearing (from there the
        shortest way, ``bilevel``'s own, which does not circle round a target inside the circle) or
        it escapes again."""
        free = ~escape
        blocked = known & _segment_hits_circle(x_hat[:, :2], g, centre, R_avoid)
        asked = free & (self.side != 0)
        self.walk_side[asked & blocked] = self.side[asked & blocked]
        self.side[asked] = 0
        w = np.flatnonzero(self.walk_side != 0)
        if not len(w):
            return u
        rel_u, rel_g = x_hat[w, :2] - centre[w], g[w] - centre[w]
        dth = np.arctan2(rel_g[:, 1], rel_g[:, 0]) - np.arctan2(rel_u[:, 1], rel_u[:, 0])
        togo = (self.walk_side[w] * dth) % (2 * np.pi)  # the angle left to the target's bearing on that side
        passed = togo > self._togo[w] + np.pi  # (never at the walk round's first step, whose last is NaN)
        end = ~blocked[w] | passed | escape[w]
        self.walk_side[w[end]] = 0
        self._togo[w] = np.where(end, np.nan, togo)
        k = w[~end]
        if len(k):
            c = self.config
            ref, vel = avoid_reference(
                x_hat[k, :2], g[k], g_dot[k], centre[k], R_avoid[k], known[k], turn=self.walk_side[k].copy(), hysteresis=np.pi
            )
            u = u.copy()
            u[k] = pd_law(ref, vel, x_hat[k, :2], x_hat[k, 2:], self.k_p, self.k_d, c.u_max)
            if self.hold:  # as for every row: never closes on a known zone faster than it could stop
                zone_known, centres, radii = self.zones(obs[k])
                outside = np.linalg.norm(x_hat[k, None, :2] - centres, axis=2) >= radii
                u[k] = keep_out(x_hat[k], u[k], centres, radii + self.weights.margin, zone_known & outside, c.dt, c.u_max)
        return u

    def _track_zone(self, x_a: np.ndarray, known: np.ndarray) -> None:
        """Each zone slot's velocity from its centre on two successive steps (exact for a constant
        velocity; 0 for a static zone, and at the first step it is known); ``x_a (N, K, 2)``."""
        seen = known & ~np.isnan(self._centre[..., 0])
        self._slot_velocity = np.zeros_like(self._centre)
        self._slot_velocity[seen] = (x_a[seen] - self._centre[seen]) / self.config.dt
        self._centre[:] = np.where(known[..., None], x_a, np.nan)

    def _dash(
        self, x_hat: np.ndarray, x_a: np.ndarray, R: Any, v_a: np.ndarray | None = None, n_dir: int = 72, max_steps: int = 600
    ) -> np.ndarray:
        """The fastest way out after a late detection: full acceleration ``u_max`` in the fixed
        direction whose flight behind the velocity governor first reaches ``D > R``, re-chosen every
        step. Deep inside and heading for the centre, the ESC's coasting start leads it straight
        through the centre (2 steps late in a late-detection mission); turning off sideways is out
        10 steps sooner. One zone ``x_a (2,)``, ``R`` (moving at ``v_a``), or several static zones
        ``x_a (M, 2)``, ``R (M,)``: out of every one."""
        c = self.config
        x_a, R = np.atleast_2d(x_a), np.atleast_1d(R)
        th = np.linspace(0.0, 2 * np.pi, n_dir, endpoint=False)
        u_dir = c.u_max * np.stack([np.cos(th), np.sin(th)], 1)
        x = np.tile(x_hat, (n_dir, 1))
        step_a = v_a * c.dt if v_a is not None and v_a.any() else None  # the zone moves on while the UAV dashes
        for _ in range(max_steps):
            u = model.velocity_governor_rows(x[:, 2:], u_dir, c.dt, c.v_max, c.u_max)
            x = x @ self.A.T + u @ self.B.T
            if step_a is not None:
                x_a = x_a + step_a
            out = (np.linalg.norm(x[:, None, :2] - x_a[None], axis=2) > R).all(axis=1)
            if out.any():
                return u_dir[np.argmax(out)]
        away = x_hat[:2] - x_a.mean(axis=0)
        return c.u_max * away / max(np.linalg.norm(away), 1e-6)

    def _escape(self, i: int, obs: np.ndarray, x_hat: np.ndarray, x_a: np.ndarray, r_eff: float) -> np.ndarray:
        c = self.config
        k_esc = int(round(self.field(obs, "escape_time")[0] / c.dt))
        steps_left = int(round((self.field(obs, "escape_time")[0] - self.field(obs, "time_since_detection")[0]) / c.dt))
        N = k_esc + self.horizon_extra
        esc = self._controller(i, N)
        # the goal: the virtual target moving on at rho (z_hat) until it reaches the end of its path
        # (s = 1) and waiting there; computed up to then, the wait repeated
        s0 = self.field(obs, "s")[0]
        rho = self.rho_rows[i]
        n_move = min(N, int(np.ceil((1.0 - s0) / rho)) + 1)
        s = np.minimum(s0 + rho * np.arange(n_move + 1), 1.0)
        moving = (s < 1.0).astype(float)[:, None]
        goal = np.hstack(
            [bezier.point(self.ctrl_points[i], s), bezier.derivative(self.ctrl_points[i], s) * moving * rho / c.dt]
        ).T
        goal = np.pad(goal, ((0, 0), (0, N - n_move)), mode="edge")
        j = np.arange(N + 1)
        mask = (j >= steps_left).astype(float)  # deadline k_a + k_esc fixed in absolute time
        res = esc.solve(x_hat, goal, mask, x_a, r_eff)
        self.row_solves[i] += 1
        self.row_fallbacks[i] += res.fallback
        self.solve_times.append(res.solve_time)
        self.solve_rows.append(i)
        if res.success:
            return res.u
        self.row_failures[i] += 1
        away = x_hat[:2] - x_a
        n = np.linalg.norm(away)
        direction = away / n if n > 1e-6 else x_hat[2:] / max(np.linalg.norm(x_hat[2:]), 1e-6)
        return c.u_max * direction  # safe action: straight out of the zone
