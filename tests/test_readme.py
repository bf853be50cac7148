"""The README as written: its two commands, every row of the entry-point tables (README and the
getting-started page) run in a fresh process exactly as the row writes it (its import, then its
call: so the ``"uavspoof_env:"`` ids must work in a process that never imported the package), with
no package of an extra the row does not name, and its result tables row for row as the committed
result files have them. Its Python blocks run in ``tests/test_docs.py``, with those of the
documentation pages."""

import importlib.util
import re
import shlex
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()
TABLES = {  # the pages whose entry-point table (the first | what | import | call | extra | table) lists calls
    "README.md": README,
    "docs/getting-started.md": (ROOT / "docs" / "getting-started.md").read_text(),
}
HEADER = "| what | import | call | extra |"
MAIN_JOB = "pip install -e . && uavspoof reproduce --out results"
TEST_COMMAND = 'pip install torch==2.13.0 && pip install -e ".[dev,clients]" torch==2.13.0 && python -m pytest -q'
EXTRAS = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
RUN_TIME_EXTRAS = ("train", "clients", "bench", "ray")  # the extras an environment route can need


def _modules(extra: str) -> set[str]:
    """The top-level modules an extra installs (its own requirements and the extras it includes)."""
    out = set()
    for req in EXTRAS[extra]:
        name = re.split(r"[\[<>=!~ ;]", req, maxsplit=1)[0]
        if name == "uavspoof-env":
            for inner in req.split("[", 1)[1].split("]", 1)[0].split(","):
                out |= _modules(inner.strip())
        else:
            out.add(name.replace("-", "_"))
    return out


def _rows(text: str) -> list[tuple[str, str, str, str]]:
    """``(what, import, call, extra)`` of each row of the page's entry-point table, code spans unwrapped."""
    table = text.split(HEADER, 1)[1].split("\n\n", 1)[0]
    out = []
    for row in table.splitlines()[2:]:
        what, imp, call, extra = (c.strip() for c in row.strip().strip("|").split("|"))
        out.append((what, imp.strip("`"), call.strip("`"), extra.strip("`")))
    return out


ROWS = sorted({row[1:]: row for text in TABLES.values() for row in _rows(text)}.values())  # each route once


def _run(code: str, blocked: set[str]) -> None:
    """``code`` in a fresh interpreter in which importing any of ``blocked`` fails, as if not installed."""
    block = "import sys\n" + "".join(f"sys.modules[{m!r}] = None\n" for m in sorted(blocked))
    res = subprocess.run([sys.executable, "-c", block + code], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert res.returncode == 0, res.stderr[-2000:]


def test_the_two_commands_are_as_ci_runs_them():
    for text in (README, TABLES["docs/getting-started.md"]):
        assert f"```bash\n{MAIN_JOB}\n```" in text
        assert f"```bash\n{TEST_COMMAND}\n```" in text


@pytest.mark.parametrize("page", sorted(TABLES))
def test_the_table_has_the_entry_points(page):
    rows = _rows(TABLES[page])
    calls = [call for _, _, call, _ in rows]
    assert len(rows) >= 8 and any(c.startswith("gymnasium.make_vec") for c in calls)
    assert any(c.startswith("uavspoof_env.gym_vector.") for c in calls) and any(c.startswith("pettingzoo.make") for c in calls)
    for what, imp, call, extra in rows:
        assert extra == "none" or set(extra.split(", ")) <= set(EXTRAS), f"{what}: unknown extra {extra!r}"
        first = call.split("(")[0].split(".")[0]
        assert call.startswith("uavspoof ") or re.search(rf"\b{first}\b", imp), f"{what}: the import does not bind {first}"
    # the routes through stable-baselines3 and SuperSuit name the extra that installs them
    for _, _, call, extra in rows:
        if call.startswith(("uavspoof_env.vector.", "uavspoof_env.learning_vector.", "ss.")):
            assert extra == "train"


@pytest.mark.parametrize("row", ROWS, ids=lambda r: r[0].split(":")[0])
def test_table_row_runs_as_written(row):
    """The import and the call of the row, then ``reset`` where the call built an env; the packages
    of every extra the row does not name are blocked, so "none" means the base install suffices."""
    _, imp, call, extra = row
    named = set() if extra == "none" else set(extra.split(", "))
    needed = set().union(*(_modules(e) for e in named)) if named else set()
    for module in sorted(needed):
        if importlib.util.find_spec(module) is None:
            pytest.skip(f"needs the {extra} extra ({module})")
    blocked = set().union(*(_modules(e) for e in RUN_TIME_EXTRAS)) - needed
    if call.startswith("uavspoof "):
        args = shlex.split(call)[1:]
        _run(f"from uavspoof_env.cli import main\nsys.exit(main({args!r}))\n", blocked)
        return
    # SuperSuit's SB3 wrapper cannot take a seed (docs/integrations.md)
    _run(f"{imp}\nenv = {call}\nif hasattr(env, 'reset'):\n    env.reset()\n", blocked)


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
        "reference/detection/detection.md",
        "reference/detection/detection.md",
        "benchmarks/results/multi_spoofer.md",
        "benchmarks/results/multi_spoofer_ramps.md",
        "benchmarks/results/multi_spoofer_moving.md",
        "benchmarks/results/localisation.md",
        "benchmarks/results/throughput.md",
    ]


@pytest.mark.parametrize("source,table", _result_tables(), ids=lambda v: v if isinstance(v, str) else "")
def test_readme_result_table_is_the_committed_one(source, table):
    """Every line of the README's table (header and rows) is a line of the committed result file,
    each a line of its own and in the file's order (a table may leave rows out, never repeat or
    reorder them): numbers copied, not retyped, and the latest run's."""
    lines = (ROOT / source).read_text().splitlines()
    missing = [row for row in table if row not in lines]
    assert not missing, f"rows not in {source} (rerun or copy again): {missing}"
    at = -1
    for row in table:  # the next line of the file that is this row, after the previous row's
        nxt = next((n for n in range(at + 1, len(lines)) if lines[n] == row), None)
        assert nxt is not None, f"{source}: row repeated or out of the file's order (copy again): {row}"
        at = nxt
    assert len(table) >= 4
