"""The README's Python entry points work as written, each in a fresh process (issue 10): the
Quickstart block, and every call in the "Other entry points" table with only the import its
first name needs (so the ``"uavspoof_env:"`` ids must work in a process that never imported the
package)."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

README = (Path(__file__).resolve().parent.parent / "README.md").read_text()
IMPORTS = {  # the import a reader adds for the first name of a table entry
    "uav_spoof_v0": "from uavspoof_env import uav_spoof_v0",
    "pettingzoo": "import pettingzoo, uavspoof_env",  # the registry id exists once the package is imported
    "gymnasium": "import gymnasium",
    "uavspoof_env": "import uavspoof_env",
    "ss": "import supersuit as ss\nfrom uavspoof_env import uav_spoof_v0",
}


def _table_calls() -> list[str]:
    table = README.split("Other entry points:", 1)[1].split("\n## ", 1)[0]
    calls = []
    for row in table.splitlines()[2:]:
        cells = row.split("|")
        if len(cells) > 2:
            m = re.match(r"\s*`([A-Za-z_][\w.]*\(.*?\))`", cells[2])
            if m and "(...)" not in m.group(1):
                calls.append(m.group(1))
    return calls


def _run(code: str) -> None:
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]


def test_the_table_has_the_entry_points():
    calls = _table_calls()
    assert len(calls) >= 6 and any(c.startswith("gymnasium.make_vec") for c in calls)


@pytest.mark.parametrize("call", _table_calls())
def test_table_entry_point_builds_and_resets(call):
    first = call.split(".")[0].split("(")[0]
    if first == "ss":
        pytest.importorskip("supersuit")
    if call.startswith("uavspoof_env.vector."):
        pytest.importorskip("stable_baselines3")
    _run(f"{IMPORTS[first]}\nenv = {call}\nenv.reset()\n")  # SuperSuit's SB3 wrapper cannot take a seed (README)


def test_quickstart_runs():
    block = README.split("## Quickstart", 1)[1].split("```python\n", 1)[1].split("```", 1)[0]
    _run(block)
