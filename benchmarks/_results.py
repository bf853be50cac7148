"""Where the benchmark scripts write: ``results/NAME.json`` (everything) and ``results/NAME.md``
(the table, which the README quotes), then the table on stdout."""

from __future__ import annotations

import json
from pathlib import Path

OUT = Path(__file__).parent / "results"


def escape_rate(ok: int, n: int) -> tuple[dict, str]:
    """``ok`` of ``n`` as the escape benchmarks report it: ``({"escape_rate", "escape_rate_ci95"},
    table cell)`` with the Wilson 95 % interval; ``None`` and ``"-"`` when ``n`` is 0."""
    if not n:
        return {"escape_rate": None, "escape_rate_ci95": None}, "-"
    from scipy.stats import binomtest

    ci = binomtest(ok, n).proportion_ci(method="wilson")
    return {"escape_rate": ok / n, "escape_rate_ci95": [ci.low, ci.high]}, f"{ok / n:.2f} [{ci.low:.2f}, {ci.high:.2f}]"


def write(name: str, data: dict, rows: list[str]) -> None:
    OUT.mkdir(exist_ok=True)
    (OUT / f"{name}.json").write_text(json.dumps(data, indent=2))
    (OUT / f"{name}.md").write_text("\n".join(rows) + "\n")
    print("\n".join(rows))
