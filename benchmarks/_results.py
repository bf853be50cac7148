"""The benchmark scripts' result files, and the helpers that render them.

Each script writes ``results/NAME.json`` (everything the run measured) and ``results/NAME.md``.
The ``.md`` is made by the script's ``render(data)`` from the JSON alone: it is the one rendering
of the benchmark's tables, with the text that goes with them on the docs pages (what was measured,
the command and the machine as the file records them). It holds no heading: the docs pages include
it as it is under headings of their own, and the README quotes its table lines.

To re-render the ``.md`` files from the committed JSON without measuring again, or to check that
they are what their JSON renders to::

    python benchmarks/_results.py --render [NAME ...]   (every result file when no NAME is given)
    python benchmarks/_results.py --check [NAME ...]    (exit status 1 if any is stale)

``NAME`` is rendered by ``benchmarks/NAME.py``, or by the script whose name ``NAME`` starts with
(``multi_spoofer_ramps`` by ``multi_spoofer.py``).
"""

from __future__ import annotations

import argparse
import importlib
import json
import re
import sys
from collections.abc import Callable, Iterable
from pathlib import Path

HERE = Path(__file__).resolve().parent
OUT = HERE / "results"
UNRECORDED = "not recorded in the file (the shared 2-core x86_64 VM on which the other benchmarks ran)."


def escape_rate(ok: int, n: int) -> tuple[dict, str]:
    """``ok`` of ``n`` as the escape benchmarks report it: ``({"escape_rate", "escape_rate_ci95"},
    table cell)`` with the Wilson 95 % interval; ``None`` and ``"-"`` when ``n`` is 0."""
    if not n:
        return {"escape_rate": None, "escape_rate_ci95": None}, "-"
    from scipy.stats import binomtest

    ci = binomtest(ok, n).proportion_ci(method="wilson")
    return {"escape_rate": ok / n, "escape_rate_ci95": [ci.low, ci.high]}, rate_cell(ok / n, [ci.low, ci.high])


def rate_cell(rate: float | None, ci95: list[float] | None) -> str:
    """A rate and its 95 % interval as a table cell, ``-`` when there is none."""
    if rate is None:
        return "-"
    return f"{rate:.2f} [{ci95[0]:.2f}, {ci95[1]:.2f}]"


# --- rendering ---------------------------------------------------------------------------------


def table(header: list[str], rows: Iterable[Iterable]) -> str:
    """A Markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def command(cmd: str) -> str:
    """A recorded command as run from the repository root, on one line."""
    cmd = " ".join(cmd.split())
    return re.sub(r"^python (?!benchmarks/)(\w+\.py)", r"python benchmarks/\1", cmd)


def run_line(name: str, cmd: str, machine: str | None, wall_s: float | None = None) -> str:
    """The command that produced ``results/NAME.json``, and the machine as the file records it."""
    took = f"{wall_s:.0f} s; " if wall_s is not None else ""
    where = f"Machine, as the file records it: {machine.rstrip('.')}." if machine else f"Machine: {UNRECORDED}"
    return f"Command: `{command(cmd)}` ({took}results: `benchmarks/results/{name}.json`). {where}"


def section(name: str, what: str, cmd: str, machine: str | None, *blocks: str, wall_s: float | None = None) -> str:
    """A benchmark's text as the docs pages include it (under a heading of the page's own): what was
    measured, ``blocks`` (tables and the text between them), then the command and the machine,
    separated by blank lines."""
    parts = [what, *blocks, run_line(name, cmd, machine, wall_s)]
    return "\n\n".join(p.strip("\n") for p in parts if p) + "\n"


# --- writing and re-rendering ------------------------------------------------------------------


def write(name: str, data: dict, render: Callable[[dict], str]) -> None:
    """``OUT/NAME.json``, and ``OUT/NAME.md`` rendered from it by the script's ``render`` (from the
    file's text, so a re-render from the file gives the same), then the ``.md`` on stdout."""
    OUT.mkdir(parents=True, exist_ok=True)
    text = json.dumps(data, indent=2)
    (OUT / f"{name}.json").write_text(text)
    md = render(json.loads(text))
    (OUT / f"{name}.md").write_text(md)
    print(md, end="")


def script(name: str) -> str:
    """The script that renders ``results/NAME.md``: ``NAME``, or the longest ``_``-prefix of it
    that is a script."""
    parts = name.split("_")
    for i in range(len(parts), 0, -1):
        stem = "_".join(parts[:i])
        if stem and not stem.startswith("_") and (HERE / f"{stem}.py").exists():
            return stem
    raise LookupError(f"no benchmarks/*.py renders results/{name}.md")


def renderer(name: str) -> Callable[[dict], str] | None:
    """The ``render`` function of the script of ``NAME`` (None if it has none)."""
    if str(HERE) not in sys.path:
        sys.path.insert(0, str(HERE))  # the scripts import this module as ``_results``
    return getattr(importlib.import_module(script(name)), "render", None)


def render(name: str, out: Path | None = None) -> str:
    """``results/NAME.md`` as the one renderer makes it from ``results/NAME.json``."""
    out = OUT if out is None else out
    fn = renderer(name)
    if fn is None:
        raise LookupError(f"benchmarks/{script(name)}.py has no render(data)")
    return fn(json.loads((out / f"{name}.json").read_text()))


def names(out: Path | None = None) -> list[str]:
    """Every result file's ``NAME``."""
    return sorted(p.stem for p in (OUT if out is None else out).glob("*.json"))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Re-render benchmarks/results/NAME.md from NAME.json, or check it.")
    mode = ap.add_mutually_exclusive_group(required=True)
    mode.add_argument("--render", action="store_true", help="rewrite NAME.md from NAME.json (nothing is measured)")
    mode.add_argument("--check", action="store_true", help="exit 1 if NAME.md is not what NAME.json renders to")
    ap.add_argument("names", nargs="*", metavar="NAME", help="result files (default: every benchmarks/results/*.json)")
    args = ap.parse_args(argv)
    bad = 0
    for name in args.names or names():
        try:
            text = render(name)
        except LookupError as e:
            print(f"{name}: {e}")
            bad += 1
            continue
        path = OUT / f"{name}.md"
        current = path.read_text() if path.exists() else None
        if args.render:
            if current != text:
                path.write_text(text)
            print(f"{name}: {'rewritten' if current != text else 'unchanged'}")
        elif current != text:
            print(f"{name}: stale ({'missing' if current is None else 'differs from what NAME.json renders to'})")
            bad += 1
        else:
            print(f"{name}: current")
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
