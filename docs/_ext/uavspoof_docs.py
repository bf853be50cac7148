"""Sphinx extension: the pages' generated parts, written before the sources are read.

On ``builder-inited`` it writes Markdown fragments to ``docs/_generated/`` (not committed), which
the pages pull in with MyST's ``{include}`` directive:

- ``observation.md``: the observation table of the environment card, from
  :data:`uavspoof_env.sim.observation.FIELDS` (:func:`uavspoof_env.sim.observation.markdown_table`), and
  the ``obs_dim`` formula counted from the same fields;
- ``settings.md``: the settings table, from :func:`uavspoof_env.config.settings_markdown`;
- ``reproduction.md``, ``evaluation.md``, ``evaluation_hard.md`` and ``seeds.md``: the committed
  result tables of ``reference/reproduce/metrics.md`` and of ``reference/learning/`` (the held-out
  suite, its hard tier, the table over seeds);
- ``api.md``: an ``automodule`` directive for every public module of ``uavspoof_env``,
  one group per part, found by walking the packages (so a new or moved module is
  documented without editing the page);
- ``training_times.md``: the budgets and wall times of the reference learning runs.

The benchmark tables are not made here: each benchmark script renders its own
``benchmarks/results/NAME.md`` from its results, and the docs pages include those files as they are.

A missing generator or result file is a build error naming what is missing.
"""

from __future__ import annotations

import logging
import re
from pathlib import Path

from sphinx.errors import ExtensionError
from sphinx.util import logging as sphinx_logging

DOCS = Path(__file__).resolve().parent.parent
ROOT = DOCS.parent
OUT = DOCS / "_generated"

# the environment cites the decisions by their number; the page's anchors, in the same order
DECISIONS = (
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
    "spoofer-list",
    "estimated-location",
    "team-monitor-statistic",
    "team-monitor-threshold",
    "isolation-by-ranging",
    "gps-re-acquisition",
)


# --- the environment card ----------------------------------------------------------------------


def _decision_links(text: str) -> str:
    """A decision cited in a description (``docs/decisions.md#<anchor>``, or by its number) -> a
    link to it on the decisions page."""

    def by_anchor(m: re.Match) -> str:
        anchor = m.group(1)
        if anchor not in DECISIONS:
            raise ExtensionError(f"docs/_ext/uavspoof_docs.py: the code cites docs/decisions.md#{anchor}, which is no decision")
        return f"[decision {DECISIONS.index(anchor) + 1}](decisions.md#{anchor})"

    text = re.sub(r"docs/decisions\.md#([\w-]+)", by_anchor, text)
    return re.sub(
        r"(?:SPEC )?decision (\d+)\b(?!\])",
        lambda m: f"[decision {m.group(1)}](decisions.md#{DECISIONS[int(m.group(1)) - 1]})",
        text,
    )


def observation_fragment() -> str:
    from uavspoof_env.sim import observation

    fixed = sum(size for _, size, _ in observation.FIELDS if isinstance(size, int))
    per_slot = sum(1 for _, size, _ in observation.FIELDS if size == "M")
    n3 = observation.obs_dim(3)
    assert n3 == fixed + per_slot * 2, (n3, fixed, per_slot)
    assert observation.obs_dim(3, None, 3) == n3 + 8
    ranging_fixed = sum(size for _, size, _ in observation.RANGING_FIELDS if isinstance(size, int))
    ranging_per_slot = sum({"M": 1, "2M": 2}.get(size, 0) for _, size, _ in observation.RANGING_FIELDS)
    assert observation.obs_dim(3, None, 1, True) == n3 + ranging_fixed + 2 * ranging_per_slot
    table = observation.markdown_table(3, ranging=True).splitlines()
    ranging_rows = "\n".join(table[:2] + table[2 + len(observation.FIELDS) :])
    return (
        f"`obs_dim = {fixed} + {per_slot} M + 4 (K - 1)`, where `M` is the communication graph's maximum degree: "
        f"`N - 1` on the complete graph (the paper's), so {n3} for `N = 3`; 2 on a ring of any size, "
        f"so {fixed + per_slot * 2} there; and `K` the zone slots, 1 with the paper's one spoofer. The indices "
        "below are those of the complete graph of `N = 3` and one spoofer; each neighbour block has `M` "
        "entries.\n\n" + _decision_links(observation.markdown_table(3)) + "\n\n"
        f"With `ranging=True` ([inter-UAV ranging](#inter-uav-ranging)) the ranging fields follow, "
        f"`{ranging_fixed} + {ranging_per_slot} M` more, so {observation.obs_dim(3, None, 1, True)} for `N = 3` on the "
        f"complete graph, and with `team_monitor=True` the team monitor's {len(observation.TEAM_FIELDS)} after them "
        f"({observation.obs_dim(3, None, 1, True, True)}):\n\n" + ranging_rows + "\n"
    )


def settings_fragment() -> str:
    from uavspoof_env import config

    make = getattr(config, "settings_markdown", None)
    if make is None:
        raise ExtensionError(
            "docs/_ext/uavspoof_docs.py: uavspoof_env.config.settings_markdown() does not exist; the "
            "environment page's settings table is generated by it (a Markdown table of every "
            "ScenarioConfig setting)"
        )
    return _decision_links(make()) + "\n"


# --- committed results ---------------------------------------------------------------------------

COMMITTED = {
    "reproduction.md": "reference/reproduce/metrics.md",
    "evaluation.md": "reference/learning/heldout/results.md",
    "evaluation_hard.md": "reference/learning/hard/results.md",
    "seeds.md": "reference/learning/seeds.md",
}


def committed_fragment(relpath: str) -> str:
    """A committed result table as its command wrote it, with a blank line after the table (the
    commands write their note on the line after it, which Markdown would read as one more row)."""
    path = ROOT / relpath
    if not path.exists():
        raise ExtensionError(f"docs/_ext/uavspoof_docs.py: {relpath} is missing (a committed result)")
    out: list[str] = []
    for line in path.read_text().splitlines():
        if out and out[-1].startswith("|") and line.strip() and not line.startswith("|"):
            out.append("")
        out.append(line)
    return "\n".join(out) + "\n"


# --- the API reference -------------------------------------------------------------------------

_UPPER = ("uavspoof_env.baselines", "uavspoof_env.harness", "uavspoof_env.benchmarks", "uavspoof_env.agents")
API_GROUPS = (
    ("The environment", "uavspoof_env", ("uavspoof_env.core", *_UPPER)),
    ("The paper's math", "uavspoof_env.core", ()),
    ("Scripted policies", "uavspoof_env.baselines", ()),
    ("The experiment harness", "uavspoof_env.harness", ()),
    ("The detection benchmark", "uavspoof_env.benchmarks", ()),
    ("Learned policies", "uavspoof_env.agents", ()),
)


def _modules(package: str, skip: tuple[str, ...]) -> list[tuple[str, bool]]:
    """``(name, is_package)`` of ``package`` and its public modules, sorted by name."""
    import importlib
    import pkgutil

    pkg = importlib.import_module(package)
    names = [(package, True)]
    for info in pkgutil.walk_packages(pkg.__path__, prefix=package + "."):
        parts = info.name.split(".")
        if any(p.startswith("_") for p in parts) or info.name.startswith(skip):
            continue
        names.append((info.name, info.ispkg))
    return sorted(names)


def api_fragment() -> str:
    out = []
    for title, package, skip in API_GROUPS:
        out.append(f"## {title}: `{package}`\n")
        for name, is_package in _modules(package, skip):
            # a package documents what it defines itself; what its __all__ re-exports is documented
            # where it is defined (once, so no duplicate object descriptions)
            option = "\n   :ignore-module-all:" if is_package else ""
            out.append(f"### `{name}`\n\n```{{eval-rst}}\n.. automodule:: {name}{option}\n```\n")  # autodoc writes reST
    return "\n".join(out)


# --- the reference learning runs ----------------------------------------------------------------


def _table(header: list[str], rows: list[list]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def training_times_fragment() -> str:
    """The budgets and wall times of the reference learning runs, from each run's ``settings.json``
    (RLlib's runs: the last row of their ``logs/progress.csv``, which RLlib's loop writes)."""
    import csv
    import json

    rows = []
    for settings in sorted((ROOT / "reference" / "learning").glob("*/seed_*/settings.json")):
        s = json.loads(settings.read_text())
        steps = s.get("trained_steps") or 3 * s.get("trained_frames", 0)  # BenchMARL counts world frames of 3 UAVs
        wall = s.get("wall_s")
        if not steps or not wall:
            continue
        rows.append(
            [settings.parent.parent.name, settings.parent.name[5:], f"{steps:,}", f"{wall / 60:.1f}", f"{steps / wall:,.0f}"]
        )
    for progress in sorted((ROOT / "reference" / "learning_rllib").glob("*/seed_*/logs/progress.csv")):
        with progress.open() as f:
            last = list(csv.DictReader(f))[-1]
        steps, wall = int(float(last["agent_steps"])), float(last["time_s"])
        run = progress.parent.parent
        rows.append([run.parent.name, run.name[5:], f"{steps:,}", f"{wall / 60:.1f}", f"{steps / wall:,.0f}"])
    if not rows:
        raise ExtensionError(
            "docs/_ext/uavspoof_docs.py: reference/learning/ holds no finished run (settings.json with a wall time)"
        )
    machine = json.loads(next((ROOT / "reference" / "learning").glob("*/seed_*/settings.json")).read_text()).get("machine", "")
    total = sum(float(r[3]) * 60 for r in rows)  # minutes, as the table rounds them
    return (
        "Budgets and wall times of the committed runs, from each run's `settings.json` (the shared 2-core "
        f"x86_64 VM, `{machine}`, torch on one thread; two runs at a time, and at times an evaluation or a "
        "test run beside them, so each had one core or less; times vary from run to run on this machine). "
        f"In all {total / 3600:.1f} hours of training, about half that in wall time at two runs at a time:\n\n"
        + _table(["row", "seed", "agent-steps", "wall time (min)", "agent-steps/s"], rows)
        + "\n"
    )


def fragments() -> dict[str, str]:
    """Every generated file's name and text."""
    out = {"observation.md": observation_fragment(), "settings.md": settings_fragment(), "api.md": api_fragment()}
    out["training_times.md"] = training_times_fragment()
    out.update({name: committed_fragment(rel) for name, rel in COMMITTED.items()})
    return out


def generate(app=None) -> None:
    OUT.mkdir(exist_ok=True)
    texts = fragments()
    for name, text in texts.items():
        path = OUT / name
        if not path.exists() or path.read_text() != text:  # unchanged files keep their time: no needless rebuild
            path.write_text(text)
    for path in OUT.glob("*.md"):  # one no longer made (a page still including it fails the build)
        if path.name not in texts:
            path.unlink()


# --- references through a package's re-exports -----------------------------------------------------


def _resolve_reexport(app, env, node, contnode):
    """``uavspoof_env.config.ScenarioConfig`` (a name the package re-exports) -> the object where
    it is defined and documented (``uavspoof_env.config.settings.ScenarioConfig``); a bare name in
    a package's docstring (``LearningReward``) is read as that package's."""
    import importlib
    import sys

    if node.get("refdomain") != "py":
        return None
    target = node.get("reftarget", "")
    if "." not in target and node.get("py:module"):
        target = f"{node['py:module']}.{target}"
    parts = target.split(".")
    for i in range(len(parts) - 1, 0, -1):
        module_name = ".".join(parts[:i])
        if module_name not in sys.modules and not module_name.startswith("uavspoof_env"):
            continue
        try:
            module = importlib.import_module(module_name)
        except ImportError:
            continue
        obj = getattr(module, parts[i], None)
        home = getattr(obj, "__module__", None)
        if obj is None or home is None or home == module_name:
            return None
        target = ".".join([home, getattr(obj, "__qualname__", parts[i]), *parts[i + 1 :]])
        return env.get_domain("py").resolve_xref(env, node["refdoc"], app.builder, node["reftype"], target, node, contnode)
    return None


# --- known markup errors in docstrings ---------------------------------------------------------

# Markup errors in docstrings of the documented code, left for that code's owners to mend: each is
# dropped from the build's warnings by (where, what) and listed once at the end of the build. Remove
# an entry once its docstring is mended (an entry that matches nothing is said at the end too).
KNOWN_DOCSTRING_ERRORS: tuple[tuple[str, str], ...] = ()


class _KnownDocstringErrors(logging.Filter):
    def __init__(self):
        super().__init__()
        self.seen: set[tuple[str, str]] = set()

    def filter(self, record: logging.LogRecord) -> bool:
        where, what = str(getattr(record, "location", "") or ""), record.getMessage()
        for known in KNOWN_DOCSTRING_ERRORS:
            if known[0] in where and what.startswith(known[1]):
                self.seen.add(known)
                return False
        return True


def _report_known(app, exception) -> None:
    log = sphinx_logging.getLogger(__name__)
    for known in KNOWN_DOCSTRING_ERRORS:
        state = "ignored" if known in _FILTER.seen else "not met in this build (if mended, drop it from KNOWN_DOCSTRING_ERRORS)"
        log.info(f"known docstring error {state}: {known[0]} {known[1]}")


_FILTER = _KnownDocstringErrors()


def setup(app):
    app.connect("builder-inited", generate)
    app.connect("build-finished", _report_known)
    app.connect("missing-reference", _resolve_reexport)
    for handler in logging.getLogger(sphinx_logging.NAMESPACE).handlers:
        if isinstance(handler, sphinx_logging.WarningStreamHandler):
            handler.filters.insert(0, _FILTER)  # before Sphinx counts the warning
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
