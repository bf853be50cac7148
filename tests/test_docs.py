"""The documentation holds together without a network: relative links and heading anchors of the
README and of every ``docs/*.md`` page resolve (the pages' generated parts included), every
page and anchor that the code cites (``docs/decisions.md#gain-and-d``) exists, every Python block runs as written, the
pages cite nothing outside the repository, and the site builds with warnings as errors.

A Python block that cannot run on its own is preceded by ``<!-- skip-test: why -->``."""

import functools
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
PAGES = [ROOT / "README.md"] + sorted(DOCS.glob("*.md"))
DECISION_ANCHORS = (  # the code cites the decisions by these; they must not move
    "spoofer-list",
    "estimated-location",
    "gain-and-d",
    "pd-gains",
    "detector-innovation",
    "escape-time",
    "communication-graph",
    "esc-weights",
    "after-the-escape",
    "attacker-knowledge",
    "gps-trust-in-a-known-zone",
    "solver-failures",
    "clipped-s-and-applied-acceleration",
    "target-velocity-at-the-goal",
    "late-detections",
    "moving-spoofer",
    "bias-laws",
    "team-monitor-statistic",
    "team-monitor-threshold",
    "isolation-by-ranging",
    "gps-re-acquisition",
)
FENCE = re.compile(r"^(```+|~~~+)")
INCLUDE = re.compile(r"^```\{include\}\s+(\S+)\s*$")
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")
SKIP = "<!-- skip-test:"


def _rel(path: Path) -> str:
    return str(path.relative_to(ROOT))


# --- reading Markdown --------------------------------------------------------------------------


@functools.cache
def _generated() -> dict[str, str]:
    """The fragments the docs extension writes to docs/_generated/ at build time."""
    pytest.importorskip("sphinx")
    sys.path.insert(0, str(DOCS / "_ext"))
    try:
        import uavspoof_docs
    finally:
        sys.path.remove(str(DOCS / "_ext"))
    return uavspoof_docs.fragments()


def _expanded(page: Path) -> list[str]:
    """The page's lines with each ``{include}`` replaced by the included text (generated or committed)."""
    out = []
    lines = page.read_text().splitlines()
    i = 0
    while i < len(lines):
        m = INCLUDE.match(lines[i])
        if m:
            target = m.group(1)
            if target.startswith("_generated/"):
                text = _generated()[target.removeprefix("_generated/")]
            else:
                text = (page.parent / target).read_text()
            out += text.splitlines()
            i += 2  # the closing fence
            continue
        out.append(lines[i])
        i += 1
    return out


def _prose(lines: list[str]) -> list[str]:
    """The lines outside fenced code blocks (a ``# comment`` in a bash block is no heading)."""
    out, fence = [], None
    for line in lines:
        m = FENCE.match(line)
        if fence is None and m:
            fence = m.group(1)
            continue
        if fence is not None:
            if line.startswith(fence) and line.strip() == fence:
                fence = None
            continue
        out.append(line)
    return out


def slug(title: str) -> str:
    """GitHub's heading slug, as MyST computes it (``myst_parser.slugs.github_slugify`` over the
    heading's text and inline code, markup removed)."""
    title = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", title)  # a link counts by its text
    title = title.replace("`", "").replace("*", "")
    return re.sub(r"[^\w\u4e00-\u9fff\- ]", "", title.lower().replace(" ", "-"))


@functools.cache
def anchors(page: Path) -> frozenset[str]:
    found: set[str] = set()
    for line in _prose(_expanded(page)):
        m = re.match(r"^(#{1,6})\s+(.*?)\s*#*\s*$", line)
        if m:
            base = s = slug(m.group(2))
            n = 0
            while s in found:  # a repeated heading gets -1, -2, ...
                n += 1
                s = f"{base}-{n}"
            found.add(s)
    return frozenset(found)


def _links(page: Path) -> list[str]:
    out = []
    for line in _prose(_expanded(page)):
        line = re.sub(r"`[^`]*`", "", line)  # no links inside inline code
        out += LINK.findall(line)
    return out


# --- links -------------------------------------------------------------------------------------


@pytest.mark.parametrize("page", PAGES, ids=_rel)
def test_relative_links_and_anchors_resolve(page):
    bad = []
    for target in _links(page):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target):  # https:, mailto: ... not checked (no network)
            continue
        path, _, anchor = target.partition("#")
        file = (page.parent / path).resolve() if path else page
        if not file.exists():
            bad.append(f"{target}: no file {file}")
        elif anchor and file.suffix == ".md" and anchor not in anchors(file):
            bad.append(f"{target}: no heading with the slug {anchor!r} in {_rel(file)}")
    assert not bad, f"{_rel(page)}:\n" + "\n".join(bad)


def test_the_decisions_have_their_anchors():
    missing = [a for a in DECISION_ANCHORS if a not in anchors(DOCS / "decisions.md")]
    assert not missing
    body = (DOCS / "decisions.md").read_text()
    numbers = [int(n) for n in re.findall(r"^\*\*Decision (\d+)\.\*\*", body, flags=re.M)]
    assert numbers == list(range(1, len(DECISION_ANCHORS) + 1))  # one numbering, in order


def _code_files():
    skip = {".venv", ".venv-ci", ".venv-ci-ray", ".venv-ray", "_build", ".git"}
    for path in ROOT.rglob("*.py"):
        if not skip.intersection(path.relative_to(ROOT).parts):
            yield path


def test_pages_and_anchors_cited_in_the_code_exist():
    """``docs/decisions.md#gain-and-d`` (or any ``docs/<page>.md#<anchor>``) in a .py file names a
    page and a heading that exist."""
    bad = []
    for path in _code_files():
        for page, anchor in re.findall(r"\bdocs/([\w-]+\.md)(?:#([\w-]+))?", path.read_text(errors="replace")):
            target = DOCS / page
            if not target.exists():
                bad.append(f"{_rel(path)}: docs/{page} does not exist")
            elif anchor and anchor not in anchors(target):
                bad.append(f"{_rel(path)}: docs/{page}#{anchor} is no heading of docs/{page}")
    assert not bad, bad


def test_slugs_follow_myst():
    github_slugify = pytest.importorskip("myst_parser.slugs").github_slugify
    for title in ("Gain and D", "Numbers that differ from the paper, and why", "Environment card: `uav_spoof_v0`"):
        assert slug(title) == github_slugify(title.replace("`", ""))
    assert slug("Gain and D") == "gain-and-d"


def test_the_pages_cite_nothing_outside_the_repository():
    texts = {_rel(p): p.read_text() for p in PAGES}
    texts |= {f"docs/_generated/{k}": v for k, v in _generated().items() if k != "api.md"}  # api.md: the code's docstrings
    pattern = re.compile(r"(?i:\bissues? #?\d|\bsessions?\b)|\bSPEC\b|/work/|/tmp/")
    bad = {name: pattern.findall(text) for name, text in texts.items() if pattern.search(text)}
    assert not bad, bad


# --- Python blocks -----------------------------------------------------------------------------


def _python_blocks() -> list[tuple[str, str]]:
    """``(where, code)`` of every ```python block of the README and the pages, each once."""
    seen, out = set(), []
    for page in PAGES:
        lines = page.read_text().splitlines()
        for i, line in enumerate(lines):
            if line.strip() != "```python":
                continue
            before = [x for x in lines[:i] if x.strip()]
            if before and before[-1].startswith(SKIP):
                continue
            end = lines.index("```", i + 1)
            code = "\n".join(lines[i + 1 : end]) + "\n"
            if code not in seen:
                seen.add(code)
                out.append((f"{_rel(page)}:{i + 1}", code))
    return out


def test_the_pages_have_python_blocks():
    where = [w for w, _ in _python_blocks()]
    assert any(w.startswith("README.md:") for w in where) and any(w.startswith("docs/getting-started.md:") for w in where)
    skipped = sum(line.startswith(SKIP) for p in PAGES for line in p.read_text().splitlines())
    assert skipped <= 3  # skipping is the exception


@pytest.mark.parametrize("where,code", _python_blocks(), ids=lambda v: v if ":" in v and "\n" not in v else "")
def test_python_block_runs(where, code):
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert res.returncode == 0, f"{where}:\n{res.stderr[-3000:]}"


# --- the site ----------------------------------------------------------------------------------


def test_the_site_builds_without_warnings(tmp_path):
    """The CI command, ``sphinx-build -W --keep-going -n -b html docs docs/_build/html``, into a
    temporary folder (about 15 s on 2 cores): warnings are errors, every reference is checked."""
    pytest.importorskip("sphinx")
    pytest.importorskip("myst_parser")
    pytest.importorskip("furo")
    cmd = [
        sys.executable,
        "-m",
        "sphinx",
        "-W",
        "--keep-going",
        "-n",
        "-q",
        "-b",
        "html",
        "-d",
        str(tmp_path / "doctrees"),
        "docs",
        str(tmp_path / "html"),
    ]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert res.returncode == 0, res.stderr[-5000:]
    html = (tmp_path / "html" / "decisions.html").read_text()
    assert all(f'id="{a}"' in html for a in DECISION_ANCHORS)
