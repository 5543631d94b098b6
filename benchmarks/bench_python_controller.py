"""A controller in Python at every tick, the compiled plant between: what does the seam cost?

For the 10-s ``paper-levelling`` run (2500 ticks of 4 ms, 8 RK4 plant steps of 0.5 ms each):

* ``trivial_python_controller_s``: ``excavsim.simulate(scenario, controller=Hold())``, a
  controller that holds the valves at the holding command (the cost of the seam itself:
  observation, command check, the compiled plant between ticks, the record); target <= 100 ms;
* ``python_cascade_s``: the built-in cascade written in Python (``CascadeController``, the
  reference backend) through the same seam;
* ``compiled_loop_s``: ``excavsim.simulate(scenario)``, controller and plant in numba;
* the per-tick overhead of the seam, (trivial - compiled) / ticks, and the ratios.

Medians of ``--repeats`` (default 7) after a warm-up. Run:
``.venv/bin/python benchmarks/bench_python_controller.py``.
"""

from __future__ import annotations

import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

import excavsim


class Hold:
    """Holds the valves at the holding command: the cheapest controller there is."""

    commands = "valve"

    def init(self, setup):
        return np.asarray(setup.u0, dtype=float)

    def step(self, state, observation):
        return state, state


def _median_s(fn, repeats: int) -> float:
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main(repeats: int = 7) -> dict:
    scenario = excavsim.load_scenario("paper-levelling")
    ticks = round(scenario.timing.duration / scenario.timing.control_period)
    trivial = _median_s(lambda: excavsim.simulate(scenario, controller=Hold()), repeats)
    cascade = _median_s(
        lambda: excavsim.simulate(scenario, controller=excavsim.CascadeController()), 3
    )
    compiled = _median_s(lambda: excavsim.simulate(scenario), repeats)
    return {
        "run": f"paper-levelling, {scenario.timing.duration:g} s, {ticks} ticks",
        "trivial_python_controller_s": trivial,
        "python_cascade_s": cascade,
        "compiled_loop_s": compiled,
        "seam_overhead_per_tick_us": 1e6 * (trivial - compiled) / ticks,
        "ratio_trivial_over_compiled": trivial / compiled,
        "ratio_python_cascade_over_compiled": cascade / compiled,
    }


if __name__ == "__main__":
    report = main(int(sys.argv[1]) if len(sys.argv) > 1 else 7)
    for key, value in report.items():
        print(f"{key:<36}  {value:.4g}" if isinstance(value, float) else f"{key:<36}  {value}")
    out = Path(__file__).with_name("results")
    out.mkdir(exist_ok=True)
    (out / "bench_python_controller.json").write_text(json.dumps(report, indent=2) + "\n")
