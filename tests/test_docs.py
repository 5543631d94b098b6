"""The documentation stays true to the data it describes."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _table() -> str:
    spec = importlib.util.spec_from_file_location(
        "parameter_table", ROOT / "scripts" / "parameter_table.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.table("paper")


def test_model_doc_holds_the_current_parameter_table():
    text = (ROOT / "docs" / "model.md").read_text()
    start = text.index("<!-- parameter-table:start -->") + len("<!-- parameter-table:start -->")
    end = text.index("<!-- parameter-table:end -->")
    assert text[start:end].strip() == _table().strip(), (
        "rerun scripts/parameter_table.py into docs/model.md"
    )


def test_every_documented_module_exists():
    text = (ROOT / "docs" / "model.md").read_text()
    for module in (
        "kinematics",
        "dynamics",
        "linkage",
        "hydraulics",
        "environment",
        "plant",
        "compiled_plant",
    ):
        assert (ROOT / "src" / "excavsim" / "model" / f"{module}.py").exists()
        assert module in text


def test_the_scoring_example_of_the_scenario_doc_reads():
    """docs/parts/scenarios.md: its [scoring] example is a valid section of paper-levelling."""
    import tomllib

    from excavsim.analysis.scoring import Windows
    from excavsim.config.scenario import Scenario, builtin_source

    text = (ROOT / "docs" / "parts" / "scenarios.md").read_text()
    start = text.index("    [scoring]\n")
    block = text[start : text.index("\n\n", start)]
    example = "\n".join(line.removeprefix("    ") for line in block.splitlines())
    data = tomllib.loads(builtin_source("paper-levelling") + "\n" + example + "\n")
    scoring = Scenario.from_dict(data, origin="example").scoring
    assert scoring == Windows(tracking=(1.5, 8.0), force=(3.0, 7.0), after_motion=(8.5, 10.0))


@pytest.mark.parametrize(
    ("script", "doc"),
    [
        ("machine_fields", "parts/machine_linkage.md"),  # machine.FIELDS: fields and file keys
        ("scenario_keys", "parts/scenarios.md"),  # scenario.SCHEMA: the scenario file's keys
    ],
)
def test_doc_holds_the_current_generated_table(script, doc):
    """A table the docs show is exactly what its script generates from the code's one table."""
    spec = importlib.util.spec_from_file_location(script, ROOT / "scripts" / f"{script}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    text = (ROOT / "docs" / doc).read_text(encoding="utf-8")
    start = text.index(module.START) + len(module.START)
    end = text.index(module.END)
    assert text[start:end].strip() == module.table().strip(), f"rerun scripts/{script}.py --write"
