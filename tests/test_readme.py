"""The README as written: its two commands, every call of the entry-point tables (README and the
getting-started page) run in a fresh process with only the import its first name needs (so the
``"uavspoof_env:"`` ids must work in a process that never imported the package), and its result
tables row for row as the committed result files have them. Its Python blocks run in
``tests/test_docs.py``, with those of the documentation pages."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()
TABLES = {  # the pages whose entry-point table (the first | what | how | table) lists calls
    "README.md": README,
    "docs/getting-started.md": (ROOT / "docs" / "getting-started.md").read_text(),
}
IMPORTS = {  # the import a reader adds for the first name of a table entry
    "uav_spoof_v0": "from uavspoof_env import uav_spoof_v0",
    "uav_spoof_v1": "from uavspoof_env import uav_spoof_v1",
    "pettingzoo": "import pettingzoo, uavspoof_env",  # the registry id exists once the package is imported
    "gymnasium": "import gymnasium",
    "uavspoof_env": "import uavspoof_env",
    "ss": "import supersuit as ss\nfrom uavspoof_env import uav_spoof_v0",
}
MAIN_JOB = "pip install -e . && uavspoof reproduce --out results"
TEST_COMMAND = 'pip install torch==2.13.0 && pip install -e ".[dev,clients]" torch==2.13.0 && python -m pytest -q'


def _table_calls(text: str) -> list[str]:
    table = text.split("| what | how |", 1)[1].split("\n\n", 1)[0]
    calls = []
    for row in table.splitlines()[1:]:
        cells = row.split("|")
        if len(cells) > 2:
            m = re.match(r"\s*`([A-Za-z_][\w.]*\(.*?\))`", cells[2])
            if m and "(...)" not in m.group(1):
                calls.append(m.group(1))
    return calls


CALLS = sorted({c for text in TABLES.values() for c in _table_calls(text)})


def _run(code: str) -> None:
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert res.returncode == 0, res.stderr[-2000:]


def test_the_two_commands_are_as_ci_runs_them():
    for text in (README, TABLES["docs/getting-started.md"]):
        assert f"```bash\n{MAIN_JOB}\n```" in text
        assert f"```bash\n{TEST_COMMAND}\n```" in text


@pytest.mark.parametrize("page", sorted(TABLES))
def test_the_table_has_the_entry_points(page):
    calls = _table_calls(TABLES[page])
    assert len(calls) >= 8 and any(c.startswith("gymnasium.make_vec") for c in calls)
    assert any(c.startswith("uavspoof_env.gym_vector.") for c in calls) and any(c.startswith("pettingzoo.make") for c in calls)


@pytest.mark.parametrize("call", CALLS)
def test_table_entry_point_builds_and_resets(call):
    first = call.split(".")[0].split("(")[0]
    if first == "ss":
        pytest.importorskip("supersuit")
    if call.startswith(("uavspoof_env.vector.", "uavspoof_env.learning_vector.")):
        pytest.importorskip("stable_baselines3")
    _run(f"{IMPORTS[first]}\nenv = {call}\nenv.reset()\n")  # SuperSuit's SB3 wrapper cannot take a seed (docs/integrations.md)


def _result_tables() -> list[tuple[str, list[str]]]:
    """``(committed file, table lines)`` for each table of the README's Results section: the file is
    the last ``.md`` path in backticks before the table."""
    section = README.split("\n## Results\n", 1)[1].split("\n## ", 1)[0]
    out, source, table = [], None, []
    for line in section.splitlines() + [""]:
        if line.startswith("|"):
            table.append(line)
            continue
        if table:
            out.append((source, table))
            table = []
        paths = re.findall(r"`((?:reference|benchmarks)/[\w/.-]+\.md)`", line)
        if paths:
            source = paths[-1]
    return out


def test_the_results_section_has_its_tables():
    assert [src for src, _ in _result_tables()] == [
        "reference/reproduce/metrics.md",
        "reference/learning/heldout/results.md",
        "reference/learning/seeds.md",
        "benchmarks/results/throughput.md",
    ]


@pytest.mark.parametrize("source,table", _result_tables(), ids=lambda v: v if isinstance(v, str) else "")
def test_readme_result_table_is_the_committed_one(source, table):
    """Every line of the README's table (header and rows) is a line of the committed result file:
    numbers copied, not retyped, and the latest run's."""
    lines = set((ROOT / source).read_text().splitlines())
    missing = [row for row in table if row not in lines]
    assert not missing, f"rows not in {source} (rerun or copy again): {missing}"
    assert len(table) >= 4
