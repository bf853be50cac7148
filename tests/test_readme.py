"""The README as written: a landing page of at most 200 lines with a picture of a mission, its two
commands (the same on the getting-started page, which agrees with it on the Python version and the
main job's times), every row of the entry-point tables (README and the getting-started page) run in
a fresh process exactly as the row writes it (its import, then its call: so the ``"uavspoof_env:"``
ids must work in a process that never imported the package), with no package of an extra the row
does not name, and every number of its headline table read from the committed result file the row
cites. Its Python blocks run in ``tests/test_docs.py``, with those of the documentation pages."""

import functools
import importlib.util
import json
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
    assert any(c.startswith("uavspoof_env.views.gymnasium_vector.") for c in calls) and any(
        c.startswith("pettingzoo.make") for c in calls
    )
    for what, imp, call, extra in rows:
        assert extra == "none" or set(extra.split(", ")) <= set(EXTRAS), f"{what}: unknown extra {extra!r}"
        first = call.split("(")[0].split(".")[0]
        assert call.startswith("uavspoof ") or re.search(rf"\b{first}\b", imp), f"{what}: the import does not bind {first}"
    # the routes through stable-baselines3 and SuperSuit name the extra that installs them
    for _, _, call, extra in rows:
        if call.startswith(("uavspoof_env.views.sb3_vector.", "uavspoof_env.learning.sb3_vector.", "ss.")):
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


def test_the_readme_is_a_landing_page():
    """At most 200 lines, and a picture of a mission (a committed figure) before the two commands."""
    assert len(README.splitlines()) <= 200, f"README.md has {len(README.splitlines())} lines"
    pictures = re.findall(r"!\[[^\]]*\]\(([^)\s]+)\)", README)
    assert pictures, "README.md shows no picture"
    for picture in pictures:
        path = ROOT / picture
        assert path.is_file() and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", f"{picture}: no PNG file"
    assert README.index(pictures[0]) < README.index(MAIN_JOB)


def _main_job_paragraph(text: str) -> str:
    """The paragraph that introduces the main job's command."""
    return text.split(f"```bash\n{MAIN_JOB}\n```", 1)[0].rsplit("**Main job**", 1)[1]


def test_readme_and_getting_started_agree_on_python_and_times():
    """The same Python version, pyproject's minimum, and the same main-job times on both pages."""
    minimum = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["requires-python"]
    assert minimum.startswith(">=")
    for text in TABLES.values():
        versions = set(re.findall(r"Python (3\.\d+)", text))
        assert versions == {minimum[2:]}, versions
    times = [re.findall(r"\b\d+-\d+ s\b", _main_job_paragraph(text)) for text in TABLES.values()]
    assert times[0] and times[0] == times[1], times
    assert all("2-core" in _main_job_paragraph(text) for text in TABLES.values())  # the machine, with the times


# --- the headline table ------------------------------------------------------------------------

HEADLINE = "| result | measured | from | more |"
NUMBER = re.compile(r"(?<![\w.])\d+(?:\.\d+)?")  # 0.90, 194, 10.64 (in 10.64x); not the 4 of v4


@functools.cache
def _load(rel: str) -> dict | list:
    return json.loads((ROOT / rel).read_text())


def _reproduction(text: str):
    rows = _load("reference/reproduce/metrics.json")["summary"]["rows"]
    radii = sorted({r["r_effect"] for r in rows})
    (seeds,) = {r["episodes"] for r in rows}

    def total(policy: str, key: str) -> int:
        return sum(r[key] for r in rows if r["policy"] == policy)

    bilevel = [r for r in rows if r["policy"] == "bilevel"]
    numbers = [radii[0], radii[-1], seeds]
    numbers += [total("bilevel", "in_time_no_reentry"), total("bilevel", "attacked_uavs")]
    numbers += [max(r["spread_s_max"] for r in bilevel)]
    numbers += [total("pd_only", "in_time_no_reentry"), total("pd_only", "attacked_uavs")]
    claims = {"every bilevel UAV arrives": total("bilevel", "all_arrived") == total("bilevel", "episodes")}
    return numbers, claims


def _learned(text: str):
    seeds = _load("reference/learning/seeds.json")
    best = max(seeds, key=lambda row: seeds[row]["heldout"]["iqm"])
    held, hard = seeds[best]["heldout"], seeds[best]["hard"]
    numbers = [len(held["per_seed"]), held["iqm"], held["bilevel"], hard["iqm"], hard["bilevel"]]
    return numbers, {f"it names the best row on the held-out suite, `{best}`": f"`{best}`" in text}


def _aims(text: str):
    aims = _load("reference/learning/aim.json")
    (needed,) = {a["aim"]["seeds_needed"] for a in aims}
    (per_row,) = {len(a["seeds"]) for a in aims}
    numbers = [needed, per_row, sum(a["reached"] for a in aims), len(aims)]
    numbers += [sum(a["seeds_passing"] for a in aims), sum(len(a["seeds"]) for a in aims)]
    return numbers, {}


def _detection(text: str):
    d = _load("reference/detection/detection.json")
    fa = d["false_alarms"]
    onsets = fa["onsets"]
    numbers = [d["meta"]["alpha"], fa["episodes"], onsets["per_uav_hour"], *onsets["per_uav_hour_bootstrap"]]
    numbers += [100 * fa["passes_with_false_alarm_inside_share"]]
    team = d["false_alarms_team"]["onsets"]
    numbers += [team["per_uav_hour"], *team["per_uav_hour_bootstrap"]]
    return numbers, {}


def _several_spoofers(text: str):
    rows = _load("benchmarks/results/multi_spoofer.json")["rows"]

    def row(escape: str, spoofers: int) -> dict:
        (r,) = [r for r in rows if r["escape"] == escape and r["spoofers"] == spoofers and r["esc_margin_m"] == 10]
        return r

    (missions,) = {r["missions"] for r in rows}
    numbers = [missions]
    for n in (2, 3):
        numbers += [row("auto", n)["escape_rate"], row("auto", n)["detected"], n]
    numbers += [row("paper", 2)["escape_rate"], row("paper", 3)["escape_rate"]]
    return numbers, {}


def _throughput(text: str):
    t = _load("benchmarks/results/throughput.json")
    r = t["results"]
    agents = int(t["meta"]["agents"].split()[0])  # the agents of a world: "3 (ring rows: their team size)"
    numbers = [t["meta"]["cpu_count"], r["parallel"]["ours_ratio_median"], r["vector_1024"]["ours_ratio_median"]]
    numbers += [1024, agents * r["vector_1024"]["ours_median"] / 1e6, r["vector_8192"]["ours_ratio_median"], 8192]
    return numbers, {"both world counts were measured": {1024, 8192} <= set(t["meta"]["counts"])}


HEADLINE_ROWS = {  # the row's bold label: (the committed file it cites, its numbers and claims from that file)
    "Reproduction": ("reference/reproduce/metrics.json", _reproduction),
    "Learned policies": ("reference/learning/seeds.json", _learned),
    "Aims": ("reference/learning/aim.json", _aims),
    "Detection": ("reference/detection/detection.json", _detection),
    "Several spoofers": ("benchmarks/results/multi_spoofer.json", _several_spoofers),
    "Throughput": ("benchmarks/results/throughput.json", _throughput),
}


def _headline_rows(text: str) -> list[list[str]]:
    table = text.split(HEADLINE, 1)[1].split("\n\n", 1)[0]
    return [[c.strip() for c in row.strip().strip("|").split("|")] for row in table.strip().splitlines()[1:]]


def _shown_matches(shown: str, value: float) -> bool:
    """``shown`` is ``value`` rounded to the digits it shows (194 for 194.40, 0.90 for 0.9)."""
    decimals = len(shown.partition(".")[2])
    return abs(float(shown) - value) <= 0.5 * 10**-decimals + 1e-9


def _headline_mismatches(text: str) -> list[str]:
    """What in the headline table of ``text`` disagrees with the committed files its rows cite."""
    bad = []
    rows = _headline_rows(text)
    labels = [re.match(r"\*\*([^*]+)\*\*", row[0]).group(1) if row[0].startswith("**") else row[0] for row in rows]
    if sorted(labels) != sorted(HEADLINE_ROWS):
        bad.append(f"rows {labels}, checked rows {sorted(HEADLINE_ROWS)}")
    for label, row in zip(labels, rows):
        if label not in HEADLINE_ROWS:
            continue
        source, expected = HEADLINE_ROWS[label]
        cited = re.findall(r"`((?:reference|benchmarks/results)/[\w/.-]+\.(?:md|json))`", row[2])
        if cited != [source] or f"]({source})" not in row[2]:
            bad.append(f"{label}: cites {cited}, not a link to {source}")
        text_of_row = " ".join(row[:2])
        shown = NUMBER.findall(text_of_row)
        numbers, claims = expected(text_of_row)
        if len(shown) != len(numbers) or not all(_shown_matches(s, v) for s, v in zip(shown, numbers)):
            bad.append(f"{label}: shows {shown}, {source} has {[round(v, 4) for v in numbers]}")
        bad += [f"{label}: {claim}: no" for claim, holds in claims.items() if not holds]
        if not re.search(r"\]\(docs/[\w-]+\.md(#[\w-]+)?\)", row[3]):
            bad.append(f"{label}: links to no docs page")
    return bad


def test_headline_numbers_are_the_committed_ones():
    """Every number of the headline table is its cited file's, rounded as shown: rerun a command
    and the table stays right unless a headline number moves; retype one and this fails."""
    assert not _headline_mismatches(README), _headline_mismatches(README)


def test_a_retyped_headline_number_fails():
    """The check above can fail: each number of the table, moved by two in its last digit, or a
    row left out, is caught."""
    table = README.split(HEADLINE, 1)[1].split("\n\n", 1)[0]
    rows = table.strip().splitlines()[2:]
    moved = 0
    for row in rows:
        cells = row.split("|")
        checked = "|".join(cells[:3])  # the leading empty cell, result, measured
        for m in NUMBER.finditer(checked):
            digits = m.group()
            decimals = len(digits.partition(".")[2])
            other = f"{float(digits) + 2 * 10**-decimals:.{decimals}f}"
            retyped = row[: m.start()] + other + row[m.end() :]
            assert _headline_mismatches(README.replace(row, retyped, 1)), f"{digits} -> {other} not caught in {row[:40]}"
            moved += 1
        assert _headline_mismatches(README.replace(row + "\n", "", 1)), "a missing row not caught"
    assert moved >= 20
