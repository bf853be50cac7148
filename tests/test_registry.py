"""Policies and sub-commands by name (uavspoof_env.registry): entry points of the installed project,
and names registered at run time."""

import subprocess
import sys
from importlib import metadata
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from uavspoof_env import baselines, registry, uav_spoof_v0
from uavspoof_env.cli import main
from uavspoof_env.policy import Policy
from uavspoof_env.views.gymnasium_vector import SingleAgentVectorEnv

ROOT = Path(__file__).resolve().parent.parent


class Hover(Policy):
    """Zero actions: stateless, so the native vector env may fly it."""

    name = "hover"
    stateless = True

    def act_array(self, obs):
        return np.zeros((len(obs), 2 if self.config.coordination == "env" else 3))


class Stubborn(Hover):
    stateless = False


@pytest.fixture
def registered():
    names = set()

    def add(name, factory, **kw):
        registry.register_policy(name, factory, **kw)
        names.add(name)

    yield add
    for name in names:
        registry.unregister_policy(name)


def test_the_installed_project_registers_its_policies_and_commands():
    policies = {ep.name: ep.value for ep in metadata.entry_points(group=registry.POLICY_GROUP)}
    assert policies == {
        "bilevel": "uavspoof_env.baselines:make_bilevel",
        "pd_only": "uavspoof_env.baselines:make_pd_only",
        "pd_detect": "uavspoof_env.baselines:make_pd_detect",
    }
    assert {"bilevel", "pd_only", "pd_detect"} <= set(registry.policy_names())
    assert {"reproduce", "train", "evaluate"} <= set(registry.command_names())
    assert set(registry.commands()) == set(registry.command_names())


def test_names_resolve_to_the_baselines_factories():
    env = uav_spoof_v0.parallel_env()
    for name, factory in baselines.POLICIES.items():
        assert registry.policy_factory(name) is factory
        assert type(registry.make_policy(name, env)) is type(baselines.make_policy(name, env))
    assert registry.make_policy("pd_detect", env, k_p=0.1).k_p == 0.1  # options reach the factory


def test_an_unknown_name_lists_the_registered_ones_and_says_how_they_get_there():
    with pytest.raises(ValueError) as err:
        registry.make_policy("nope", uav_spoof_v0.parallel_env())
    msg = str(err.value)
    assert msg.startswith("policy: unknown policy 'nope'")
    assert "'bilevel'" in msg and "'pd_detect'" in msg and "'pd_only'" in msg
    assert "baselines package registers bilevel, pd_only and pd_detect" in msg and "pip install -e ." in msg
    with pytest.raises(ValueError, match="^others: unknown policy 'nope'"):
        gym.make("UAVSpoof-SingleAgent-v0", others="nope")
    with pytest.raises(ValueError, match="^policy: unknown policy 'nope'.*pip install -e"):
        baselines.make_policy("nope", uav_spoof_v0.parallel_env())
    with pytest.raises(TypeError, match="policy name"):
        registry.make_policy(3, uav_spoof_v0.parallel_env())


def test_a_policy_registered_at_run_time_flies_the_others(registered):
    registered("hover", Hover)
    assert "hover" in registry.policy_names()
    env = gym.make("UAVSpoof-SingleAgent-v0", others="hover", max_cycles=5)
    assert isinstance(env.unwrapped.others, Hover)
    obs, _ = env.reset(seed=0)
    obs, *_ = env.step(env.action_space.sample())
    vec = SingleAgentVectorEnv(num_envs=2, others="hover", max_cycles=5)
    try:
        assert isinstance(vec.others, Hover)
        vec.reset(seed=0)
        vec.step(vec.action_space.sample())
    finally:
        vec.close()
    assert baselines.make_policy("hover", uav_spoof_v0.parallel_env()).name == "hover"  # baselines' lookup falls through


def test_the_native_vector_env_refuses_a_policy_with_state(registered):
    registered("stubborn", Stubborn)
    with pytest.raises(ValueError, match="others.*stateless.*'stubborn'.*sync"):
        SingleAgentVectorEnv(others="stubborn")


def test_names_are_not_taken_twice_unless_replaced(registered):
    with pytest.raises(ValueError, match="pd_detect.*already registered.*replace=True"):
        registry.register_policy("pd_detect", Hover)
    registered("pd_detect", Hover, replace=True)
    assert isinstance(registry.make_policy("pd_detect", uav_spoof_v0.parallel_env()), Hover)
    registry.unregister_policy("pd_detect")
    assert type(registry.make_policy("pd_detect", uav_spoof_v0.parallel_env())).__name__ == "PDDetect"  # the installed one again
    registered("pd_detect", Hover, replace=True)  # the fixture's unregister finds it
    with pytest.raises(ValueError, match="bilevel.*run time"):
        registry.unregister_policy("bilevel")  # an installed name cannot be removed
    with pytest.raises(TypeError, match="callable"):
        registry.register_policy("broken", "not a factory")


def test_a_command_registered_at_run_time_is_a_sub_command(capsys):
    def add(sub):
        p = sub.add_parser("hello", help="say hello")
        p.add_argument("--to", default="world")
        p.set_defaults(func=lambda a: print(f"hello {a.to}") or 0)

    registry.register_command("hello", add)
    try:
        assert main(["hello", "--to", "UAV"]) == 0
        assert capsys.readouterr().out == "hello UAV\n"
        with pytest.raises(SystemExit):
            main(["--help"])
        out = capsys.readouterr().out
        assert "hello" in out and "reproduce" in out and "train" in out and "evaluate" in out
    finally:
        registry.unregister_command("hello")
    registry.register_command("escape-time", add)  # the environment's own command cannot be redefined
    try:
        with pytest.raises(ValueError, match="'escape-time': defined by uavspoof_env"):
            main(["escape-time"])
    finally:
        registry.unregister_command("escape-time")


def test_names_are_found_without_importing_their_providers():
    code = (
        "import sys\n"
        "from uavspoof_env import registry\n"
        "names = registry.policy_names(), registry.command_names()\n"
        "print('uavspoof_env.baselines' in sys.modules, 'uavspoof_env.agents' in sys.modules)\n"
        "registry.policy_factory('pd_detect')\n"
        "print('uavspoof_env.baselines' in sys.modules, 'casadi' in sys.modules, 'baselines' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True).stdout.split()
    assert out == ["False", "False", "True", "False", "False"]  # the provider, not the deprecated alias


def test_a_name_installed_after_the_first_lookup_is_found(monkeypatch):
    """A provider installed into the running process (``pip install`` in a notebook) is found without
    a restart: an unknown name reads the entry points again before it is refused."""
    from importlib import metadata

    registry.policy_names()  # the entry points are read and cached
    real = metadata.entry_points
    late = metadata.EntryPoint("late_policy", "uavspoof_env.baselines:make_pd_only", registry.POLICY_GROUP)

    def with_late(**kw):
        found = list(real(**kw))
        return found + [late] if kw.get("group") == registry.POLICY_GROUP else found

    monkeypatch.setattr(registry.metadata, "entry_points", with_late)
    try:
        assert "late_policy" not in registry.policy_names()  # still the cached names
        assert registry.policy_factory("late_policy") is registry.policy_factory("pd_only")
    finally:
        monkeypatch.undo()
        registry.refresh()
    with pytest.raises(ValueError, match="unknown policy 'late_policy'"):
        registry.policy_factory("late_policy")
