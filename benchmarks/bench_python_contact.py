"""A contact model in Python under the default integrator and under fixed RK4, side by side.

The ground is ``examples/python_contact.py``'s Hunt-Crossley soil (a user's ``force(t, x, xdot,
x_env, xdot_env)`` in numpy), on that example's run: the first quarter of ``paper-levelling``'s
path in 3 s. A contact model in Python makes the plant the numpy reference derivative, integrated
in Python (docs/model.md): with ``[timing] integrator = "dp54"`` (the default, rtol = atol = 1e-7)
and with ``"rk4"`` at h = 0.5 ms (the former default), in interleaved rounds:

* ``dp54_s``, ``rk4_s``: the median time of one ``excavsim.simulate(scenario, contact=...)``;
* ``dp54_force_calls``, ``rk4_force_calls``: how often the model's ``force`` was called in a run
  (one call per derivative evaluation);
* ``rk4_over_dp54``: the ratio of the medians and the median of the rounds' own ratios;
* ``dp54_max_stroke_error_mm``, ``rk4_max_stroke_error_mm``: the largest error of the three
  strokes over the run against the pair at rtol = atol = 1e-10 (run once, not timed).

Run: ``.venv/bin/python benchmarks/bench_python_contact.py [--rounds 5]``; writes
``benchmarks/results/bench_python_contact.json``.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import statistics
import time
from pathlib import Path

import numpy as np

import excavsim

ROOT = Path(__file__).resolve().parents[1]
RESULTS = Path(__file__).with_name("results") / "bench_python_contact.json"


def _example():
    spec = importlib.util.spec_from_file_location(
        "python_contact", ROOT / "examples" / "python_contact.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class Counted:
    """A contact model that counts the calls of the one it wraps."""

    def __init__(self, model):
        self.model, self.calls = model, 0

    def force(self, t, x, xdot, x_env, xdot_env):
        self.calls += 1
        return self.model.force(t, x, xdot, x_env, xdot_env)


def _scenario(integrator: str, tolerance: float | None = None):
    """The example's run: the first quarter of paper-levelling's path, 3 s (the pair at
    rtol = atol = ``tolerance`` when given)."""
    scenario = excavsim.load_scenario("paper-levelling")
    start, end = np.asarray(scenario.path.points)
    for key, value in [
        ("path.points", [start.tolist(), (start + 0.25 * (end - start)).tolist()]),
        ("path.end_time", 2.5),
        ("timing.duration", 3.0),
        ("timing.integrator", integrator),
    ]:
        scenario = scenario.with_value(key, value)
    if tolerance is not None:
        scenario = scenario.with_value("timing.rtol", tolerance).with_value(
            "timing.atol", tolerance
        )
    return scenario


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    soil = _example().HuntCrossley
    scenarios = {name: _scenario(name) for name in ("dp54", "rk4")}
    load_before = os.getloadavg()
    times: dict[str, list[float]] = {name: [] for name in scenarios}
    calls: dict[str, int] = {}
    results = {}
    for scenario in scenarios.values():  # a warm-up of each
        excavsim.simulate(scenario, contact=soil())
    for _ in range(args.rounds):
        for name, scenario in scenarios.items():
            model = Counted(soil())
            start = time.perf_counter()
            results[name] = excavsim.simulate(scenario, contact=model)
            times[name].append(time.perf_counter() - start)
            calls[name] = model.calls
    reference = excavsim.simulate(_scenario("dp54", 1e-10), contact=soil())

    def stroke_error_mm(result) -> float:
        return 1e3 * max(
            float(np.max(np.abs(result[f"stroke_{j}"] - reference[f"stroke_{j}"])))
            for j in ("boom", "arm", "bucket")
        )

    report = {
        "run": "examples/python_contact.py's Hunt-Crossley soil, paper-levelling's first quarter, 3 s",
        "rounds": args.rounds,
        "load_average_before": [round(x, 2) for x in load_before],
        "load_average_after": [round(x, 2) for x in os.getloadavg()],
        "complete": {name: bool(r.ok) for name, r in results.items()},
        "dp54_s": statistics.median(times["dp54"]),
        "rk4_s": statistics.median(times["rk4"]),
        "dp54_s_all": [round(x, 3) for x in times["dp54"]],
        "rk4_s_all": [round(x, 3) for x in times["rk4"]],
        "dp54_force_calls": calls["dp54"],
        "rk4_force_calls": calls["rk4"],
        "rk4_over_dp54": statistics.median(times["rk4"]) / statistics.median(times["dp54"]),
        "rk4_over_dp54_median_of_rounds": statistics.median(
            r / d for r, d in zip(times["rk4"], times["dp54"], strict=True)
        ),
        "dp54_max_stroke_error_mm": stroke_error_mm(results["dp54"]),
        "rk4_max_stroke_error_mm": stroke_error_mm(results["rk4"]),
    }
    RESULTS.parent.mkdir(exist_ok=True)
    RESULTS.write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
