"""Settings and scenario files: every bad setting raises ``ValueError`` or ``TypeError`` naming
the field (and, for a scalar, the value); valid numpy scalars are accepted; the bounds keep every
observation finite; a vector world refuses sampled missions it would not fly as given; TOML
``base`` chains. Then a seeded fuzz over settings, the random generator and TOML
files (``benchmarks/fuzz_settings.py`` runs the same harness at scale)."""

from __future__ import annotations

import datetime
import math
import os
import tempfile
from decimal import Decimal
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from uavspoof_env import ScenarioConfig, baselines, make_scenario, random_scenario, uav_spoof_v0
from uavspoof_env.config import (
    BOUNDS,
    LENGTH_MAX,
    MAX_BATCH_UAVS,
    MAX_STEPS,
    PRESETS,
    REWARD_WEIGHT_MAX,
    VARIANCE_MAX,
    VARIANCE_MIN,
    check_n_worlds,
)
from uavspoof_env.core.escape import axis_denied_covariance
from uavspoof_env.sim import kernel
from uavspoof_env.views.sb3_vector import UAVSpoofVecEnv

FLOAT32_MAX = float(np.finfo(np.float32).max)


def _refused(exc, field, value=None, **kw):
    """The settings ``kw`` raise ``exc`` whose message names ``field`` (and ``repr(value)``)."""
    with pytest.raises(exc) as info:
        make_scenario("paper", **kw)
    assert field in str(info.value), str(info.value)
    if value is not None:
        assert repr(value)[:40] in str(info.value), str(info.value)


def _fly(cfg: ScenarioConfig, steps: int = 3, seed: int = 0) -> None:
    """A parallel env of ``cfg`` steps with finite observations and rewards, and the ``pd_detect``
    baseline's actions are finite (alternate steps random actions)."""
    env = uav_spoof_v0.parallel_env(scenario=cfg)
    obs, _ = env.reset(seed=seed)
    policy = baselines.make_policy("pd_detect", env)
    rng = np.random.default_rng(seed)
    for k in range(steps):
        if k % 2:
            actions = {a: rng.uniform(-1, 1, env.action_space(a).shape) for a in env.agents}
        else:
            actions = policy.act(obs)
            assert all(np.isfinite(a).all() for a in actions.values()), actions
        obs, rew, *_ = env.step(actions)
        assert all(np.isfinite(o).all() for o in obs.values()) and np.isfinite(list(rew.values())).all()
        if not env.agents:
            break
    env.close()


# --- the examples ---------------------------------------------------------------------------
@pytest.mark.parametrize(
    "field,value,exc",
    [
        ("z_max", "x", TypeError),
        ("alpha", "0.1", TypeError),
        ("delta", None, TypeError),
        ("attacker", "xy", TypeError),
        ("dt", True, TypeError),  # a bool is not a number here
        ("max_steps", np.True_, TypeError),
        ("deny_gps_in_known_zone", 1, TypeError),
        ("escape_test", 2, TypeError),
        ("name", 5, TypeError),
        ("max_steps", 2**63, ValueError),  # was an OverflowError
        ("max_steps", 10.0, ValueError),
        ("max_steps", 10**400, ValueError),
        ("dt", 10**400, ValueError),
        ("dt", math.nan, ValueError),
        ("r_effect", 1e300, ValueError),  # overflowed to inf in the observations
        ("u_max", 1e300, ValueError),
        ("u_max", 1e-200, ValueError),  # the effort term divides by u_max^2
        ("k_e", 1e300, ValueError),
        ("rho", 5e-324, ValueError),  # the progress reward divides by rho
        ("z_max", 2.0, ValueError),
        ("z_max", 5e-324, ValueError),  # policies divide z by it
        ("k_e", np.timedelta64(1, "s"), TypeError),  # an integer to numpy (found by the fuzz)
    ],
)
def test_bad_scalar_names_field_and_value(field, value, exc):
    _refused(exc, field, value, **{field: value})


@pytest.mark.parametrize(
    "field,value,exc",
    [
        ("attacker", (1e300, 1e300), ValueError),
        ("bias", (1e20, 1e20), ValueError),
        ("Sigma_G", (1e300, 1e300), ValueError),
        ("Sigma_G", (1e-300, 1.0), ValueError),
        ("Sigma_w", ("1", "1", "1", "1"), TypeError),  # was read as numbers
        ("graph", [["0", "1", "1"], ["1", "0", "1"], ["1", "1", "0"]], TypeError),  # was read as numbers
        ("graph", None, TypeError),
        ("control_points", [[[0, 0], [1, 1], [2, 2], [3, "x"]]] * 3, TypeError),
        ("control_points", [[[0, 0], [1, 1], [2, 2], [3, 1e8]]] * 3, ValueError),
        ("zeta", [1j, 1], TypeError),
        ("bias", [1, [2, 3]], ValueError),  # ragged
        ("reward", [1, 2], TypeError),
        ("reward", {"track": -1.0}, ValueError),
        ("reward", {"track": "1"}, TypeError),
        ("reward", {"arrival": 1e300}, ValueError),
    ],
)
def test_bad_array_or_table_names_field(field, value, exc):
    _refused(exc, field, **{field: value})


def test_unknown_reward_weight_is_named():
    with pytest.raises(TypeError, match="'foo'"):
        make_scenario("paper", reward={"foo": 1})


def test_numpy_scalars_are_accepted_and_stored_as_python_numbers():
    cfg = make_scenario(
        "paper",
        dt=np.float32(0.1),
        max_steps=np.int64(100),
        deny_gps_in_known_zone=np.bool_(True),
        r_effect=np.int32(40),
        attacker=np.array([150, 210], dtype=np.int16),
        reward={"track": np.float16(0.5)},
        graph=np.ones((3, 3), dtype=bool) & ~np.eye(3, dtype=bool),
    )
    assert type(cfg.dt) is float and cfg.dt == pytest.approx(0.1)
    assert type(cfg.max_steps) is int and cfg.max_steps == 100
    assert type(cfg.deny_gps_in_known_zone) is bool and type(cfg.r_effect) is float
    assert cfg.attacker == (150.0, 210.0) and cfg.reward.track == 0.5 and cfg.graph == ((0, 1, 1), (1, 0, 1), (1, 1, 0))
    assert cfg.replace() == cfg and hash(cfg)  # normalised values validate again unchanged


def test_bounds_are_inclusive_where_documented():
    for name, (low, high, ends, _) in BOUNDS.items():
        if ends[1] == "]":
            assert getattr(make_scenario("paper", **{name: high}), name) == high
        if ends[0] == "[":
            assert getattr(make_scenario("paper", **{name: low}), name) == low
        with pytest.raises(ValueError, match=f"^{name}: must be a number in"):
            make_scenario("paper", **{name: high * 1.001 if high else 1.0})
    make_scenario("paper", max_steps=MAX_STEPS, Sigma_w=(0, 0, 0, 0), Sigma_G=(VARIANCE_MIN,) * 2, P0=(VARIANCE_MAX,) * 4)
    with pytest.raises(ValueError, match="max_steps"):
        make_scenario("paper", max_steps=MAX_STEPS + 1)


def test_the_bounds_keep_observations_finite_over_max_steps():
    """The argument in config's bounds comment, evaluated at the bounds: after MAX_STEPS GPS-denied
    steps the covariance, and the CUSUM under the largest bias over the smallest GPS variance, stay
    below float32's largest value (with margin), as do the positions."""
    dt, q = BOUNDS["dt"][1], VARIANCE_MAX
    a, b, c = axis_denied_covariance(q, 0.0, q, float(MAX_STEPS), dt, q, 2 * q)  # q_c <= q_v + sigma_I
    assert max(a, b, c) < FLOAT32_MAX / 1e3
    d = 2 * math.hypot(LENGTH_MAX, LENGTH_MAX)  # |d_hat| <= |bias| + an estimate error the bias made
    assert MAX_STEPS * d * d / VARIANCE_MIN < FLOAT32_MAX / 1e3  # S_k <= k * max statistic
    v = BOUNDS["v_max"][1] + math.sqrt(q * MAX_STEPS)  # speed: v_max plus a random walk of the noise
    assert MAX_STEPS * dt * v < FLOAT32_MAX / 1e3


@pytest.mark.parametrize(
    "overrides",
    [
        dict(
            control_points=[[(LENGTH_MAX, LENGTH_MAX), (-LENGTH_MAX, 0), (0, -LENGTH_MAX), (-LENGTH_MAX, -LENGTH_MAX)]] * 3,
            attacker=(-LENGTH_MAX, -LENGTH_MAX),
            r_effect=LENGTH_MAX,
            bias=(LENGTH_MAX, -LENGTH_MAX),
        ),
        dict(
            dt=10.0,
            Sigma_w=(VARIANCE_MAX,) * 4,
            Sigma_G=(VARIANCE_MIN,) * 2,
            Sigma_I=(VARIANCE_MAX,) * 2,
            r_effect=LENGTH_MAX,
            bias=(LENGTH_MAX, LENGTH_MAX),
            delta=1 - 1e-16,
            alpha=1e-300,
        ),
        dict(
            dt=1e-4,
            u_max=1e-6,
            rho=1e-7,
            k_e=1.0,
            k_s=1.0,
            z_max=1.0,
            Sigma_w=(0, 0, 0, 0),
            Sigma_I=(VARIANCE_MIN,) * 2,
            r_effect=LENGTH_MAX,
            bias=(LENGTH_MAX, LENGTH_MAX),
            zeta=(1e-300, 1e-300),
        ),
        dict(
            v_max=1e3, u_max=1e3, rho=1.0, coordination="env", reward={k: REWARD_WEIGHT_MAX for k in ("track", "coord", "effort")}
        ),
        dict(escape_test="full", zeta=(LENGTH_MAX,) * 4, r_effect=LENGTH_MAX, Sigma_w=(0, 0, 0, 0), alpha=1 - 1e-16),
    ],
    ids=["far", "noisy", "tiny", "fast", "full"],
)
def test_extreme_valid_settings_fly_finite(overrides):
    _fly(make_scenario("paper", **overrides), steps=60)


def test_presets_and_random_missions_validate():
    for name in PRESETS:
        cfg = make_scenario(name)
        assert cfg.replace() == cfg
    for n, seeds in ((2, 40), (3, 100), (5, 60), (6, 30), (7, 20), (16, 10), (100, 4), (1000, 1)):
        for seed in range(seeds):
            for graph in ("complete", "ring", "line") if n < 300 else ("ring",):
                cfg = random_scenario(seed * 7919, n, graph=graph, ramp_probability=1.0 if seed % 2 else 0.0)
                assert cfg.replace() == cfg
    # configurations the README's benchmarks fly
    make_scenario("paper", escape_test="full", zeta=(10.0, 10.0, 1.0, 1.0))
    make_scenario("paper", zeta=(1e4, 1e4), Sigma_w=0.0 * np.ones(4), r_effect=1e6, bias=(1e4, 1e4), alpha=1e-300)


@pytest.mark.parametrize(
    "kw,field",
    [
        (dict(scenario_seed=-1), "scenario_seed"),  # numpy's "expected non-negative integer" named nothing
        (dict(scenario_seed=2**64), "scenario_seed"),
        (dict(scenario_seed=1.5), "scenario_seed"),
        (dict(scenario_seed="1"), "scenario_seed"),
        (dict(ramp_probability=math.nan), "ramp_probability"),  # was accepted
        (dict(ramp_probability=-1), "ramp_probability"),
        (dict(ramp_probability=2), "ramp_probability"),
        (dict(num_agents=True), "num_agents"),
        (dict(num_agents="3"), "num_agents"),
        (dict(graph=[["0", "1"], ["1", "0"]], num_agents=2), "graph"),
        (dict(v_max="5"), "v_max"),
        (dict(dt=1e300), "dt"),
    ],
)
def test_random_generator_arguments_name_the_field(kw, field):
    with pytest.raises((ValueError, TypeError), match=field):
        make_scenario("random", **kw)


def test_random_generator_takes_numpy_integers():
    assert random_scenario(np.int64(5), np.int32(4)) == random_scenario(5, 4)


def test_scenario_of_the_wrong_type():
    with pytest.raises(TypeError, match="scenario"):
        make_scenario(["paper"])
    with pytest.raises(ValueError, match="num_agents"):
        make_scenario("paper", num_agents=3.5)


def test_n_worlds_bound():
    """For the vector envs' ``n_worlds`` (``BatchedWorlds`` calls it)."""
    assert check_n_worlds(np.int64(4), 3) == 4
    with pytest.raises(TypeError, match="n_worlds"):
        check_n_worlds(True, 3)
    with pytest.raises(ValueError, match=f"n_worlds.*{MAX_BATCH_UAVS:,} UAVs"):
        check_n_worlds(10**12, 3)


# --- sampled missions in the vector world ------------------------------------------------------------
def test_sampler_must_return_a_config():
    venv = UAVSpoofVecEnv(n_worlds=2, scenario_sampler=lambda rng: None)
    with pytest.raises(TypeError, match="scenario_sampler.*ScenarioConfig.*NoneType"):
        venv.reset()


@pytest.mark.parametrize(
    "overrides,named",
    [
        (dict(dt=0.2), ["dt: 0.2 (0.1)"]),
        (dict(v_max=4.0, u_max=3.0), ["v_max: 4.0 (5.0)", "u_max: 3.0 (2.0)"]),
        (dict(Sigma_G=(2.0, 2.0)), ["Sigma_G"]),
        (dict(coordination="env"), ["coordination: 'env' ('policy')"]),
        (dict(graph=[[0, 1, 0], [1, 0, 1], [0, 1, 0]]), ["graph"]),
        (dict(reward={"track": 1.0}), ["reward"]),
    ],
)
def test_sampled_mission_with_other_compiled_settings_is_refused(overrides, named):
    """These were silently flown with the world's own settings."""
    mission = make_scenario("paper", **overrides)
    venv = UAVSpoofVecEnv(n_worlds=2, scenario_sampler=lambda rng: mission)
    with pytest.raises(ValueError) as info:
        venv.reset()
    assert all(n in str(info.value) for n in named), str(info.value)


def test_sampled_mission_fields_are_loaded_per_world():
    missions = [
        make_scenario(
            "paper",
            r_effect=15.0 + 10 * i,
            known_zone_margin=2.0 * i,
            rho=1e-3 * (i + 1),
            max_steps=50 + i,
            attacker=(100.0 * i, 50.0),
            bias=(1.0, -float(i)),
            bias_ramp_time=float(i),
            name=f"m{i}",
            z_max=None if i == 0 else 0.01 * i,
        )
        for i in range(3)
    ]
    draws = iter(missions)
    venv = UAVSpoofVecEnv(n_worlds=3, scenario_sampler=lambda rng: next(draws))
    venv.reset()
    w = venv.batch.world
    for i, m in enumerate(missions):
        assert w.r_effect[i] == m.r_effect and w.rho[i] == m.rho and w.max_steps[i] == m.max_steps
        assert w.attacker[i].tolist() == list(m.attacker) and w.bias[i].tolist() == list(m.bias)
        assert w.zones[i, 0, kernel.Z_R_DENY] == m.r_effect + m.known_zone_margin  # the monitor's known-zone radius
        # a mission's own z_max; None: the world's z_top (3 rho of the world's config)
        assert w.mission[i, kernel.Z_TOP] == (venv.config.z_top if m.z_max is None else m.z_max)
    assert venv.missions == missions


def test_sampled_random_missions_of_any_size_fly():
    """Lattice missions differ in ``k_e``, unused by the kernel when the policy gives ``z``."""
    for n in (3, 16):
        venv = UAVSpoofVecEnv(
            n_worlds=2,
            scenario="random",
            num_agents=n,
            graph="ring",
            seed=0,
            scenario_sampler=lambda rng, n=n: random_scenario(int(rng.integers(10**6)), n, graph="ring"),
        )
        obs = venv.reset()
        venv.step_async(np.zeros((2 * n, 3)))
        obs, *_ = venv.step_wait()
        assert np.isfinite(obs).all() and len({m.name for m in venv.missions}) == 2


def test_sampled_k_e_is_refused_where_the_env_applies_it():
    world = make_scenario("random", num_agents=16, coordination="env")
    other = random_scenario(1, 16, coordination="env")
    assert other.k_e != world.k_e
    venv = UAVSpoofVecEnv(n_worlds=1, scenario=world, scenario_sampler=lambda rng: other)
    with pytest.raises(ValueError, match=r"k_e: [0-9.e-]+ \([0-9.e-]+\)"):
        venv.reset()


# --- TOML files --------------------------------------------------------------------------------------
def _write(path: Path, text: str, bom: bool = False) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes((b"\xef\xbb\xbf" if bom else b"") + text.encode())
    return path


def test_toml_base_that_loops_is_refused(tmp_path):
    with pytest.raises(ValueError, match=r"base: .*loops: .*self\.toml -> .*self\.toml"):
        make_scenario(str(_write(tmp_path / "self.toml", 'base = "self.toml"\n')))
    _write(tmp_path / "a.toml", 'base = "b.toml"\n')
    _write(tmp_path / "b.toml", 'base = "sub/c.toml"\n')
    _write(tmp_path / "sub" / "c.toml", 'base = "../a.toml"\n')
    with pytest.raises(ValueError, match=r"loops: .*a\.toml -> .*b\.toml -> .*c\.toml -> .*a\.toml"):
        make_scenario(tmp_path / "a.toml")


@pytest.mark.parametrize("text", ['base = ["paper"]\n', "[base]\nname = 1\n", "base = 3\n"])
def test_toml_base_of_the_wrong_type(tmp_path, text):
    with pytest.raises(TypeError, match="base"):
        make_scenario(str(_write(tmp_path / "s.toml", text)))


def test_toml_relative_base_is_read_from_the_files_directory(tmp_path, monkeypatch):
    _write(tmp_path / "missions" / "base.toml", 'base = "paper_literal"\nr_effect = 44.0\n')
    child = _write(tmp_path / "missions" / "child.toml", 'base = "base.toml"\nbias_ramp_time = 3.0\n')
    monkeypatch.chdir(tmp_path)  # not the files' directory
    cfg = make_scenario("missions/child.toml")
    assert (cfg.name, cfg.r_effect, cfg.bias_ramp_time) == ("paper_literal", 44.0, 3.0)
    _write(tmp_path / "base.toml", "r_effect = 1.0\n")  # a decoy in the working directory
    assert make_scenario(str(child)).r_effect == 44.0


def test_toml_with_a_byte_order_mark(tmp_path):
    assert make_scenario(str(_write(tmp_path / "s.toml", "r_effect = 41.0\n", bom=True))).r_effect == 41.0


@pytest.mark.parametrize(
    "text,exc,pattern",
    [
        ('dt = "x"\n', TypeError, r"s\.toml: dt: expected a real number, got 'x'"),
        ("dt = nan\n", ValueError, r"s\.toml: dt: must be"),
        ("dt = 1979-05-27\n", TypeError, r"s\.toml: dt"),
        ("[reward]\nfoo = 1\n", TypeError, r"s\.toml: reward .*'foo'"),
        ("r_efect = 1.0\n", TypeError, r"s\.toml: .*'r_efect'"),
        ('base = "gone.toml"\n', ValueError, r"s\.toml: base: no file .*gone\.toml"),
        ('base = "nope"\n', ValueError, r"s\.toml: scenario: unknown scenario 'nope'"),
        ("dt = \n", ValueError, r"s\.toml: invalid TOML"),
    ],
)
def test_toml_errors_name_file_and_field(tmp_path, text, exc, pattern):
    with pytest.raises(exc, match=pattern):
        make_scenario(str(_write(tmp_path / "s.toml", text)))


def test_toml_error_in_a_base_names_that_file(tmp_path):
    _write(tmp_path / "bad.toml", "max_steps = 1.5\n")
    with pytest.raises(ValueError, match=r"bad\.toml: max_steps: must be an int"):
        make_scenario(str(_write(tmp_path / "s.toml", 'base = "bad.toml"\n')))


def test_toml_not_utf8(tmp_path):
    (tmp_path / "s.toml").write_bytes(b'name = "\xe9"\n')
    with pytest.raises(ValueError, match=r"s\.toml: not UTF-8"):
        make_scenario(str(tmp_path / "s.toml"))


# --- the fuzz harness --------------------------------------------------------------------------------
# A case is (settings, bad): the settings on top of a scenario, and the fields an error may name
# (empty: the settings are valid and must fly). Values are drawn good or bad by construction.
GARBAGE = [
    "0.1",
    "",
    "x",
    None,
    True,
    False,
    np.True_,
    1j,
    np.complex128(1 + 0j),
    [0.1],
    {"a": 1},
    b"1",
    datetime.date(2020, 1, 1),
    np.datetime64("2020-01-01"),
    np.timedelta64(1, "s"),
    Decimal("0.1"),
]
NOT_FINITE = [math.nan, math.inf, -math.inf, np.float32("nan"), 10**400, -(10**400)]


def _inside(v, low, high, ends) -> bool:
    return (v > low if ends[0] == "(" else v >= low) and (v < high if ends[1] == ")" else v <= high)


def _good_number(low, high, ends):
    mid = math.sqrt(low * high) if low > 0 else high / 2
    inner = st.floats(low, high, exclude_min=ends[0] == "(", exclude_max=ends[1] == ")")
    return st.one_of(
        inner,
        inner.map(np.float64),
        st.sampled_from([np.float32(mid), np.float64(mid)]),
        st.sampled_from([x for x in (low, high) if _inside(x, low, high, ends)] or [mid]),
    )


def _bad_number(low, high, ends):
    below = st.floats(max_value=low, exclude_max=ends[0] == "[")  # -inf included
    above = st.floats(min_value=high, exclude_min=ends[1] == "]")
    return st.one_of(below, above, st.sampled_from(GARBAGE + NOT_FINITE))


def _scalar(name):
    spec = BOUNDS[name][:3]
    return _either(_good_number(*spec), _bad_number(*spec), name)


def _either(good, bad, name):
    """``({name: value}, bad fields)`` with ``value`` from ``good`` or ``bad``."""
    good = good.map(lambda v: ({name: v}, set()))
    return st.one_of(good, good, bad.map(lambda v: ({name: v}, {name})))  # good twice as often: valid cases fly


def _arrays(shape, low, high):
    """Arrays of ``shape`` in ``[low, high]`` as lists, tuples or numpy arrays of several dtypes."""
    n = int(np.prod(shape))
    values = st.lists(st.floats(low, high), min_size=n, max_size=n).map(lambda x: np.reshape(x, shape))
    lo32, hi32 = low + abs(low) * 1e-6, high - abs(high) * 1e-6  # float32 rounding stays inside
    kinds = [
        lambda a: a.tolist(),
        lambda a: tuple(a.tolist()) if a.ndim else a.item(),
        lambda a: a,
        lambda a: a.clip(lo32, hi32).astype(np.float32),
    ]
    return st.tuples(values, st.sampled_from(kinds)).map(lambda t: t[1](t[0]))


def _bad_array(shape, low, high):
    good = _arrays(shape, low, high)
    wrong_shape = st.sampled_from([(), (1,), shape[:-1] + (shape[-1] + 1,), shape + (1,)]).flatmap(
        lambda s: _arrays(s, low, high)
    )
    one_bad_entry = st.tuples(good, st.sampled_from([math.nan, math.inf, high * 2 + 1, low - 1, 1e300])).map(
        lambda t: np.concatenate([np.ravel(t[0])[:-1], [t[1]]]).reshape(shape)
    )
    typed = st.sampled_from(["xy", None, 5.0, np.full(shape, "1"), np.ones(shape, dtype=bool), np.ones(shape) * 1j, [1, [2, 3]]])
    return st.one_of(wrong_shape, one_bad_entry, typed)


def _covariance(name, n, low):
    good = st.tuples(_arrays((n,), low, VARIANCE_MAX), st.booleans()).map(lambda t: np.diag(t[0]) if t[1] else t[0])
    off_diagonal = st.just(np.full((n, n), 0.5) + np.eye(n))
    return _either(good, st.one_of(_bad_array((n,), low, VARIANCE_MAX), off_diagonal), name)


GRAPHS_OF_3 = [
    "complete",
    "ring",
    "line",
    [[0, 1, 1], [1, 0, 0], [1, 0, 0]],
    np.array([[0, 1, 0], [1, 0, 1], [0, 1, 0]], dtype=bool),
    ((0.0, 0.0, 1.0), (0.0, 0.0, 1.0), (1.0, 1.0, 0.0)),
]
BAD_GRAPHS = [
    "star",
    "",
    "Complete",
    None,
    5,
    [[0, 1], [1, 0]],
    [[0, 1, 0], [1, 0, 0], [0, 0, 0]],
    [[0, 1, 1], [0, 0, 1], [1, 1, 0]],
    [[1, 1, 1], [1, 0, 1], [1, 1, 0]],
    [[0, 2, 1], [2, 0, 1], [1, 1, 0]],
    [["0", "1", "1"], ["1", "0", "1"], ["1", "1", "0"]],
    [[0, 1, 1], [1, 0], [1, 1, 0]],
]
REWARD_KEYS = ("track", "coord", "progress", "effort", "arrival")


def _reward():
    weights = st.dictionaries(st.sampled_from(REWARD_KEYS), _good_number(0.0, REWARD_WEIGHT_MAX, "[]"), max_size=5)
    bad_weight = st.tuples(st.sampled_from(REWARD_KEYS), _bad_number(0.0, REWARD_WEIGHT_MAX, "[]")).map(lambda t: {t[0]: t[1]})
    bad = st.one_of(bad_weight, st.sampled_from([{"foo": 1.0}, {"Track": 1.0}, [1.0], "track", 5]))
    return _either(weights, bad, "reward")


def _escape():
    full = st.tuples(st.just("full"), _arrays((4,), 1e-3, LENGTH_MAX))
    position = st.tuples(st.just("position"), _arrays((2,), 1e-3, LENGTH_MAX))
    good = st.one_of(full, position).map(lambda t: ({"escape_test": t[0], "zeta": t[1]}, set()))
    bad_test = st.sampled_from(["both", "", "Position", None, 2]).map(lambda v: ({"escape_test": v}, {"escape_test"}))
    bad_zeta = st.one_of(_bad_array((2,), 1e-3, LENGTH_MAX), st.just((0.0, 1.0)), st.just((-1.0, 1.0)), st.just((1.0,) * 4))
    return st.one_of(good, bad_test, bad_zeta.map(lambda v: ({"zeta": v}, {"zeta"})))


FIELDS = {
    **{name: _scalar(name) for name in BOUNDS if name != "z_max"},
    "z_max": _either(
        st.one_of(st.none(), _good_number(*BOUNDS["z_max"][:3])),
        _bad_number(*BOUNDS["z_max"][:3]).filter(lambda v: v is not None),
        "z_max",
    ),
    "max_steps": _either(
        st.integers(1, MAX_STEPS).flatmap(lambda n: st.sampled_from([n, np.int64(n), np.int32(min(n, 2**31 - 1))])),
        st.one_of(st.integers(max_value=0), st.integers(min_value=MAX_STEPS + 1), st.sampled_from([10.0, 3.5, 2**63, *GARBAGE])),
        "max_steps",
    ),
    "deny_gps_in_known_zone": _either(
        st.sampled_from([True, False, np.True_, np.False_]), st.sampled_from([0, 1, 1.0, "True", None]), "deny_gps_in_known_zone"
    ),
    "coordination": _either(
        st.sampled_from(["policy", "env"]), st.sampled_from(["both", "", "Policy", 5, None, ["env"]]), "coordination"
    ),
    "name": _either(st.text(max_size=20), st.sampled_from([5, None, b"x", ["a"]]), "name"),
    "attacker": _either(_arrays((2,), -LENGTH_MAX, LENGTH_MAX), _bad_array((2,), -LENGTH_MAX, LENGTH_MAX), "attacker"),
    "bias": _either(_arrays((2,), -LENGTH_MAX, LENGTH_MAX), _bad_array((2,), -LENGTH_MAX, LENGTH_MAX), "bias"),
    "control_points": _either(
        _arrays((3, 4, 2), -LENGTH_MAX, LENGTH_MAX), _bad_array((3, 4, 2), -LENGTH_MAX, LENGTH_MAX), "control_points"
    ),
    "Sigma_w": _covariance("Sigma_w", 4, 0.0),
    "Sigma_G": _covariance("Sigma_G", 2, VARIANCE_MIN),
    "Sigma_I": _covariance("Sigma_I", 2, VARIANCE_MIN),
    "P0": _covariance("P0", 4, VARIANCE_MIN),
    "graph": _either(st.sampled_from(GRAPHS_OF_3), st.sampled_from(BAD_GRAPHS), "graph"),
    "reward": _reward(),
    "escape_test": _escape(),
    "unknown": st.sampled_from(["r_efect", "frameskip", "Dt", "seed"]).map(lambda k: ({k: 1.0}, {k})),
}


def _draw_fields(draw, fields: dict, max_size: int) -> tuple[dict, set]:
    """1 to ``max_size`` of ``fields``, each drawn good or bad: the settings and the bad names."""
    settings_, bad = {}, set()
    for name in draw(st.lists(st.sampled_from(sorted(fields)), min_size=1, max_size=max_size, unique=True)):
        kw, b = draw(fields[name])
        settings_.update(kw)
        bad |= b
    return settings_, bad


@st.composite
def setting_cases(draw):
    """1 to 4 fields on top of ``paper`` (or ``paper_literal``), each good or bad."""
    settings_, bad = _draw_fields(draw, FIELDS, 4)
    return draw(st.sampled_from(sorted(PRESETS))), settings_, bad


def _num_agents():
    good = st.integers(2, 12).flatmap(lambda n: st.sampled_from([n, np.int64(n)]))
    return _either(good, st.sampled_from([0, 1, 1001, -3, 3.0, "3", True, None, 10**400]), "num_agents")


RANDOM_FIELDS = {
    "scenario_seed": _either(
        st.integers(0, 2**64 - 1), st.sampled_from([-1, 2**64, 1.5, "1", None, True, math.nan]), "scenario_seed"
    ),
    "num_agents": _num_agents(),
    "ramp_probability": _either(_good_number(0.0, 1.0, "[]"), _bad_number(0.0, 1.0, "[]"), "ramp_probability"),
    "graph": _either(st.sampled_from(["complete", "ring", "line"]), st.sampled_from(["star", None, 5, [["0"]]]), "graph"),
    # overrides the generator computes with: only bad values (a good one may make an unflyable mission, refused on purpose)
    "override": st.one_of(
        *[_bad_number(*BOUNDS[n][:3]).map(lambda v, n=n: ({n: v}, {n})) for n in ("v_max", "dt", "rho", "k_e", "k_s")]
    ),
    "r_effect": _scalar("r_effect"),
    "max_steps": FIELDS["max_steps"],
}


@st.composite
def random_cases(draw):
    return ("random", *_draw_fields(draw, RANDOM_FIELDS, 3))


def check(scenario, settings_: dict, bad: set, steps: int = 3) -> str:
    """Make the scenario with ``settings_``: an error must be a ``ValueError``/``TypeError`` naming
    one of ``bad`` (and there must be one); valid settings must fly. Returns the outcome: the
    error's type, or ``"flown"``."""
    try:
        cfg = make_scenario(scenario, **settings_)
    except (ValueError, TypeError) as err:
        assert bad, f"valid settings refused: {settings_!r}: {err}"
        assert any(name in str(err) for name in bad), f"error names none of {bad}: {err}"
        return "TypeError" if isinstance(err, TypeError) else "ValueError"
    assert not bad, f"bad settings {bad} accepted: {settings_!r}"
    assert cfg.replace() == cfg and all(type(getattr(cfg, n)) is float for n in BOUNDS if getattr(cfg, n) is not None)
    _fly(cfg, steps)
    return "flown"


# --- TOML cases: the same settings written as files, with every kind of base ---------------------------
def _toml_value(v) -> str | None:
    """``v`` as a TOML value, or None where TOML has no such value."""
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v)) if -(2**63) <= v < 2**63 else None
    if isinstance(v, (float, np.floating)):
        return repr(float(v))  # nan, inf, -inf and 1e+300 are TOML floats
    if isinstance(v, str):  # a basic string: quote and backslash escaped, anything not printable ASCII as \UXXXXXXXX
        return '"' + "".join("\\" + c if c in '"\\' else c if " " <= c <= "~" else f"\\U{ord(c):08x}" for c in v) + '"'
    if isinstance(v, datetime.date):
        return v.isoformat()
    if isinstance(v, np.ndarray):
        v = v.tolist()
    if isinstance(v, (list, tuple)):
        items = [_toml_value(x) for x in v]
        return None if None in items else "[" + ", ".join(items) + "]"
    if isinstance(v, dict):
        items = [(str(k), _toml_value(x)) for k, x in v.items()]
        return None if any(x is None for _, x in items) else "{" + ", ".join(f'"{k}" = {x}' for k, x in items) + "}"
    return None


BASES = {  # base line -> the error it causes (None: a valid base)
    "": None,
    'base = "paper"\n': None,
    'base = "paper_literal"\n': None,
    'base = "lib/parent.toml"\n': None,  # relative to the file, whose parent sets dt = 0.1 again through its own base
    'base = "case.toml"\n': "base",  # itself
    'base = "lib/loop.toml"\n': "base",  # case -> loop -> case
    'base = ["paper"]\n': "base",
    "base = 1\n": "base",
    'base = "lib/missing.toml"\n': "base",
}


@st.composite
def toml_cases(draw):
    scenario, settings_, bad = draw(setting_cases())
    settings_ = {k: v for k, v in settings_.items() if _toml_value(v) is not None and v is not None}
    bad = {b for b in bad if b in settings_}
    base = draw(st.sampled_from(sorted(BASES)))
    if BASES[base]:
        bad = {BASES[base]}  # the base is read first
    lines = "".join(f"{k} = {_toml_value(v)}\n" for k, v in settings_.items())
    return base + lines, bad, draw(st.booleans())


def check_toml(text: str, bad: set, bom: bool, steps: int = 3) -> str:
    """Write the case's file (and its bases) in a fresh directory, load it from another working
    directory: the same promise as :func:`check`, the errors also naming the file."""
    with tempfile.TemporaryDirectory() as root:
        d = Path(root) / "missions"
        _write(d / "lib" / "parent.toml", 'base = "grand.toml"\n')
        _write(d / "lib" / "grand.toml", "dt = 0.1\n")
        _write(d / "lib" / "loop.toml", 'base = "../case.toml"\n')
        path = _write(d / "case.toml", text, bom=bom)
        cwd = os.getcwd()
        os.chdir(root)
        try:
            cfg = make_scenario(str(path.relative_to(root)))
        except (ValueError, TypeError) as err:
            assert bad, f"valid file refused: {text!r}: {err}"
            assert any(name in str(err) for name in bad) and "case.toml" in str(err), (
                f"error names none of {bad} and the file: {err}"
            )
            return "TypeError" if isinstance(err, TypeError) else "ValueError"
        finally:
            os.chdir(cwd)
        assert not bad, f"bad file accepted ({bad}): {text!r}"
        _fly(cfg, steps)
        return "flown"


FUZZ = settings(max_examples=200, derandomize=True, database=None, deadline=None, suppress_health_check=list(HealthCheck))


@FUZZ
@given(setting_cases())
def test_fuzz_settings(case):
    check(*case)


@settings(FUZZ, max_examples=60)
@given(random_cases())
def test_fuzz_random_generator(case):
    check(*case)


@settings(FUZZ, max_examples=100)
@given(toml_cases())
def test_fuzz_toml_files(case):
    check_toml(*case)
