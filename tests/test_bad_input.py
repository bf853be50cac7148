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


def test_unknown_reward_key_names_the_valid_ones():
    import pytest

    from uavspoof_env import make_scenario

    with pytest.raises(TypeError, match=r"unexpected keyword argument 'foo'.*'track'"):
        make_scenario("paper", reward={"foo": 1.0})
