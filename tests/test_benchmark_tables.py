"""Each benchmark table has one renderer: the script's ``render(data)``, which makes
``benchmarks/results/NAME.md`` from ``NAME.json``. The committed ``.md`` files are exactly what
their JSON renders to (a hand edit or a stale file fails), and the docs pages include those files
rather than rendering the tables again in the docs extension.

The rendering runs in a fresh process (``python benchmarks/_results.py --check``): the scripts set
thread variables and import test harnesses at import time, which must not leak into this one."""

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"
DOCS = ROOT / "docs"
EXTENSION = DOCS / "_ext" / "uavspoof_docs.py"
INCLUDE = re.compile(r"^```\{include\}\s+(\S+)\s*$", re.M)

# the sections the docs pages show, in their order on the page
PAGES = {
    "performance.md": (
        "throughput",
        "roofline",
        "kernel_profile",
        "threads",
        "team_size",
        "startup",
        "esc_speed",
        "moving_spoofer",
        "multi_spoofer",
        "localisation",
        "spoofer_scaling",
        "ranging_cost",
        "large_teams",
        "train_throughput",
        "ray_scaling",
        "evaluate_speed",
    ),
    "reliability.md": ("fuzz", "fuzz_settings", "soak"),
}


def _included(page: str) -> list[str]:
    """The ``NAME`` of every ``benchmarks/results/NAME.md`` that ``docs/<page>`` includes, in order."""
    targets = INCLUDE.findall((DOCS / page).read_text())
    return [Path(t).stem for t in targets if (DOCS / t).resolve().parent == RESULTS]


def test_every_result_file_is_what_its_json_renders_to():
    res = subprocess.run(
        [sys.executable, "-W", "ignore", "benchmarks/_results.py", "--check"],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
    )
    report = res.stdout + res.stderr[-3000:]
    assert res.returncode == 0, f"re-render with `python benchmarks/_results.py --render`:\n{report}"
    checked = {line.split(":", 1)[0] for line in res.stdout.splitlines() if line.endswith(": current")}
    assert checked == {p.stem for p in RESULTS.glob("*.json")}, report  # every result file has its renderer


def test_every_result_json_has_its_md():
    missing = [p.name for p in RESULTS.glob("*.json") if not p.with_suffix(".md").exists()]
    assert not missing


def test_the_docs_pages_include_the_rendered_files():
    for page, names in PAGES.items():
        assert _included(page) == list(names), page
        assert "_generated/" not in (DOCS / page).read_text(), f"docs/{page} includes a generated benchmark table"


def test_the_rendered_files_fit_any_page():
    """No heading (each page that includes a file puts it under a heading of its own, at its own
    level), and nothing cited outside the repository."""
    for path in sorted(RESULTS.glob("*.md")):
        text = path.read_text()
        assert not re.search(r"^#", text, re.M), f"{path.name}: a heading"
        assert not re.search(r"/work/|/tmp/|/home/", text), f"{path.name}: a path outside the repository"


def test_the_docs_extension_renders_no_benchmark_table():
    src = EXTENSION.read_text()
    assert '"benchmarks"' not in src and "benchmarks/results/*.json" not in src
    assert not re.search(r"^def _(throughput|threads|team_size|startup|esc_speed|fuzz|soak|large_teams)\b", src, re.M)
    assert not re.search(r"^PAGES\b", src, re.M)
