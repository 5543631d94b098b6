"""The examples run and say what their docstrings say (python-control's habit: examples assert)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_servo_stiffness_study():
    table = _load("servo_stiffness_study").study()
    stiff, soft = table[1.0], table[0.25]
    assert abs(stiff["with"] - stiff["without"]) < 0.1  # no benefit with the stiff servo [mm]
    assert soft["with"] < 0.95 * soft["without"]  # > 5 % lower once the servo lags
    assert soft["without"] > 2 * stiff["without"]  # the soft servo does lag
