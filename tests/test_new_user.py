"""What a new user runs into first: a misspelt policy, a suite of no missions, a model whose
library is missing, a submodule reached from the package: each answered before anything flies."""

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

import uavspoof_env
from uavspoof_env.agents.evaluate import evaluate, policy_spec, suite_missions

ROOT = Path(__file__).resolve().parent.parent


def test_every_public_module_is_reached_from_the_package():
    files = {p.stem for p in (ROOT / "uavspoof_env").glob("*.py") if not p.stem.startswith("_")}
    missing = files - set(uavspoof_env._SUBMODULES) - {"cli", "cli_commands"}  # the command line's own
    assert not missing, f"add to uavspoof_env._SUBMODULES: {sorted(missing)}"
    code = "import uavspoof_env; print(uavspoof_env.learning.gymnasium_vector.LearningVectorEnv.__name__)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "LearningVectorEnv", out.stderr


def test_a_misspelt_policy_names_the_scripted_ones_and_the_nearest():
    with pytest.raises(
        ValueError, match=r"'bilevl' is neither a scripted policy \(bilevel, pd_only, pd_detect\).*did you mean 'bilevel'"
    ):
        policy_spec("bilevl")


@pytest.mark.parametrize("episodes", [0, -3, True, 2.5])
def test_a_suite_of_no_missions_is_refused(episodes):
    with pytest.raises(ValueError, match="episodes: must be a whole number >= 1"):
        suite_missions("heldout", episodes)


@pytest.mark.skipif(importlib.util.find_spec("ray") is not None, reason="ray is installed here")
def test_a_model_whose_library_is_missing_is_refused_before_any_flight(tmp_path):
    rllib = str(ROOT / "reference/learning_rllib/rllib_ppo/seed_0")
    with pytest.raises(ModuleNotFoundError, match=r'needs ray: pip install -e "\.\[ray\]"') as info:
        evaluate(["pd_only", rllib], "paper", 2, tmp_path / "out", workers=1)
    assert info.value.name == "ray"
    assert not (tmp_path / "out" / "episodes.jsonl").exists()  # nothing flew


@pytest.mark.parametrize("name", ["bilevel", "pd_detect", "pd_only"])
def test_a_policy_refuses_nan_observations_and_an_empty_dict_naming_agent_and_field(name):
    import numpy as np

    from uavspoof_env import baselines, uav_spoof_v0

    env = uav_spoof_v0.parallel_env()
    policy = baselines.make_policy(name, env)
    obs, _ = env.reset(seed=0)
    policy.reset(0)
    bad = {a: o.copy() for a, o in obs.items()}
    bad["uav_1"][policy.layout["target"].start + 1] = np.nan
    with pytest.raises(ValueError, match=r"observations: uav_1, field 'target' \(column \d+\) is NaN"):
        policy.act(bad)
    with pytest.raises(ValueError, match=r"observations: empty; this \w+ policy acts on the UAVs"):
        policy.act({})
    assert set(policy.act(obs)) == set(env.possible_agents)  # refusing changed nothing


def test_a_policy_defined_in_ones_own_script_is_named_by_the_script(tmp_path):
    script = tmp_path / "my_policies.py"
    script.write_text(
        "from uavspoof_env.agents.evaluate import policy_name\nclass Straight:\n    pass\nprint(policy_name(Straight))\n"
    )
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["my_policies:Straight"]


def _vector_envs():
    from uavspoof_env.learning.gymnasium_vector import LearningVectorEnv
    from uavspoof_env.views.gymnasium_vector import UAVSpoofVectorEnv

    return [UAVSpoofVectorEnv(n_worlds=2), LearningVectorEnv(n_worlds=2)]


@pytest.mark.parametrize(
    "seed,error,message",
    [(-1, ValueError, r"seed: expected an int >= 0 or None, got -1"), ("abc", TypeError, r"seed: .* got str 'abc'"),
     (True, TypeError, r"seed: .* got True \(a bool is not a seed\)"), (1.5, TypeError, r"seed: .* got float 1.5")],
)  # fmt: skip
def test_the_vector_envs_refuse_a_bad_seed_by_name_and_keep_their_state(seed, error, message):
    import numpy as np

    for env in _vector_envs():
        first, _ = env.reset(seed=3)
        with pytest.raises(error, match=message):
            env.reset(seed=seed)
        again, _ = env.reset(seed=3)
        np.testing.assert_array_equal(first, again)


@pytest.mark.skipif(importlib.util.find_spec("stable_baselines3") is None, reason="needs the train extra")
def test_the_sb3_views_refuse_a_bad_seed_by_name():
    from uavspoof_env.learning.sb3_vector import LearningVecEnv
    from uavspoof_env.views.sb3_vector import UAVSpoofVecEnv

    for env in (UAVSpoofVecEnv(n_worlds=2), LearningVecEnv(n_worlds=2)):
        with pytest.raises(ValueError, match=r"seed: expected an int >= 0 or None, got -1"):
            env.seed(-1)
        with pytest.raises(TypeError, match=r"seed: .* got str 'abc'"):
            env.seed("abc")


def test_the_vector_envs_warn_of_an_unknown_reset_option_as_the_parallel_env_does():
    for env in _vector_envs():
        with pytest.warns(UserWarning, match=r"options: unknown key 'seeds' ignored; reset\(\) takes no options"):
            env.reset(seed=0, options={"seeds": [1, 2]})
        with pytest.raises(TypeError, match="options: expected a dict or None, got list"):
            env.reset(seed=0, options=[1])
