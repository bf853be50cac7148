"""The public API across the move to parts: the new paths, and every path of the earlier flat
layout (:data:`uavspoof_env._renamed.MOVED`) importing as the same module with a ``FutureWarning``
that names the new home, for one release."""

import json
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

from uavspoof_env import _renamed

ROOT = Path(__file__).resolve().parent.parent


def _fresh(code: str) -> str:
    out = subprocess.run([sys.executable, "-W", "always", "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-3000:]
    return out.stdout


def test_every_earlier_path_is_the_new_module_with_a_warning_naming_it():
    code = (
        "import importlib, json, sys, warnings\n"
        "from uavspoof_env._renamed import MOVED\n"
        "seen = {}\n"
        "for old, new in MOVED.items():\n"
        "    with warnings.catch_warnings(record=True) as caught:\n"
        "        warnings.simplefilter('always')\n"
        "        try:\n"
        "            module = importlib.import_module(old)\n"
        "        except ModuleNotFoundError as e:\n"  # a module that needs an extra that is not installed
        "            seen[old] = 'missing ' + e.name\n"
        "            continue\n"
        "    same = module is importlib.import_module(new) or old in ('baselines', 'agents')\n"  # the two shims: next test
        "    said = [str(w.message) for w in caught if w.category is FutureWarning and old in str(w.message)]\n"
        "    seen[old] = [same, said]\n"
        "print(json.dumps(seen))\n"
    )
    seen = json.loads(_fresh(code))
    assert set(seen) == set(_renamed.MOVED)
    for old, result in seen.items():
        if isinstance(result, str):
            assert result.split()[1].split(".")[0] in ("stable_baselines3", "torch", "ray", "benchmarl", "torchrl"), (old, result)
            continue
        same, said = result
        assert same, f"{old} is not {_renamed.MOVED[old]}"
        assert said and f"moved to {_renamed.MOVED[old]}" in said[0], (old, said)


def test_the_earlier_top_level_calls_still_work():
    code = (
        "import warnings\n"
        "warnings.simplefilter('error', FutureWarning)\n"
        "try:\n"
        "    import baselines\n"
        "except FutureWarning as w:\n"
        "    print('warned:', w)\n"
        "warnings.simplefilter('ignore', FutureWarning)\n"
        "import baselines, agents\n"
        "from uavspoof_env import uav_spoof_v0\n"
        "import uavspoof_env.baselines, uavspoof_env.agents\n"
        "env = uav_spoof_v0.parallel_env()\n"
        "old = baselines.make_policy('pd_detect', env)\n"
        "new = uavspoof_env.baselines.make_policy('pd_detect', env)\n"
        "print(type(old) is type(new), agents.load_policy is uavspoof_env.agents.load_policy)\n"
        "import baselines.bilevel, uavspoof_env.baselines.bilevel\n"
        "print(baselines.bilevel is uavspoof_env.baselines.bilevel)\n"
    )
    out = _fresh(code).splitlines()
    assert out[0].startswith("warned: baselines has moved to uavspoof_env.baselines")
    assert out[1:] == ["True True", "True"]


def test_an_earlier_attribute_route_resolves_with_a_warning():
    import uavspoof_env
    from uavspoof_env.views import gymnasium_vector

    with pytest.warns(FutureWarning, match="uavspoof_env.gym_vector has moved to uavspoof_env.views.gymnasium_vector"):
        sys.modules.pop("uavspoof_env.gym_vector", None)
        if "gym_vector" in vars(uavspoof_env):
            delattr(uavspoof_env, "gym_vector")
        assert uavspoof_env.gym_vector is gymnasium_vector


def test_the_new_routes_need_no_earlier_name():
    import uavspoof_env

    with warnings.catch_warnings():
        warnings.simplefilter("error", FutureWarning)
        assert uavspoof_env.views.gymnasium_vector.UAVSpoofVectorEnv
        assert uavspoof_env.sim.world.World is uavspoof_env.World
        assert uavspoof_env.learning.LearningParallelEnv is uavspoof_env.uav_spoof_v1.LearningParallelEnv
        assert callable(uavspoof_env.baselines.make_policy) and callable(uavspoof_env.agents.load_policy)
        assert uavspoof_env.harness.store and uavspoof_env.benchmarks.detection
    with pytest.raises(AttributeError, match="has no attribute 'nope'"):
        uavspoof_env.views.nope  # noqa: B018


def test_world_takes_n_worlds_and_the_earlier_num_envs_with_a_warning():
    from uavspoof_env import World, make_scenario

    assert World(make_scenario("paper"), n_worlds=3).E == 3
    with pytest.warns(FutureWarning, match=r"World\(num_envs=...\) is now World\(n_worlds=...\)"):
        assert World(make_scenario("paper"), num_envs=2).E == 2
