"""Write the units the built-in files and every kind use, as pint reads them, into the package.

    PYTHONPATH=src .venv/bin/python scripts/unit_table.py           # print the module
    PYTHONPATH=src .venv/bin/python scripts/unit_table.py --write   # write it

The module is ``src/excavsim/files/unit_table.py``: for every unit text of the built-in machine
and scenario files, every kind's SI unit and example units (``files.units.KINDS``) and ``turn``,
what ``files.units`` parses it to with pint (its exact factor, its dimension, whether it counts
cycles). ``files.units.parse`` takes them from there, so reading a built-in file needs neither
pint's import nor its registry (~0.6 s); tests/test_units.py holds the module equal to what pint
gives and checks that it holds every unit of the built-in files.
"""

from __future__ import annotations

import sys
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

import pint

from excavsim.files import units

TARGET = Path(__file__).resolve().parents[1] / "src" / "excavsim" / "files" / "unit_table.py"


def builtin_file_units() -> set[str]:
    """Every ``unit`` text of the built-in machine and scenario files."""
    found: set[str] = set()

    def walk(node: Any) -> None:
        if isinstance(node, dict):
            if isinstance(node.get("unit"), str):
                found.add(node["unit"])
            for value in node.values():
                walk(value)
        elif isinstance(node, list):
            for value in node:
                walk(value)

    data = resources.files("excavsim") / "data"
    for folder in ("machines", "scenarios"):
        for path in (data / folder).iterdir():
            if path.name.endswith(".toml"):
                walk(tomllib.loads(path.read_text(encoding="utf-8")))
    return found


def texts() -> list[str]:
    """The unit texts of the table, sorted."""
    kinds = {u for kind in units.KINDS.values() for u in (kind.si, *kind.examples)}
    return sorted(builtin_file_units() | kinds | {"turn"})


def module() -> str:
    lines = [
        '"""The units of the built-in files and of every kind, as pint reads them (generated).',
        "",
        "Written by scripts/unit_table.py --write with pint "
        f"{pint.__version__}; do not edit. Each entry: unit text ->",
        "(the exact factor to pint's root units, the dimension as (root unit, power) pairs, whether",
        "it counts cycles), what :func:`excavsim.files.units.parse` would make of the text with pint;",
        "tests/test_units.py holds them equal.",
        '"""',
        "",
        "UNITS: dict[str, tuple[str, tuple[tuple[str, str], ...], bool]] = {",
    ]
    for text in texts():
        parsed = units._parse(text)  # with pint
        dimension = tuple((name, str(power)) for name, power in sorted(parsed.dimension))
        lines.append(f"    {text!r}: ({str(parsed.factor)!r}, {dimension!r}, {parsed.hertz!r}),")
    lines.append("}")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    text = module()
    if "--write" in sys.argv[1:]:
        TARGET.write_text(text, encoding="utf-8")
        print(f"wrote {TARGET}")
    else:
        print(text, end="")
