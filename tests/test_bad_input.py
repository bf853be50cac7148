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

    from uavspoof_env.views.sb3_vector import UAVSpoofVecEnv

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        vec = UAVSpoofVecEnv(n_worlds=1, seed=0)
    assert vec.render_mode is None


def test_sb3_vec_env_flies_the_actions_it_checked_not_a_later_write_to_the_buffer():
    from uavspoof_env.views.sb3_vector import UAVSpoofVecEnv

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
    from uavspoof_env.views.gymnasium_env import SingleAgentEnv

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
    from uavspoof_env.sim.actions import UnknownAgentError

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
    from uavspoof_env import baselines

    three = uav_spoof_v0.parallel_env()
    five = uav_spoof_v0.parallel_env(scenario="random", num_agents=5)
    obs5, _ = five.reset(seed=0)
    for name in ("pd_only", "pd_detect"):
        policy = baselines.make_policy(name, three)
        with pytest.raises(ValueError, match=r"built for 3 UAVs.*got 5 UAVs"):
            policy.act(obs5)


# array-likes numpy cannot read: refused naming the agent, nothing changed -----------------------------
class _NoArray:
    """An array-like whose ``__array__`` raises."""

    def __array__(self, *args, **kwargs):
        raise RuntimeError("no array here")


def _unreadable(kind):
    if kind == "no_array":
        return _NoArray()
    torch = pytest.importorskip("torch")
    return {
        "requires_grad": lambda: torch.zeros((), requires_grad=True),
        "bfloat16": lambda: torch.zeros((), dtype=torch.bfloat16),
        "meta": lambda: torch.zeros((), device="meta"),
    }[kind]()


def _world_bytes(env):
    w = env.world
    return [w.fields.tobytes(), w.flags.tobytes(), w.counters.tobytes(), w.k.tobytes(), str(w.rng.bit_generator.state)]


UNREADABLE = ["requires_grad", "bfloat16", "meta", "no_array"]


@pytest.mark.parametrize("whole", [True, False], ids=["whole", "in_a_list"])
@pytest.mark.parametrize("kind", UNREADABLE)
def test_unreadable_array_likes_are_refused_naming_the_agent(kind, whole):
    env = _env()
    env.step(_ok())
    before = _world_bytes(env)
    x = _unreadable(kind)
    if whole and kind != "no_array":
        x = x.expand(3) if kind == "meta" else x.repeat(3)  # a (3,) tensor of the same kind
    bad = x if whole else [0.0, x, 0.0]
    with pytest.raises(TypeError, match=r"uav_2: expected real numbers of shape \(3,\).*numpy cannot read"):
        env.step({**_ok(), "uav_2": bad})
    assert _world_bytes(env) == before and env.world.k[0] == 1
    env.step(_ok())


@pytest.mark.parametrize("kind", UNREADABLE)
def test_unreadable_entries_of_a_centralised_or_vector_action_name_their_agent(kind):
    import gymnasium as gym

    from uavspoof_env.views.gymnasium_vector import UAVSpoofVectorEnv

    central = gym.make("UAVSpoof-Centralized-v0").unwrapped
    central.reset(seed=0)
    a = np.zeros(9).astype(object)
    a[4] = _unreadable(kind)  # uav_1's a_y
    for value in (a, a.tolist()):
        with pytest.raises(TypeError, match="uav_1"):
            central.step(value)
    vec = UAVSpoofVectorEnv(n_worlds=2, seed=0)
    vec.reset()
    rows = np.zeros((6, 3)).astype(object)
    rows[4, 0] = _unreadable(kind)  # world 1, uav_1
    with pytest.raises(TypeError, match=r"uav_1 \(world 1"):
        vec.step(rows.tolist())
    assert central.par.world.k[0] == 0 and (vec.batch.world.k == 0).all()


def test_zero_d_torch_tensors_in_a_list_fly_as_zero_d_numpy_arrays_do():
    torch = pytest.importorskip("torch")
    rng = np.random.default_rng(5)
    a = rng.uniform(-1, 1, (4, 3, 3)).astype(np.float32)
    as_torch, as_numpy = _env(), _env()
    for row in a:
        o1 = as_torch.step({f"uav_{i}": [torch.tensor(x) for x in row[i]] for i in range(3)})[0]
        o2 = as_numpy.step({f"uav_{i}": [np.array(x) for x in row[i]] for i in range(3)})[0]
        assert all(np.array_equal(o1[k], o2[k]) for k in o1)
    for bad in (torch.tensor(True), torch.tensor(1j)):  # not real numbers, as for numpy
        with pytest.raises(TypeError, match="uav_0"):
            as_torch.step({**_ok(), "uav_0": [bad, 0.0, 0.0]})


# scenarios ------------------------------------------------------------------------------------------
def test_a_graph_without_edges_is_refused_by_the_random_generator_as_by_the_presets():
    empty = [[0, 0, 0]] * 3
    with pytest.raises(ValueError, match="graph: the communication graph must be connected"):
        make_scenario("paper", graph=empty)
    with pytest.raises(ValueError, match="graph: the communication graph must be connected"):
        make_scenario("random", scenario_seed=1, graph=empty)


@pytest.mark.parametrize("text", ["bias = " + "[" * 3000 + "]" * 3000, "bias = " + "{a = " * 3000 + "1" + "}" * 3000])
def test_a_scenario_file_nested_too_deeply_is_refused_naming_the_file(tmp_path, text):
    path = tmp_path / "deep.toml"
    path.write_text(text + "\n")
    with pytest.raises(ValueError, match=r"deep\.toml: invalid TOML: .*nested too deeply"):
        make_scenario(str(path))


# run folders and the episode store ------------------------------------------------------------------
def _run_folder(tmp_path, settings=None, model=b"not a model"):
    import json

    (tmp_path / "model.zip").write_bytes(model)
    base = {"algo": "ppo", "setup": "end_to_end", "decision_interval": 5}
    (tmp_path / "settings.json").write_text(settings if isinstance(settings, str) else json.dumps(base | (settings or {})))
    return tmp_path


@pytest.mark.parametrize(
    "settings,match",
    [
        ({"algo": "dqn"}, "unknown algo 'dqn'"),
        ({"algo": ["ppo"]}, "unknown algo"),
        ({"setup": None}, "setup: must be one of"),
        ({"setup": "hybrid"}, "setup: must be one of"),
        ({"decision_interval": "5"}, "decision_interval: must be an int"),
        ({"decision_interval": True}, "decision_interval: must be an int"),
        ({"coordination": "both"}, "coordination: must be"),
        ('{"algo": ', "not valid JSON"),
        ("[1, 2]", "expected a JSON object"),
        ("\udcff", "not valid JSON"),
    ],
)
def test_a_damaged_settings_json_is_refused_naming_it(tmp_path, settings, match):
    from uavspoof_env.agents.policy import load_policy

    if settings == "\udcff":
        folder = _run_folder(tmp_path)
        (folder / "settings.json").write_bytes(b"\xff\xfe{")
    else:
        folder = _run_folder(tmp_path, settings)
    with pytest.raises(ValueError, match=r"settings\.json: " + match):
        load_policy(folder)


def test_a_truncated_model_is_refused_naming_the_file(tmp_path):
    pytest.importorskip("stable_baselines3")
    from pathlib import Path

    from uavspoof_env.agents.policy import load_policy

    src = Path(__file__).resolve().parent.parent / "reference/learning/ppo_lagrangian_residual/seed_0"
    whole = (src / "model.zip").read_bytes()
    settings = (src / "settings.json").read_text()
    for cut in (whole[: len(whole) // 2], whole[:100], b""):
        folder = _run_folder(tmp_path, settings, cut)
        with pytest.raises(ValueError, match=r"model\.zip: cannot load it as the SB3 model"):
            load_policy(folder)


def test_a_store_record_with_a_hash_but_missing_fields_names_the_file_and_line(tmp_path):
    import json

    from uavspoof_env.harness import store

    path = tmp_path / "episodes.jsonl"
    spec = {"command": "reproduce", "seed": 0}
    good = {f: 0 for f in store.RECORD_FIELDS["reproduce"]}
    with store.EpisodeLog(path) as log:
        log.append(spec, good)
        log.append(spec | {"seed": 1}, {k: v for k, v in good.items() if k != "terminated"})
    with pytest.raises(store.StoreError, match=r"episodes\.jsonl, line 2: a reproduce record without terminated"):
        store.load(path)
    h = store.spec_hash(spec)
    for line, match in [
        ({"spec_hash": h}, "a record with a spec_hash but no spec"),
        ({"spec_hash": h, "spec": [1]}, "a record with a spec_hash but a non-object spec"),
        ({**good, "spec_hash": "0" * 16, "spec": spec}, "spec_hash '0{16}' is not the hash of the record's spec"),
    ]:
        path.write_text(json.dumps({**good, "spec": spec, "spec_hash": h}) + "\n" + json.dumps(line) + "\n")
        with pytest.raises(store.StoreError, match=r"episodes\.jsonl, line 2: " + match):
            store.load(path)


# copies, reset arguments, close ---------------------------------------------------------------------
def _same(a, b):
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, np.ndarray):
        return a.dtype == b.dtype and a.tobytes() == b.tobytes()
    return a == b


def _fly_parallel(env, actions):
    out = []
    for a in actions:
        out.append(env.step(a) if env.agents else env.reset())
    return out


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
@pytest.mark.parametrize("version", ["v0", "v1"])
def test_a_copy_in_mid_episode_steps_on_bit_identically(how, version):
    import copy
    import pickle

    from uavspoof_env import uav_spoof_v1

    module = uav_spoof_v0 if version == "v0" else uav_spoof_v1
    rng = np.random.default_rng(7)
    env = module.parallel_env(max_steps=40)
    env.reset(seed=3)
    actions = [{a: rng.uniform(-1, 1, 3).astype(np.float32) for a in env.possible_agents} for _ in range(30)]
    _fly_parallel(env, actions[:5])
    twin = copy.deepcopy(env) if how == "deepcopy" else pickle.loads(pickle.dumps(env))
    assert twin.agents == env.agents
    assert _same(_fly_parallel(env, actions[5:]), _fly_parallel(twin, actions[5:]))  # across the episode's end too


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_a_copy_of_the_aec_form_in_mid_cycle_steps_on_bit_identically(how):
    import copy
    import pickle

    rng = np.random.default_rng(8)
    env = uav_spoof_v0.env(max_steps=10)
    env.reset(seed=4)
    for _ in range(4):  # a cycle and one agent's stored action
        env.step(rng.uniform(-1, 1, 3).astype(np.float32))
    twin = copy.deepcopy(env) if how == "deepcopy" else pickle.loads(pickle.dumps(env))
    actions = [rng.uniform(-1, 1, 3).astype(np.float32) for _ in range(40)]
    runs = []
    for e in (env, twin):
        run = []
        for a in actions:
            agent = e.agent_selection
            e.step(None if e.terminations[agent] or e.truncations[agent] else a)
            if not e.agents:
                e.reset()
            run.append((e.agent_selection, e.observe(e.agent_selection).copy(), dict(e.rewards)))
        runs.append(run)
    assert _same(*runs)


@pytest.mark.parametrize("options", [3, "seed", ["seed"], np.zeros(2)])
def test_reset_options_must_be_a_dict(options):
    env = _env()
    env.step(_ok())
    before = _world_bytes(env)
    with pytest.raises(TypeError, match="options: expected a dict or None"):
        env.reset(options=options)
    assert _world_bytes(env) == before


def test_unknown_reset_options_are_ignored_with_a_warning_naming_the_key():
    env = _env()
    with pytest.warns(UserWarning, match="options: unknown key 'sed' ignored"):
        env.reset(seed=0, options={"sed": 1})
    env.reset(options={})  # empty: nothing to say


@pytest.mark.parametrize(
    "seed,error,match",
    [
        (-1, ValueError, "seed: expected an int >= 0 or None, got -1"),
        (-(2**70), ValueError, "seed: expected an int >= 0"),
        (True, TypeError, "seed: .*a bool is not a seed"),
        (np.True_, TypeError, "seed: .*a bool is not a seed"),
        (1.0, TypeError, "seed: expected an int >= 0 or None, got float"),
        ("0", TypeError, "seed: expected an int"),
        ([0], TypeError, "seed: expected an int"),
    ],
)
def test_bad_seeds_are_refused_naming_seed(seed, error, match):
    from uavspoof_env import uav_spoof_v1

    for env in (_env(), uav_spoof_v0.env(), uav_spoof_v1.parallel_env()):
        env.reset(seed=0)
        with pytest.raises(error, match=match):
            env.reset(seed=seed)
    env = _env()
    env.step(_ok())
    before = _world_bytes(env)
    with pytest.raises(error):
        env.reset(seed=seed)
    assert _world_bytes(env) == before


def test_numpy_int_seeds_are_seeds():
    a, b = uav_spoof_v0.parallel_env(), uav_spoof_v0.parallel_env()
    assert _same(a.reset(seed=np.int64(5))[0], b.reset(seed=5)[0])


def test_a_closed_env_refuses_step_and_reset_in_every_pettingzoo_form():
    import copy

    from uavspoof_env import uav_spoof_v1

    par, aec, learn = _env(), uav_spoof_v0.env(), uav_spoof_v1.parallel_env()
    aec.reset(seed=0)
    learn.reset(seed=0)
    for env, action in ((par, _ok()), (aec, np.zeros(3)), (learn, _ok())):
        env.close()
        env.close()  # twice is fine
        for closed in (env, copy.deepcopy(env)):  # a copy of a closed env is closed too
            with pytest.raises(RuntimeError, match=r"closed \(close\(\) was called\); make a new one"):
                closed.step(action)
            with pytest.raises(RuntimeError, match="closed"):
                closed.reset(seed=0)
    assert par.world.k[0] == 0 and aec.agent_selection == "uav_0" and aec.env._actions == dict.fromkeys(aec.agents)
