"""GPS re-acquisition by the paper's monitor (``reacquire_window``, docs/decisions.md#gps-re-acquisition):
an alarm that stays up while the GPS readings agree with the GPS-only estimate, outside every known
zone, hands GPS back; off (the default), every flight is as before."""

import numpy as np
import pytest

from uavspoof_env import make_scenario, uav_spoof_v0
from uavspoof_env.sim import kernel
from uavspoof_env.sim.world import World

FAR = {"attacker": (1e6, 1e6), "bias": (0.0, 0.0)}  # no spoofer in reach: every reading is honest


def _drifted_world(window: int, offset: float = 40.0, seed: int = 3) -> World:
    """A `paper` world whose estimate starts ``offset`` m off the truth (Est. 1's does not): the
    paper's alarm rises at the first step and GPS, honest, agrees with Est. 1 from there on."""
    w = World(make_scenario("paper", reacquire_window=window, **FAR), n_worlds=1)
    w.seed(seed)
    w.reset()
    w.fields[..., kernel.POS_HAT] += offset
    return w


def _fly(w: World, steps: int):
    """``steps`` steps of zero actions: per step the alarm, GPS trust, the CUSUM, the run
    counter (if any) and the largest position error of the estimate."""
    a = np.zeros(w._action_shape)
    rows = []
    for _ in range(steps):
        w.step(a)
        err = np.hypot(*(w.fields[0, :, kernel.POS : kernel.POS + 2] - w.fields[0, :, kernel.POS_HAT : kernel.POS_HAT + 2]).T)
        run = w.counters[0, :, kernel.REACQUIRE_RUN].copy() if w.counters.shape[2] > kernel.REACQUIRE_RUN else None
        rows.append((w.flags[0, :, kernel.ALARM].copy(), w.flags[0, :, kernel.GPS_TRUSTED].copy(),
                     w.fields[0, :, kernel.CUSUM].copy(), run, err))  # fmt: skip
    return rows


def test_off_the_drift_is_never_corrected():
    rows = _fly(_drifted_world(0), 100)
    assert all(r[0].all() for r in rows[1:]), "the alarm should stay up: the estimate is 40 m off"
    assert not any(r[1].any() for r in rows[1:])
    assert rows[-1][4].min() > 30.0
    assert rows[-1][3] is None  # no run counter without re-acquisition


@pytest.mark.parametrize("window", [5, 20])
def test_the_drift_is_corrected_once_the_window_of_consistent_readings_is_full(window):
    """The run counts the alarmed steps whose reading agrees with Est. 1 (here all but a rare 1 %),
    and at ``window`` the estimate restarts from Est. 1's, the alarm is down and the CUSUM restarts;
    the estimate then stays within a few metres of the truth."""
    rows = _fly(_drifted_world(window), 3 * window + 20)
    alarm, trusted, S, run, err = (np.array([r[q] for r in rows]) for q in range(5))
    for i in range(alarm.shape[1]):
        back = int(np.argmax(trusted[:, i]))
        assert trusted[back, i] and not alarm[back, i] and S[back, i] == 0.0
        assert window - 1 <= back <= 3 * window  # after a full window (the first step is step index 0)
        assert run[back, i] == 0 and run[back - 1, i] == window - 1
        assert alarm[1:back, i].all()
        # counted one by one, reset only by an inconsistent reading
        steps = np.diff(run[1:back, i])
        assert set(steps.tolist()) <= {1} or (run[1:back, i] == 0).any()
        assert err[back:, i].max() < 5.0  # (the paper's false alarms may still take GPS away for a step or two)


def test_no_reacquisition_inside_a_known_zone():
    """With the zone known and GPS gated by the alarm (``deny_gps_in_known_zone`` off), a UAV in the
    zone under a constant bias has consistent readings (the bias is steady) but is not handed GPS
    back: its run counter stays at 0 while the reading or the estimate is in the known zone."""
    env = uav_spoof_v0.parallel_env(scenario="paper", deny_gps_in_known_zone=False, reacquire_window=5, r_effect=30.0)
    from uavspoof_env import baselines

    policy = baselines.make_policy("pd_only", env)
    obs, _ = env.reset(seed=1)
    policy.reset(1)
    w = env.world
    seen = 0
    while env.agents:
        obs, _, _, _, _ = env.step(policy.act(obs))
        inside = w.in_zone[0] & w.zone_known[0].any(axis=-1)
        if inside.any():
            seen += int(inside.sum())
            assert (w.counters[0, inside, kernel.REACQUIRE_RUN] == 0).all()
    assert seen > 20


def test_bilevel_on_the_paper_monitor_completes_against_the_stealthy_attacker_with_it():
    """The stealthy attacker drags the estimate off undetected; at the exit the alarm rises and,
    without re-acquisition, stays up for the rest of the flight (no UAV arrives). With it, GPS comes
    back a few seconds after the exit and the mission completes."""
    from uavspoof_env import baselines
    from uavspoof_env.harness.batch_rollout import fly_batch
    from uavspoof_env.sim.batch import scenario_config

    stealthy = {"bias": (30.0 / np.sqrt(2), 30.0 / np.sqrt(2)), "bias_law": "stealthy", "stealth_margin": 0.1}
    end = {}
    for window in (0, 20):
        cfg = scenario_config("paper", {**stealthy, "reacquire_window": window})
        (rec,) = fly_batch([cfg], [0], lambda env: baselines.make_policy("bilevel", env),
                           lambda w, e: {"error_m": float(np.hypot(*(w.r[e] - w.r_hat[e]).T).max())})  # fmt: skip
        end[window] = (rec["terminated"], rec["error_m"])
    assert not end[0][0] and end[0][1] > 100.0
    assert end[20][0] and end[20][1] < 5.0


def test_off_by_default_and_refused_with_the_team_gate():
    assert make_scenario("paper").reacquire_window == 0
    for bad, message in ((-1, "reacquire_window"), (2.5, "reacquire_window"), (True, "reacquire_window")):
        with pytest.raises((TypeError, ValueError), match=message):
            make_scenario("paper", reacquire_window=bad)
    with pytest.raises(ValueError, match="reacquire_window: 5 needs gps_monitor='paper'"):
        make_scenario("paper", ranging=True, team_monitor=True, gps_monitor="team", reacquire_window=5)


def test_zero_window_flies_as_the_default():
    """``reacquire_window=0`` is the paper's flight to the bit (the kernel's branch is off)."""
    a, b = World(make_scenario("paper"), n_worlds=2), World(make_scenario("paper", reacquire_window=0), n_worlds=2)
    for w in (a, b):
        w.seed([4, 5])
        w.reset()
    rng = np.random.default_rng(0)
    for _ in range(150):
        act = rng.uniform(-1, 1, a._action_shape)
        a.step(act)
        b.step(act)
    assert np.array_equal(a.fields, b.fields) and np.array_equal(a.counters, b.counters)
