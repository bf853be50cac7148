"""Scoring a user's own policy and missions with ``uavspoof evaluate``."""

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from uavspoof_env.agents import evaluate as ev
from uavspoof_env.policy import Policy


class Hover(Policy):
    """A user's policy: no acceleration, the coordination input at its middle."""

    name = "hover"

    def act_array(self, obs):
        return np.zeros((len(self.agents), 3))


def short_missions(tmp_path, n=2):
    rows = "\n".join(f'[[missions]]\nscenario = "paper"\nmax_steps = 30\nr_effect = {15 + 10 * i}.0\n' for i in range(n))
    path = tmp_path / "missions.toml"
    path.write_text(rows + '\n[[missions]]\nscenario = "random"\nscenario_seed = 7\nnum_agents = 4\nmax_steps = 30\nseed = 9\n')
    return path


def test_suite_missions_of_a_seed_range_and_a_file(tmp_path):
    m = ev.suite_missions("random:10-14", team_sizes=(3, 5))
    assert [x["overrides"] for x in m[:2]] == [{"scenario_seed": 10, "num_agents": 3}, {"scenario_seed": 11, "num_agents": 5}]
    assert len(m) == 5 and [x["seed"] for x in m] == list(range(5))
    assert len(ev.suite_missions("random:10-14", 2)) == 2
    f = ev.suite_missions(str(short_missions(tmp_path)))
    assert f[0] == {"scenario": "paper", "overrides": {"max_steps": 30, "r_effect": 15.0}, "seed": 0}
    assert f[2]["seed"] == 9 and f[2]["overrides"]["num_agents"] == 4
    assert "3 UAVs: 2, 4 UAVs: 1" in ev.describe(f)


@pytest.mark.parametrize(
    "suite, match",
    [("random:9-3", "empty"), ("nope", "suite"), ("random:1-2", "episodes")],
)
def test_bad_suites_are_refused_by_name(suite, match):
    with pytest.raises(ValueError, match=match):
        ev.suite_missions(suite, 5 if suite == "random:1-2" else None)


def test_a_bad_missions_file_names_the_file_and_the_row(tmp_path):
    p = tmp_path / "m.toml"
    p.write_text('[[missions]]\nscenario = "paper"\n[[missions]]\nseed = 1\n')
    with pytest.raises(ValueError, match=r"m\.toml: missions\[1\]\.scenario"):
        ev.suite_missions(str(p))
    p.write_text("missions = 3")
    with pytest.raises(ValueError, match="m.toml"):
        ev.suite_missions(str(p))


def test_own_policy_object_against_bilevel_on_own_missions(tmp_path):
    suite = str(short_missions(tmp_path))
    out = tmp_path / "out"
    summary = ev.evaluate([Hover, "bilevel"], suite, None, out, workers=1)
    name = f"{__name__}:Hover"
    assert set(summary) >= {name, "bilevel"}
    lines = (out / "episodes.jsonl").read_text().splitlines()
    assert len(lines) == 6
    # a rerun reuses every episode, keyed by the policy's source file and the missions
    again = ev.evaluate([Hover, "bilevel"], suite, None, out, workers=1)
    assert json.dumps(again, sort_keys=True) == json.dumps(summary, sort_keys=True)  # NaN-safe
    assert len((out / "episodes.jsonl").read_text().splitlines()) == 6
    assert json.loads((out / "results.json").read_text())["episodes"] == 3


def test_module_callable_on_the_command_line(tmp_path):
    (tmp_path / "mypolicies.py").write_text(
        textwrap.dedent(
            """
            import numpy as np
            from uavspoof_env.policy import Policy

            class Hover(Policy):
                def act_array(self, obs):
                    return np.zeros((len(self.agents), 3))

            def not_a_policy(env):
                return 3
            """
        )
    )
    suite = str(short_missions(tmp_path, 1))
    cmd = [sys.executable, "-m", "uavspoof_env.cli", "evaluate", "--suite", suite, "--workers", "1"]
    run = subprocess.run([*cmd, "--policy", "mypolicies:Hover", "--out", "o"], cwd=tmp_path, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert "mypolicies:Hover" in run.stdout and "2 missions (3 UAVs: 1, 4 UAVs: 1)" in run.stdout
    bad = subprocess.run([*cmd, "--policy", "mypolicies:nope", "--out", "o2"], cwd=tmp_path, capture_output=True, text=True)
    assert bad.returncode != 0 and "mypolicies:nope" in bad.stderr and "Traceback" not in bad.stderr


def test_a_callable_that_is_not_a_policy_is_refused(tmp_path):
    with pytest.raises(TypeError, match="act"):
        ev._run(lambda env: 3, "x", 0, {"scenario": "paper", "overrides": {"max_steps": 5}, "seed": 0})
    with pytest.raises(TypeError, match="worker processes"):
        ev.policy_spec(lambda env: Hover(env))


def test_a_policy_without_a_source_file_is_never_reused(capsys):
    ns: dict = {}
    exec(compile("class Typed:\n    pass\n", "<stdin>", "exec"), ns)  # as code given on standard input
    cls = ns["Typed"]
    a, b = ev._source_hash(cls), ev._source_hash(cls)
    assert a != b and a.startswith("unkeyed-") and "flown again" in capsys.readouterr().out
    from uavspoof_env.harness.store import file_hash

    assert ev._source_hash(Hover) == file_hash(__file__)  # defined in a file: keyed by that file
