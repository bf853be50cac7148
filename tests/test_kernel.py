"""The compiled world step: the noise stream, threads, processes, sparse graphs and large teams."""

import json
import subprocess
import sys

import numpy as np
import pytest

from uavspoof_env import make_scenario, uav_spoof_v0
from uavspoof_env.core import consensus
from uavspoof_env.sim import kernel, normals
from uavspoof_env.sim.batch import BatchedWorlds
from uavspoof_env.sim.observation import layout
from uavspoof_env.sim.world import World, thread_chunks


@pytest.mark.parametrize("seed", [0, 42, 2**63 + 5])
def test_compiled_noise_draw_is_numpys_stream(seed):
    """PCG64 and the ziggurat written out (uavspoof_env.sim.normals) give numpy's numbers, over enough
    draws to pass through the tail (about 1 in 45,000) and wedge (about 1 in 140) paths many
    times, and leave the generator where numpy's call leaves it."""
    a, b = np.random.default_rng(seed), np.random.default_rng(seed)
    out = np.empty((250, 1000, 8))
    st = normals.get_state(a)
    kernel.standard_normals(st, out)
    normals.set_state(a, st)
    ref = b.standard_normal(out.shape)
    np.testing.assert_array_equal(out, ref)
    assert (np.abs(ref) > 3.6541528853610088).sum() > 20  # the tail path, beyond the ziggurat's r
    np.testing.assert_array_equal(a.standard_normal(3), b.standard_normal(3))  # both generators advanced alike
    np.testing.assert_array_equal(a.integers(0, 2**62, 3), b.integers(0, 2**62, 3))


def test_a_compiled_draw_that_is_not_numpys_stream_is_caught_and_numpy_draws(monkeypatch):
    from uavspoof_env.sim import world as world_module

    assert world_module._compiled_stream_is_numpys.__wrapped__()  # this numpy's stream
    monkeypatch.setattr(kernel, "standard_normals", lambda st, out: out.fill(0.0))
    with pytest.warns(RuntimeWarning, match="drawing with numpy"):
        assert not world_module._compiled_stream_is_numpys.__wrapped__()


def test_a_generator_other_than_pcg64_falls_back_to_numpys_draw():
    runs = []
    for bitgen in (np.random.Philox, np.random.Philox):
        w = World(make_scenario("paper"), n_worlds=200)
        w.rng = np.random.Generator(bitgen(9))
        w.reset()
        for _ in range(5):
            w.step(np.zeros((200, 3, 3)))
        runs.append(w.fields.copy())
    np.testing.assert_array_equal(*runs)
    assert not normals.is_pcg64(w.rng) and not w._compiled_draw(w._noise.size)


def _run(num_threads, n_worlds=9, steps=120, **kw):
    b = BatchedWorlds(n_worlds, "paper", seed=3, num_threads=num_threads, attacker=(5.0, 5.0), r_effect=40.0, max_steps=50, **kw)
    assert b.world.num_threads == num_threads  # the threads asked for are used (small_chunks)
    rng = np.random.default_rng(0)
    trace = [b.reset(seed=3).copy()]
    for _ in range(steps):
        obs, out, done, final = b.step(rng.uniform(-1.2, 1.2, (b.num_envs, b.action_dim)))
        trace += [obs.copy(), out["reward"].copy(), out["cost"].copy(), done.copy()]
    b.world.close()
    return trace


@pytest.fixture
def small_chunks(monkeypatch):
    """Threads for any batch (the world uses fewer threads than asked below MIN_UAVS_PER_THREAD)."""
    monkeypatch.setattr("uavspoof_env.sim.world.MIN_UAVS_PER_THREAD", 1)


@pytest.mark.parametrize("num_threads", [2, 4])
def test_results_do_not_depend_on_the_number_of_threads(num_threads, small_chunks):
    for a, b in zip(_run(1), _run(num_threads)):
        np.testing.assert_array_equal(a, b)


def test_threads_with_the_compiled_draw_give_the_serial_world(monkeypatch, small_chunks):
    """Threads draw the noise chunk by chunk (handing each over as it is drawn): the stream, and so
    the world, is the serial one, with the compiled draw and with one generator per world."""
    monkeypatch.setattr("uavspoof_env.sim.world.COMPILED_NOISE_MIN", 1)
    ref = _run(1, n_worlds=40, steps=60)
    for a, b in zip(ref, _run(3, n_worlds=40, steps=60)):
        np.testing.assert_array_equal(a, b)
    worlds = []
    for threads in (1, 3):
        w = World(make_scenario("paper"), n_worlds=7, num_threads=threads)
        w.seed(list(range(7)))
        w.reset()
        rng = np.random.default_rng(1)
        for _ in range(30):
            w.step(rng.uniform(-1, 1, (7, 3, 3)))
        worlds.append(w.fields.copy())
        w.close()
    np.testing.assert_array_equal(*worlds)


def test_small_batches_run_on_fewer_threads_than_asked():
    assert World(make_scenario("paper"), n_worlds=1024, num_threads=2).num_threads == 1  # 3,072 UAVs
    w = World(make_scenario("paper"), n_worlds=2048, num_threads=4)  # 6,144 UAVs: one thread per 3,072
    assert w.num_threads == 2
    w.close()


def test_a_closed_threaded_world_steps_serially_and_the_same(small_chunks):
    """After close() the world steps on the calling thread, with one generator per world too."""
    runs = []
    for close in (False, True):
        w = World(make_scenario("paper"), n_worlds=8, num_threads=2)
        w.seed(list(range(8)))
        w.reset()
        for t in range(6):
            if close and t == 3:
                w.close()
            w.step(np.full((8, 3, 3), 0.3))
        runs.append(w.fields.copy())
        w.close()
    np.testing.assert_array_equal(*runs)


def test_thread_chunks_cover_the_worlds_in_order():
    for E, t in [(1, 1), (9, 2), (9, 4), (2, 4), (8192, 2), (8192, 16)]:
        b = thread_chunks(E, t)
        assert len(b) == t + 1 and b[0] == 0 and b[-1] == E and np.all(np.diff(b) >= 0)
    b = thread_chunks(8192, 2, noise_cost=0.35)  # the worker waits for its noise, so it gets more
    assert b[1] == round(8192 * 1.35 / 2.35)


def test_float32_actions_fly_the_float64_world():
    """The world widens float32 actions in the kernel, exactly as a float64 copy would."""
    runs = []
    for dtype in (np.float32, np.float64):
        w = World(make_scenario("paper"), n_worlds=5)
        w.seed(2)
        w.reset()
        rng = np.random.default_rng(4)
        for _ in range(50):
            a = rng.uniform(-1.3, 1.3, (5, 3, 3)).astype(np.float32)
            out = w.step(a.astype(dtype))
        runs.append((w.fields.copy(), w.observations().copy(), out["reward"]))
    for x, y in zip(*runs):
        np.testing.assert_array_equal(x, y)


def test_actions_of_any_float_layout_fly_the_same_world():
    """Byte-swapped, read-only, strided or float16 actions are converted (the kernel is compiled
    for native, writeable, contiguous float32/float64 only) and fly what their values, widened to
    float64, fly."""
    acts = np.random.default_rng(6).uniform(-1, 1, (20, 4 * 3, 3))
    forms = {
        "big-endian float64": lambda a: a.astype(">f8"),
        "big-endian float32": lambda a: a.astype(">f4"),
        "float32": lambda a: a.astype(np.float32),
        "read-only": lambda a: np.frombuffer(a.tobytes(), dtype=np.float64).reshape(a.shape),
        "strided": lambda a: np.repeat(a, 2, axis=1)[:, ::2],
        "float16": lambda a: a.astype(np.float16),
    }

    def fly(actions):
        b = BatchedWorlds(4, "paper", seed=1)
        b.reset(seed=1)
        for a in actions:
            obs = b.step(a)[0]
        return obs.copy(), b.world.fields.copy()

    for name, form in forms.items():
        given = [form(a) for a in acts]
        widened = [np.array(a, dtype=np.float64) for a in given]
        for x, y in zip(fly(given), fly(widened)):
            np.testing.assert_array_equal(x, y, err_msg=name)


def test_compiled_noise_and_numpy_noise_give_the_same_world(monkeypatch):
    ref = _run(1)
    monkeypatch.setattr("uavspoof_env.sim.world.COMPILED_NOISE_MIN", 1)  # always the compiled draw
    for a, b in zip(ref, _run(1)):
        np.testing.assert_array_equal(a, b)


_EPISODE = """
import hashlib, json, numpy as np
from uavspoof_env import uav_spoof_v0
env = uav_spoof_v0.parallel_env(attacker=(200.0, 20.0), r_effect=40.0)
obs, _ = env.reset(seed=11)
rng = np.random.default_rng(5)
h = hashlib.sha256()
while env.agents:
    obs, rew, term, trunc, infos = env.step({a: rng.uniform(-1, 1, 3) for a in env.agents})
    for a in env.possible_agents:
        h.update(obs[a].tobytes()); h.update(np.float64(rew[a]).tobytes()); h.update(infos[a]["x"].tobytes())
print(json.dumps([h.hexdigest(), int(env.world.k[0])]))
"""


def test_full_episode_identical_across_processes():
    runs = [
        json.loads(subprocess.run([sys.executable, "-c", _EPISODE], capture_output=True, text=True, check=True, env=env).stdout)
        for env in ({"PYTHONHASHSEED": "0"}, {"PYTHONHASHSEED": "123", "NUMBA_NUM_THREADS": "1"})
    ]
    assert runs[0] == runs[1] and runs[0][1] > 100


def test_sparse_graph_observation_is_sized_by_the_maximum_degree():
    env = uav_spoof_v0.parallel_env(scenario="random", scenario_seed=0, num_agents=40, graph="ring")
    obs, _ = env.reset(seed=0)
    lay = layout(40, 2)
    assert env.observation_space("uav_0").shape == (lay["time"].stop,) == (38 + 2 * 2,)
    acts = {a: np.zeros(3, np.float32) for a in env.agents}
    for _ in range(5):
        obs, *_ = env.step(acts)
    s = env.world.s[0]
    nbrs = consensus.neighbour_lists(env.config.adjacency)
    for i in (0, 17, 39):
        o = obs[f"uav_{i}"]
        np.testing.assert_array_equal(o[lay["neighbour_s"]], s[nbrs[i]].astype(np.float32))
        np.testing.assert_array_equal(o[lay["neighbour_mask"]], [1.0, 1.0])
        dense = consensus.disagreement(s, env.config.adjacency)[i]
        assert o[lay["disagreement"]] == pytest.approx(dense, abs=1e-9)
    # a line graph: the end agents have one neighbour and a padded slot
    env = uav_spoof_v0.parallel_env(graph="line")
    obs, _ = env.reset(seed=0)
    lay = layout(3, 2)
    np.testing.assert_array_equal(obs["uav_0"][lay["neighbour_mask"]], [1.0, 0.0])
    np.testing.assert_array_equal(obs["uav_1"][lay["neighbour_mask"]], [1.0, 1.0])


def test_a_thousand_uavs_per_world_step():
    cfg = make_scenario("random", scenario_seed=1, num_agents=1000, graph="ring")
    w = World(cfg, n_worlds=2)
    w.seed(0)
    w.reset()
    for _ in range(3):
        out = w.step(np.zeros((2, 1000, 3)))
    obs = w.observations()
    assert obs.shape == (2, 1000, 38 + 4) and np.isfinite(obs).all()
    assert out["reward"].shape == (2, 1000) and np.isfinite(out["reward"]).all()


def test_bad_thread_count_is_refused():
    with pytest.raises(ValueError, match="num_threads"):
        World(make_scenario("paper"), n_worlds=2, num_threads=0)


def test_import_compiles_nothing_and_a_new_process_loads_the_kernel_from_the_cache():
    code = (
        "import numpy as np\n"
        "import uavspoof_env\n"
        "from uavspoof_env import kernel\n"
        "assert not kernel.step_worlds.signatures  # nothing compiled or loaded at import\n"
        "from uavspoof_env import uav_spoof_v0\n"
        "env = uav_spoof_v0.parallel_env(); env.reset(seed=0)\n"
        "env.step({a: np.zeros(3) for a in env.agents})\n"
        "print(sum(kernel.step_worlds.stats.cache_hits.values()), sum(kernel.step_worlds.stats.cache_misses.values()))"
    )
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)  # fills the cache if needed
    hits, misses = map(
        int, subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout.split()
    )
    assert hits == 1 and misses == 0


def test_every_observation_field_is_where_the_layout_says():
    """The kernel writes the observation at the offsets it derives from :data:`observation.FIELDS`;
    check each field against the world's state after detections in the zone."""
    from uavspoof_env.core import bezier

    env = uav_spoof_v0.parallel_env(attacker=(5.0, 5.0), r_effect=40.0, graph="line")
    env.reset(seed=4)
    rng = np.random.default_rng(0)
    for _ in range(30):
        obs, *_ = env.step({a: rng.uniform(-1, 1, 3) for a in env.agents})
    w, c = env.world, env.config
    lay = layout(3, c.max_degree)
    assert w.k_a[0].max() >= 0 and w.attacker_known[0].any()  # detections happened, the zone is known
    f32 = lambda v: np.asarray(v, dtype=np.float32)  # noqa: E731
    for i, agent in enumerate(env.possible_agents):
        o = obs[agent]
        get = lambda name, o=o: o[lay[name]]  # noqa: E731
        np.testing.assert_array_equal(get("x_hat"), f32(w.x_hat[0, i]))
        np.testing.assert_array_equal(get("x_hat_gps"), f32(w.x_hat_gps[0, i]))
        np.testing.assert_array_equal(get("target"), f32(w.g[0, i]))
        g_dot = bezier.derivative(w.ctrl[0, i], w.s[0, i]) * w.z[0, i] / c.dt
        np.testing.assert_allclose(get("target_velocity"), g_dot, rtol=1e-5, atol=1e-6)
        np.testing.assert_array_equal(get("goal"), f32(w.ctrl[0, i, 3]))
        assert get("s")[0] == f32(w.s[0, i]) and get("z_prev")[0] == f32(w.z[0, i])
        assert get("disagreement")[0] == f32(w.disagreement[0, i])
        np.testing.assert_array_equal(get("d_hat"), f32(w.d_hat[0, i]))
        assert get("S")[0] == f32(w.S[0, i]) and get("alarm")[0] == float(w.alarm[0, i])
        np.testing.assert_array_equal(get("P"), f32(w.P[0, i][np.triu_indices(4)]))
        detected = w.k_a[0, i] >= 0
        assert get("time_since_detection")[0] == (f32((w.k[0] - w.k_a[0, i]) * c.dt) if detected else -1.0)
        assert get("escape_time")[0] == (f32(w.k_esc[0, i] * c.dt) if detected else -1.0)
        known = bool(w.attacker_known[0, i])
        assert get("attacker_known")[0] == float(known)
        np.testing.assert_array_equal(get("attacker"), f32(c.attacker) if known else [0.0, 0.0])
        assert get("r_effect")[0] == (f32(c.r_effect) if known else 0.0)
        assert get("time")[0] == f32(w.k[0] * c.dt)
    assert lay["time"].stop == env.observation_space("uav_0").shape[0]


def test_observations_and_rewards_a_caller_holds_are_never_written_again():
    from uavspoof_env.views.gymnasium_vector import UAVSpoofVectorEnv

    vec = UAVSpoofVectorEnv(n_worlds=4, seed=0, max_steps=7)
    obs0, _ = vec.reset(seed=0)
    held = [(obs0, obs0.copy())]
    rng = np.random.default_rng(1)
    for k in range(20):  # with autoresets (max_steps 7) and buffer reuse
        obs, rew, *_ = vec.step(rng.uniform(-1, 1, (vec.num_envs, 3)))
        if k % 3 == 0:
            held.append((obs, obs.copy()))
            held.append((rew, rew.copy()))
    for got, want in held:
        np.testing.assert_array_equal(got, want)
