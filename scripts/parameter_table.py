"""Print the machine parameter table of docs/model.md from a machine file (default: paper).

    .venv/bin/python scripts/parameter_table.py [paper|path.toml]

tests/test_docs.py checks that docs/model.md holds exactly this table, so the docs stay true.
"""

from __future__ import annotations

import sys
import tomllib
from importlib import resources
from pathlib import Path


def rows(data: dict, prefix: str = ""):
    for key, value in data.items():
        if isinstance(value, dict) and "value" in value:
            yield f"{prefix}{key}", value
        elif isinstance(value, dict):
            yield from rows(value, f"{prefix}{key}.")


def table(name: str = "paper") -> str:
    path = Path(name)
    if not path.suffix:
        path = Path(str(resources.files("excavsim") / "data" / "machines" / f"{name}.toml"))
    data = tomllib.loads(path.read_text())
    lines = ["| parameter | value | unit | source or reason |", "|---|---|---|---|"]
    for key, entry in rows(data):
        source = str(entry.get("source", "")).replace("|", "/")
        lines.append(f"| `{key}` | {entry['value']:g} | {entry['unit']} | {source} |")
    return "\n".join(lines)


if __name__ == "__main__":
    print(table(sys.argv[1] if len(sys.argv) > 1 else "paper"))
