"""Bad input: clear errors naming the agent / field, nothing lost."""

import numpy as np
import pytest

from uavspoof_env import make_scenario, uav_spoof_v0


def _env():
    env = uav_spoof_v0.parallel_env()
    env.reset(seed=0)
    return env


def _ok():
    return {f"uav_{i}": np.zeros(3, np.float32) for i in range(3)}


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_action_names_agent(bad):
    env = _env()
    acts = _ok()
    acts["uav_2"] = np.array([0.0, bad, 0.0])
    with pytest.raises(ValueError, match="uav_2"):
        env.step(acts)
    env.step(_ok())  # the env is still usable: the bad step did not advance it
    assert env.world.k[0] == 1


def test_wrong_shape_names_agent():
    env = _env()
    acts = _ok()
    acts["uav_1"] = np.zeros(5)
    with pytest.raises(ValueError, match="uav_1.*shape"):
        env.step(acts)


def test_missing_and_unknown_agents():
    env = _env()
    acts = _ok()
    del acts["uav_0"]
    with pytest.raises(ValueError, match="uav_0"):
        env.step(acts)
    acts = _ok()
    acts["uav_9"] = np.zeros(3)
    with pytest.raises(ValueError, match="uav_9"):
        env.step(acts)


def test_out_of_range_actions_are_clipped_to_the_disk():
    env = _env()
    acts = {a: np.array([10.0, 10.0, 5.0]) for a in _ok()}
    env.step(acts)
    u = env.world.u[:, 0].T
    assert np.all(np.linalg.norm(u, axis=1) <= env.config.u_max + 1e-12)
    assert np.allclose(env.world.z[0], env.config.z_top)
    # huge finite values overflow a sum but are still valid, clipped actions
    env.step({a: np.array([1e308, 1e308, -1e308]) for a in _ok()})
    assert np.allclose(env.world.z[0], 0.0) and env.world.k[0] == 2


@pytest.mark.parametrize(
    "field,value",
    [
        ("r_effect", -1.0),
        ("dt", 0.0),
        ("alpha", 1.5),
        ("delta", 1.0),
        ("Sigma_G", (1.0, -1.0)),
        ("zeta", (10.0,)),
        ("graph", "star"),
        ("coordination", "both"),
        ("max_steps", 0),
        ("bias", (1.0, np.nan)),
        ("Sigma_w", (1.0, 2.0)),
    ],
)
def test_invalid_settings_name_the_field(field, value):
    with pytest.raises(ValueError, match=field if field != "graph" else "graph"):
        make_scenario("paper", **{field: value})


def test_disconnected_graph_rejected():
    with pytest.raises(ValueError, match="graph.*connected"):
        make_scenario("paper", graph=[[0, 1, 0], [1, 0, 0], [0, 0, 0]])


def test_unknown_keyword_is_type_error():
    with pytest.raises(TypeError, match="r_efect"):
        uav_spoof_v0.parallel_env(r_efect=30)


def test_unknown_scenario_and_agent_count():
    with pytest.raises(ValueError, match="scenario"):
        make_scenario("nope")
    with pytest.raises(ValueError, match="num_agents"):
        make_scenario("paper", num_agents=5)
    with pytest.raises(ValueError, match="render_mode"):
        uav_spoof_v0.parallel_env(render_mode="video")


def test_step_after_episode_end():
    env = uav_spoof_v0.parallel_env(max_steps=2)
    env.reset(seed=0)
    env.step(_ok())
    env.step(_ok())
    assert env.agents == []
    with pytest.raises(RuntimeError, match="reset"):
        env.step(_ok())


def test_unknown_setting_uses_pythons_wording():
    import pytest

    from uavspoof_env import uav_spoof_v0

    with pytest.raises(TypeError, match="got an unexpected keyword argument 'frameskip'"):
        uav_spoof_v0.parallel_env(frameskip=1)


def test_sb3_vec_env_sets_render_mode_without_a_warning():
    import warnings

    from uavspoof_env.vector import UAVSpoofVecEnv

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        vec = UAVSpoofVecEnv(n_worlds=1, seed=0)
    assert vec.render_mode is None


def test_sb3_vec_env_flies_the_actions_it_checked_not_a_later_write_to_the_buffer():
    from uavspoof_env.vector import UAVSpoofVecEnv

    for dtype in (np.float32, np.float64):
        env = UAVSpoofVecEnv(n_worlds=2, seed=0)
        env.reset()
        a = np.zeros((env.num_envs, 3), dtype=dtype)
        env.step_async(a)
        a[:] = np.nan  # the caller reuses its buffer before step_wait
        obs, *_ = env.step_wait()
        assert np.isfinite(obs).all() and np.isfinite(env.batch.world.fields).all(), dtype


def test_unknown_reward_key_names_the_valid_ones():
    import pytest

    from uavspoof_env import make_scenario

    with pytest.raises(TypeError, match=r"unexpected keyword argument 'foo'.*'track'"):
        make_scenario("paper", reward={"foo": 1.0})


# actions: only real numbers, refused when given, naming the agent ---------------------------------
GARBAGE = [
    (["0.5", "1", "-1"], TypeError),
    (np.array([0.5, 0.0, 0.0], dtype=complex), TypeError),
    (np.array(["2020-01-01"] * 3, dtype="datetime64[D]"), TypeError),
    (np.array([1, 2, 3], dtype="timedelta64[s]"), TypeError),
    (np.array([True, False, True]), TypeError),  # a mask is not an action (Box.contains would admit it)
    ([0.5, True, 0.0], TypeError),
    (np.array([0.5, None, 0.0], dtype=object), TypeError),
    (np.array([0.5, "x", 0.0], dtype=object), TypeError),
    (None, TypeError),
    ("0.5", TypeError),
    ([10**400, 0, 0], ValueError),
    ([[0.0, 0.0], [0.0]], ValueError),
    (0.5, ValueError),
]


@pytest.mark.parametrize("bad,error", GARBAGE, ids=[repr(b)[:30] for b, _ in GARBAGE])
def test_garbage_action_refused_naming_agent(bad, error):
    env = _env()
    with pytest.raises(error, match="uav_2"):
        env.step({**_ok(), "uav_2": bad})
    assert env.world.k[0] == 0
    env.step(_ok())


@pytest.mark.parametrize("bad", [None, [np.zeros(3)] * 3, np.zeros((3, 3)), "uav_0"])
def test_actions_not_a_dict(bad):
    with pytest.raises(TypeError, match=r"actions: expected a dict .*uav_0.*got"):
        _env().step(bad)


def test_extra_keys_of_any_type_are_unknown_agents():
    env = _env()
    for key in ("uav_3", 0, None):
        with pytest.raises(ValueError, match=r"unknown agent.*uav_0"):
            env.step({**_ok(), key: np.zeros(3)})


def test_odd_but_real_inputs_fly_as_their_float64_values():
    """ints, tuples, float16, object arrays of numbers: all real numbers, so all accepted."""
    values = [[1, 0, -1], (0.5, 0.25, 1), np.array([0.5, 0.25, -0.5], np.float16), np.array([1, 0.5, 0], dtype=object)]
    odd, plain = _env(), _env()
    for v in values:
        acts = {a: v for a in _ok()}
        o1 = odd.step(acts)[0]
        o2 = plain.step({a: np.asarray(v, dtype=float) for a in _ok()})[0]
        assert all(np.array_equal(o1[a], o2[a]) for a in o1)


def test_aec_refuses_a_bad_action_at_its_turn_and_stays_usable():
    env = uav_spoof_v0.env()
    env.reset(seed=0)
    env.step(np.zeros(3))  # uav_0
    for bad in (np.array([0.0, np.nan, 0.0]), ["0.5", "1", "-1"], np.zeros(5), None):
        with pytest.raises((ValueError, TypeError), match="uav_1"):
            env.step(bad)
        assert env.agent_selection == "uav_1"
    par = env.unwrapped
    assert par.world.k[0] == 0
    env.step(np.zeros(3))  # uav_1 again, then the cycle completes
    env.step(np.zeros(3))
    assert par.world.k[0] == 1 and env.agent_selection == "uav_0"
    for _ in range(3):  # and keeps going: no stuck state
        env.step(np.zeros(3))
    assert par.world.k[0] == 2


def test_aec_dead_agent_takes_only_none():
    env = uav_spoof_v0.env(max_steps=1)
    env.reset(seed=0)
    for _ in range(3):
        env.step(np.zeros(3))
    assert env.truncations["uav_0"]
    with pytest.raises(ValueError, match="uav_0.*step\\(None\\)"):
        env.step(np.zeros(3))
    while env.agents:
        env.step(None)


@pytest.mark.parametrize(
    "bad,error,name",
    [
        (None, TypeError, "action"),
        (["0.5"] * 9, TypeError, "uav_0"),
        (np.zeros(9, complex), TypeError, "action"),
        (np.r_[np.zeros(7), np.inf, 0.0], ValueError, "uav_2"),
        ([0.0] * 4 + [10**400] + [0.0] * 4, ValueError, "uav_1"),
        (np.zeros(8), ValueError, r"action.*\(9,\)"),
        ({"uav_0": np.zeros(3)}, TypeError, "action"),
    ],
)
def test_centralized_refuses_garbage_naming_the_agent(bad, error, name):
    import gymnasium as gym

    env = gym.make("UAVSpoof-Centralized-v0").unwrapped
    env.reset(seed=0)
    with pytest.raises(error, match=name):
        env.step(bad)
    assert env.par.world.k[0] == 0
    env.step(np.zeros(9))


class _CountingPolicy:
    """A stateful ``others`` policy: it must not be asked to act for a refused step."""

    def __init__(self, agents):
        self.agents, self.calls = agents, 0

    def reset(self, seed=None):
        pass

    def act(self, observations):
        self.calls += 1
        return {a: np.zeros(3, np.float32) for a in observations}


def test_single_agent_refuses_before_the_others_act():
    from uavspoof_env.gym_envs import SingleAgentEnv

    others = _CountingPolicy([f"uav_{i}" for i in range(3)])
    env = SingleAgentEnv(others=others)
    with pytest.raises(RuntimeError, match="reset"):  # was: 'need at least one array to stack'
        env.step(np.zeros(3))
    env.reset(seed=0)
    for bad in (["0.5", "1", "-1"], np.array([np.nan, 0, 0]), None, np.zeros(9)):
        with pytest.raises((ValueError, TypeError), match="uav_1"):
            env.step(bad)
    assert others.calls == 0 and env.par.world.k[0] == 0
    env.step(np.zeros(3))
    assert others.calls == 1


@pytest.mark.parametrize("agent", ["uav_99", 0, None])
def test_unknown_agent_spaces(agent):
    from uavspoof_env.actions import UnknownAgentError

    env = uav_spoof_v0.parallel_env()
    aec = uav_spoof_v0.env()
    for space in (env.observation_space, env.action_space, aec.observation_space, aec.action_space):
        with pytest.raises(KeyError) as info:  # what PettingZoo code catches; also a ValueError
            space(agent)
        assert isinstance(info.value, UnknownAgentError) and isinstance(info.value, ValueError)
        assert str(info.value) == f"{agent!r}: unknown agent; the agents are ['uav_0', 'uav_1', 'uav_2']"
    aec.reset(seed=0)
    with pytest.raises(KeyError, match="unknown agent"):
        aec.observe(agent)


def test_scripted_policy_refuses_another_team_size():
    import baselines

    three = uav_spoof_v0.parallel_env()
    five = uav_spoof_v0.parallel_env(scenario="random", num_agents=5)
    obs5, _ = five.reset(seed=0)
    for name in ("pd_only", "pd_detect"):
        policy = baselines.make_policy(name, three)
        with pytest.raises(ValueError, match=r"built for 3 UAVs.*got 5 UAVs"):
            policy.act(obs5)
