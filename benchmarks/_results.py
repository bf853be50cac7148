"""Where the benchmark scripts write: ``results/NAME.json`` (everything) and ``results/NAME.md``
(the table, which the README quotes), then the table on stdout."""

from __future__ import annotations

import json
from pathlib import Path

OUT = Path(__file__).parent / "results"


def write(name: str, data: dict, rows: list[str]) -> None:
    OUT.mkdir(exist_ok=True)
    (OUT / f"{name}.json").write_text(json.dumps(data, indent=2))
    (OUT / f"{name}.md").write_text("\n".join(rows) + "\n")
    print("\n".join(rows))
