"""Open-loop plant speed: the compiled RK4 core against plain implementations, in one run.

Measures, for a 10-s open-loop run at h = 0.5 ms (8 RK4 substeps per 4-ms command period):

* time per run of the compiled core after compilation (median of repeats), and of the full
  ``simulate_open_loop`` call (core + recorded signals);
* compile time with an empty numba cache and start-up time with a warm cache (fresh processes);
* the same model integrated by ``scipy.integrate.solve_ivp`` (LSODA, rtol 1e-8) with the numpy
  reference derivative, and by the numpy reference with the same fixed-step RK4;
* the ratios, and the largest stroke difference between the runs (they integrate one model).

Run: ``.venv/bin/python benchmarks/bench_plant.py`` (about a minute). Timing is wall-clock on a
shared machine: read ratios, not absolute numbers, and rerun when in doubt.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from excavsim.model import compiled_plant, plant
from excavsim.model.machine import Machine
from excavsim.sim.backend import Backend
from excavsim.sim.open_loop import simulate_open_loop

DURATION = 10.0
PLANT_STEP = 5e-4
PERIOD = 4e-3
Q_TASK = np.radians([40.89, -38.38, -92.51])
STEP_TIME = 0.2  # [s] the command steps here, so every integrator sees one discontinuity
STEP = np.array([0.5, -0.5, 0.5])  # [V]

_STARTUP = """
import time; t0 = time.perf_counter()
import numpy as np
from excavsim.model.machine import Machine
from excavsim.model import plant
from excavsim.sim.open_loop import simulate_open_loop
m = Machine.load("paper")
x0 = plant.holding_state(m, np.radians([40.89, -38.38, -92.51]))
simulate_open_loop(m, np.zeros((2500, 3)), 10.0, initial_state=x0)
print(time.perf_counter() - t0)
"""


def _startup_seconds(cache_dir: str) -> float:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    out = subprocess.run(
        [sys.executable, "-c", _STARTUP], env=env, capture_output=True, text=True, check=True
    )
    return float(out.stdout.strip().splitlines()[-1])


def _commands(machine, x0):
    n = round(DURATION / PERIOD)
    u = np.tile(plant.holding_command(machine, x0), (n, 1))
    u[round(STEP_TIME / PERIOD) :] += STEP
    return u


def main() -> dict:
    machine = Machine.load("paper")
    x0 = plant.holding_state(machine, Q_TASK)
    u = _commands(machine, x0)
    P = plant.compiled_params(machine)
    E = compiled_plant.free_space()
    n = u.shape[0]
    states = np.zeros((n + 1, plant.STATE_SIZE))
    zeros = np.zeros((n, 2))
    n_sub = round(PERIOD / PLANT_STEP)

    with tempfile.TemporaryDirectory() as cache:
        cold = _startup_seconds(cache)
        warm = _startup_seconds(cache)

    compiled_plant.run_open_loop(P, E, x0, u, zeros, zeros, 0.0, PLANT_STEP, n_sub, states)
    core_times = []
    for _ in range(30):
        t0 = time.perf_counter()
        compiled_plant.run_open_loop(P, E, x0, u, zeros, zeros, 0.0, PLANT_STEP, n_sub, states)
        core_times.append(time.perf_counter() - t0)
    full_times = []
    for _ in range(10):
        t0 = time.perf_counter()
        result = simulate_open_loop(machine, u, DURATION, initial_state=x0)
        full_times.append(time.perf_counter() - t0)
    assert result.ok, result.stop

    # numpy reference, same fixed-step RK4, over 1 s (scaled to 10 s)
    t0 = time.perf_counter()
    ref = simulate_open_loop(machine, u[:250], 1.0, initial_state=x0, backend=Backend.REFERENCE)
    reference_rk4 = (time.perf_counter() - t0) * DURATION / 1.0
    rk4_gap = max(
        float(np.max(np.abs(ref[f"stroke_{j}"] - result[f"stroke_{j}"][:251])))
        for j in ("boom", "arm", "bucket")
    )

    # scipy LSODA on the reference derivative, restarted at the command step
    t0 = time.perf_counter()
    y, evaluations = x0.copy(), 0
    segments = ((0.0, STEP_TIME, u[0]), (STEP_TIME, DURATION, u[-1]))
    for start, end, command in segments:
        sol = solve_ivp(
            lambda t, s, c=command: plant.derivative(machine, s, c),
            (start, end),
            y,
            method="LSODA",
            rtol=1e-8,
            atol=1e-10,
            max_step=1e-3,
        )
        assert sol.success, sol.message
        y, evaluations = sol.y[:, -1], evaluations + sol.nfev
    lsoda = time.perf_counter() - t0
    lsoda_gap = float(np.max(np.abs(y[plant.THETA] - states[-1, plant.THETA])))

    core = statistics.median(core_times)
    full = statistics.median(full_times)
    report = {
        "run": f"open loop, {DURATION:g} s at h = {PLANT_STEP * 1e3:g} ms ({n * n_sub} RK4 steps)",
        "compiled_core_s": core,
        "compiled_core_best_s": min(core_times),
        "compiled_core_realtime_factor": DURATION / core,
        "simulate_open_loop_s": full,
        "compile_cold_cache_s": cold,
        "startup_warm_cache_s": warm,
        "numpy_reference_rk4_s": reference_rk4,
        "scipy_lsoda_s": lsoda,
        "scipy_lsoda_evaluations": int(evaluations),
        "ratio_lsoda_over_core": lsoda / core,
        "ratio_reference_rk4_over_core": reference_rk4 / core,
        "max_stroke_gap_reference_rk4_m": rk4_gap,
        "max_angle_gap_lsoda_rad": lsoda_gap,
    }
    return report


if __name__ == "__main__":
    report = main()
    width = max(map(len, report))
    for key, value in report.items():
        text = f"{value:.4g}" if isinstance(value, float) else str(value)
        print(f"{key:<{width}}  {text}")
    out = Path(__file__).with_name("results")
    out.mkdir(exist_ok=True)
    (out / "bench_plant.json").write_text(json.dumps(report, indent=2) + "\n")
