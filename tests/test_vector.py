"""The vector views over one batched world: Gymnasium VectorEnvs (parameter sharing, and the ids'
native vector entry points) and the SB3 VecEnv."""

import importlib.util
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from uavspoof_env.sim.observation import layout
from uavspoof_env.views.gymnasium_vector import CentralizedVectorEnv, SingleAgentVectorEnv, UAVSpoofVectorEnv

T = layout(3)["time"].start
IDS = ("UAVSpoof-Centralized-v0", "UAVSpoof-SingleAgent-v0")
NATIVE = {IDS[0]: CentralizedVectorEnv, IDS[1]: SingleAgentVectorEnv}


def test_gym_vector_env_spaces_and_same_step_autoreset():
    env = UAVSpoofVectorEnv(n_worlds=2, seed=0, max_steps=5, autoreset_mode="same_step")
    obs, info = env.reset(seed=0)
    assert env.num_envs == 6 and obs.shape == (6, 42) and obs.dtype == np.float32
    assert env.observation_space.contains(obs) and info == {}
    assert env.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    rng = np.random.default_rng(0)
    for k in range(5):
        obs, rew, term, trunc, infos = env.step(rng.uniform(-1, 1, (6, 3)))
        assert rew.shape == term.shape == trunc.shape == (6,)
        assert infos["cost"].shape == (6,) and infos["_cost"].all()
        if k < 4:
            assert not trunc.any() and "final_obs" not in infos
    assert trunc.all() and not term.any()
    assert infos["_final_obs"].all()
    final = np.stack(infos["final_obs"])
    assert np.allclose(final[:, T], 0.5) and np.allclose(obs[:, T], 0.0)  # reset within the step


def test_next_step_autoreset_is_the_same_episodes_one_step_later():
    """With next-step autoreset the ending step returns the last observations and the next step
    the reset ones (reward 0, not done); a common step limit ends every world together, so no world
    is stepped in that call and both modes fly the very same episodes."""
    same = UAVSpoofVectorEnv(n_worlds=2, seed=0, max_steps=5, autoreset_mode=AutoresetMode.SAME_STEP)
    nxt = UAVSpoofVectorEnv(n_worlds=2, seed=0, max_steps=5)  # the default
    assert nxt.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    assert UAVSpoofVectorEnv.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP  # instances do not share it
    np.testing.assert_array_equal(same.reset(seed=1)[0], nxt.reset(seed=1)[0])
    acts = np.random.default_rng(2).uniform(-1, 1, (9, 6, 3))
    for k, a in enumerate(acts[:10]):
        o_s, r_s, te_s, tr_s, i_s = same.step(a)
        o_n, r_n, te_n, tr_n, i_n = nxt.step(a)
        np.testing.assert_array_equal(r_s, r_n)
        np.testing.assert_array_equal(tr_s, tr_n)
        if k == 4:  # the step limit: same-step gives the new episode, next-step the last observations
            assert tr_n.all() and "final_obs" not in i_n
            np.testing.assert_array_equal(np.stack(i_s["final_obs"]), o_n)
            assert np.allclose(o_n[:, T], 0.5)
            break
        np.testing.assert_array_equal(o_s, o_n)
    reset_obs = o_s
    o_n, r_n, te_n, tr_n, i_n = nxt.step(np.full((6, 3), np.float32(0.3)))  # actions ignored
    np.testing.assert_array_equal(o_n, reset_obs)
    assert np.all(o_n[:, T] == 0.0) and np.all(r_n == 0.0) and not (te_n.any() or tr_n.any())
    assert not i_n["_cost"].any() and np.all(i_n["cost"] == 0.0)
    for a in acts[5:]:  # then the next episodes agree step by step (up to their last step)
        o_s, r_s, *_ = same.step(a)
        o_n, r_n, *_ = nxt.step(a)
        np.testing.assert_array_equal(o_s, o_n)
        np.testing.assert_array_equal(r_s, r_n)


def test_next_step_resets_one_world_while_the_others_step():
    """Worlds with different step limits end at different steps: the call that resets one world
    steps the others normally."""
    from uavspoof_env import make_scenario

    def sampler(rng):
        return make_scenario("paper", max_steps=int(rng.integers(2, 6)))

    env = UAVSpoofVectorEnv(n_worlds=4, seed=0, scenario_sampler=sampler)
    obs, _ = env.reset(seed=3)
    b = env.batch
    dt = b.config.dt
    steps = np.zeros(4, dtype=int)  # steps into the current episode, per world
    pending = np.zeros(4, dtype=bool)
    limits = [m.max_steps for m in b.missions]
    rng = np.random.default_rng(4)
    partial = 0
    for _ in range(30):
        obs, rew, term, trunc, infos = env.step(rng.uniform(-1, 1, (12, 3)))
        world_obs, world_rew = obs.reshape(4, 3, -1), rew.reshape(4, 3)
        steps = np.where(pending, 0, steps + 1)
        assert np.allclose(world_obs[:, :, T], (steps * dt)[:, None], atol=1e-5)
        assert np.all(world_rew[pending] == 0.0) and not trunc.reshape(4, 3)[pending].any()
        partial += pending.any() and not pending.all()
        for e in np.flatnonzero(pending):
            limits[e] = b.missions[e].max_steps  # the reset drew a new mission
        done = trunc.reshape(4, 3).all(axis=1)
        np.testing.assert_array_equal(done, steps == np.array(limits))
        pending = done
    assert partial > 0  # the case this test is about happened


def test_info_masks_are_arrays_of_their_own():
    """A caller (or a wrapper) that changes one info mask in place changes no other key's, and
    no later step's."""
    env = UAVSpoofVectorEnv(n_worlds=2, seed=0)
    env.reset(seed=0)
    a = np.zeros((env.num_envs, 3), dtype=np.float32)
    _, _, _, _, infos = env.step(a)
    infos["_cost"][:] = False
    assert infos["_cost_zone"].all() and infos["_tracking_error"].all()
    _, _, _, _, infos = env.step(a)
    assert all(infos["_" + key].all() for key in ("cost", "cost_zone", "cost_estimation", "tracking_error"))


def test_autoreset_mode_argument():
    for given in (AutoresetMode.SAME_STEP, "SameStep", "same_step", "SAME_STEP"):
        assert UAVSpoofVectorEnv(autoreset_mode=given).metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    for given in (AutoresetMode.DISABLED, "sometimes", 1):
        with pytest.raises(ValueError, match="autoreset_mode.*NextStep.*SameStep"):
            UAVSpoofVectorEnv(autoreset_mode=given)
    with pytest.raises(ValueError, match="render_mode"):
        UAVSpoofVectorEnv(render_mode="human")


def test_vector_views_agree_and_are_deterministic():
    pytest.importorskip("stable_baselines3")
    from uavspoof_env.views.sb3_vector import UAVSpoofVecEnv

    acts = np.random.default_rng(1).uniform(-1, 1, (40, 9, 3))
    runs = []
    for mode in ("same_step", "next_step"):  # no episode ends within 40 steps: the modes agree
        g = UAVSpoofVectorEnv(n_worlds=3, seed=7, r_effect=60.0, autoreset_mode=mode)
        runs.append([g.reset(seed=7)[0]] + [g.step(a)[0] for a in acts])
    s = UAVSpoofVecEnv(n_worlds=3, seed=7, r_effect=60.0)
    sb3 = [s.reset()] + [s.step(a)[0] for a in acts]
    for a, b, c in zip(*runs, sb3):
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(a, c)
    other = UAVSpoofVectorEnv(n_worlds=3, seed=8, r_effect=60.0)
    assert not np.array_equal(other.reset(seed=8)[0], runs[0][0])


def test_sb3_vec_env_keeps_same_step_autoreset():
    pytest.importorskip("stable_baselines3")
    from uavspoof_env.views.sb3_vector import UAVSpoofVecEnv

    vec = UAVSpoofVecEnv(n_worlds=2, seed=0, max_steps=3)
    vec.reset()
    rng = np.random.default_rng(0)
    for _ in range(3):
        obs, rew, dones, infos = vec.step(rng.uniform(-1, 1, (6, 3)))
    assert dones.all() and np.all(obs[:, T] == 0.0)
    last = np.stack([i["terminal_observation"] for i in infos])
    assert last.shape == (6, 42) and np.allclose(last[:, T], 0.3)
    assert all(i["TimeLimit.truncated"] for i in infos)


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_native_vector_entry_point_flies_the_single_envs_episodes(env_id, mode):
    """One world of the native vector env is the single env under Gymnasium's SyncVectorEnv, step
    for step and across autoresets (same seed, same actions)."""
    kw = {"max_steps": 4}
    nat = gym.make_vec(env_id, num_envs=1, vectorization_mode="vector_entry_point", autoreset_mode=mode, **kw)
    sync = gym.make_vec(env_id, num_envs=1, vectorization_mode="sync", vector_kwargs={"autoreset_mode": mode}, **kw)
    assert type(nat) is NATIVE[env_id]
    assert nat.single_observation_space == sync.single_observation_space
    assert nat.single_action_space == sync.single_action_space
    np.testing.assert_array_equal(nat.reset(seed=3)[0], sync.reset(seed=3)[0])
    rng = np.random.default_rng(0)
    for _ in range(11):  # two autoresets
        a = rng.uniform(-1, 1, nat.action_space.shape).astype(np.float32)
        got, want = nat.step(a), sync.step(a)
        for x, y in zip(got[:4], want[:4]):
            np.testing.assert_array_equal(x, y)
        if "final_obs" in want[4]:
            np.testing.assert_array_equal(got[4]["final_obs"][0], want[4]["final_obs"][0])
        if "cost" in want[4]:  # the single env's reset info may lack it (a next-step reset)
            np.testing.assert_array_equal(got[4]["cost"], want[4]["cost"])


@pytest.mark.parametrize("env_id", IDS)
def test_make_vec_all_three_modes(env_id):
    nat = gym.make_vec(env_id, num_envs=1024, vectorization_mode="vector_entry_point")
    assert type(nat) is NATIVE[env_id] and nat.num_envs == 1024
    assert type(gym.make_vec(env_id, num_envs=2)) is NATIVE[env_id]  # the default mode when there is one
    single = gym.make(env_id)
    assert nat.single_observation_space == single.observation_space and nat.single_action_space == single.action_space
    obs, _ = nat.reset(seed=0)
    assert obs.shape == (1024, *single.observation_space.shape)
    obs, rew, term, trunc, info = nat.step(nat.action_space.sample())
    assert rew.shape == (1024,) and nat.observation_space.contains(obs)
    for mode, cls in (("sync", gym.vector.SyncVectorEnv), ("async", gym.vector.AsyncVectorEnv)):
        vec = gym.make_vec(env_id, num_envs=2, vectorization_mode=mode, max_steps=3)
        try:
            assert type(vec) is cls
            obs, _ = vec.reset(seed=0)
            for _ in range(4):
                obs, rew, term, trunc, info = vec.step(vec.action_space.sample())
            assert obs.shape == (2, *single.observation_space.shape) and rew.shape == (2,)
        finally:
            vec.close()


def test_ids_with_the_module_prefix_in_a_fresh_process():
    """``"uavspoof_env:<id>"`` imports the package that registers the ids (Ray and subprocess
    workers never imported it)."""
    code = (
        "import gymnasium as gym\n"
        "c = gym.make_vec('uavspoof_env:UAVSpoof-Centralized-v0', num_envs=8, vectorization_mode='vector_entry_point')\n"
        "s = gym.make_vec('uavspoof_env:UAVSpoof-SingleAgent-v0', num_envs=4)\n"
        "y = gym.make_vec('uavspoof_env:UAVSpoof-Centralized-v0', num_envs=2, vectorization_mode='sync')\n"
        "print(type(c).__name__, c.num_envs, type(s).__name__, s.num_envs, type(y).__name__)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["CentralizedVectorEnv", "8", "SingleAgentVectorEnv", "4", "SyncVectorEnv"]


def test_native_single_agent_arguments():
    env = SingleAgentVectorEnv(num_envs=2, learner="uav_0", others="pd_only", max_cycles=7)
    assert env.batch.config.max_steps == 7 and env.learner == "uav_0"
    with pytest.raises(ValueError, match="learner.*uav_7"):
        SingleAgentVectorEnv(learner="uav_7")
    with pytest.raises(ValueError, match="others.*'bilevel'.*sync"):
        SingleAgentVectorEnv(others="bilevel")
    with pytest.raises(TypeError, match="others.*sync"):
        SingleAgentVectorEnv(others=object())


# bad input ------------------------------------------------------------------------------------------
def _sb3(**kw):
    pytest.importorskip("stable_baselines3")  # the train extra; the rest runs on the base install
    from uavspoof_env.views.sb3_vector import UAVSpoofVecEnv

    return UAVSpoofVecEnv(**kw)


VECTOR_ENVS = {
    "parameter sharing": lambda: UAVSpoofVectorEnv(n_worlds=2, seed=0),
    "centralized": lambda: CentralizedVectorEnv(num_envs=2, seed=0),
    "single agent": lambda: SingleAgentVectorEnv(num_envs=2, seed=0),
    "sb3": lambda: _sb3(n_worlds=2, seed=0),
}


@pytest.mark.parametrize("form", list(VECTOR_ENVS))
def test_stepping_before_reset_raises(form):
    env = VECTOR_ENVS[form]()
    shape = env.action_space.shape if form != "sb3" else (env.num_envs, 3)
    with pytest.raises(RuntimeError, match=r"before reset\(\); call reset\(\) first"):
        env.step(np.zeros(shape))
    assert np.all(env.batch.world.k == -1)  # not stepped: no episode yet
    env.reset()
    env.step(np.zeros(shape))
    assert np.all(env.batch.world.k == 1)


def test_gym_vector_env_bad_actions():
    env = UAVSpoofVectorEnv(n_worlds=2, seed=0)
    env.reset(seed=0)
    k = env.batch.world.k.copy()
    with pytest.raises(ValueError, match=r"shape \(6, 3\)"):
        env.step(np.zeros((5, 3)))
    a = np.zeros((6, 3))
    a[4, 2] = np.nan
    with pytest.raises(ValueError, match=r"uav_1 \(world 1"):
        env.step(a)
    assert np.array_equal(env.batch.world.k, k)  # nothing advanced


def _with(shape, index, value):
    a = np.zeros(shape, dtype=object)
    a[index] = value
    return a


GARBAGE = {  # a bad action of the env's action shape, and the error it must give
    "ragged list": (lambda s: [[0.0] * s[1]] * (s[0] - 1) + [[0.0] * (s[1] - 1)], ValueError),
    "object array": (lambda s: _with(s, (0, 1), "x"), TypeError),
    "numeric strings": (lambda s: np.full(s, "0.5").tolist(), TypeError),
    "complex": (lambda s: np.full(s, 0.5 + 1j), TypeError),
    "datetime64": (lambda s: np.full(s, np.datetime64("2020-01-01")), TypeError),
    "booleans": (lambda s: np.ones(s, dtype=bool), TypeError),
    "None": (lambda s: None, TypeError),
    "dict": (lambda s: {"uav_0": np.zeros(s[1])}, TypeError),
    "beyond float64": (lambda s: _with(s, (1, 0), 10**400).tolist(), ValueError),
}


@pytest.mark.parametrize("case", list(GARBAGE))
def test_vector_envs_refuse_garbage_actions_clearly(case):
    """Every vector form raises ValueError/TypeError saying what was expected (naming the agent
    and world where one is involved), changes nothing, and steps normally afterwards."""
    make_bad, error = GARBAGE[case]
    for form, make in VECTOR_ENVS.items():
        if form == "sb3" and importlib.util.find_spec("stable_baselines3") is None:
            continue
        env = make()
        env.reset()
        shape = env.action_space.shape if form != "sb3" else (env.num_envs, 3)
        k, fields = env.batch.world.k.copy(), env.batch.world.fields.copy()
        with pytest.raises(error, match=r"(actions|uav_\d \(world \d).*(expected .*real numbers|beyond the float64 range)"):
            env.step(make_bad(shape))
        np.testing.assert_array_equal(env.batch.world.k, k)
        np.testing.assert_array_equal(env.batch.world.fields, fields)
        env.step(np.zeros(shape))
        assert np.all(env.batch.world.k == k + 1), form
