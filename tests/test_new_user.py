"""What a new user runs into first: a misspelt policy, a suite of no missions, a model whose
library is missing, a submodule reached from the package: each answered before anything flies."""

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

import uavspoof_env
from agents.evaluate import evaluate, policy_spec, suite_missions

ROOT = Path(__file__).resolve().parent.parent


def test_every_public_module_is_reached_from_the_package():
    files = {p.stem for p in (ROOT / "uavspoof_env").glob("*.py") if not p.stem.startswith("_")}
    missing = files - set(uavspoof_env._SUBMODULES) - {"cli", "cli_commands"}  # the command line's own
    assert not missing, f"add to uavspoof_env._SUBMODULES: {sorted(missing)}"
    code = "import uavspoof_env; print(uavspoof_env.learning_gym.LearningVectorEnv.__name__)"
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

    import baselines
    from uavspoof_env import uav_spoof_v0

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
