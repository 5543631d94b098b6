"""Closed-loop speed: the compiled loop against a scipy-integrated implementation of the same loop.

For the full 10-s ``paper-levelling`` run (controller every 4 ms, plant RK4 at 0.5 ms):

* the compiled loop (``excavsim.sim.compiled_loop``, controller and plant in numba): median over repeats, and
  the whole ``simulate()`` call (setup + loop + recorded signals);
* the same loop with the readable Python controller (``cascade.step``) and the plant integrated by
  ``scipy.integrate.solve_ivp`` (LSODA, rtol 1e-8, max_step 1 ms) with the numpy reference
  derivative, restarted at every control tick (the command is held over a tick);
* the ratio, and the largest tip-position difference between the two (they run one model);
* ``excavsim reproduce`` end to end from a cold numba cache (fresh process, empty cache dir).

Run: ``.venv/bin/python benchmarks/bench_closed_loop.py [--no-reproduce]``. Wall-clock on a shared
machine: read the ratios, rerun when in doubt.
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

from excavsim.config.scenario import load_scenario
from excavsim.control import cascade
from excavsim.model import compiled_plant, kinematics, plant
from excavsim.sim import closed_loop as sim
from excavsim.sim import compiled_loop as compiled_loop
from excavsim.sim.backend import Backend
from excavsim.sim.simulate import simulate


def _tick_inputs(setup: sim.Setup, k: int, x: np.ndarray):
    """What the Python cascade reads at tick ``k`` with the plant in state ``x``, and its task."""
    force = np.zeros(2)
    compiled_plant.contact_force(
        plant.compiled_params(setup.params.machine), setup.contact_params, x, setup.t[k],
        setup.env_position[k], setup.env_velocity[k], force,
    )  # fmt: skip
    meas = cascade.Measurement(
        setup.t[k], x[plant.THETA].copy(), x[plant.P_HEAD].copy(), x[plant.P_ROD].copy(), force
    )
    ref = cascade.Reference(
        setup.ref_position[k], setup.ref_velocity[k], setup.ref_acceleration[k],
        setup.orientation, setup.direction[k, 0], setup.direction[k, 1],
        setup.env_position[k], setup.env_velocity[k], setup.stroke_ref[k],
    )  # fmt: skip
    return meas, ref


def _scipy_loop(setup: sim.Setup) -> np.ndarray:
    """The closed loop with cascade.step and LSODA between ticks; returns tip positions (N, 2)."""
    params = setup.params
    m = params.machine
    contact = params.contact
    x = setup.x0.copy()
    state = cascade.init(params, x[plant.THETA], setup.u0, x[plant.P_HEAD], x[plant.P_ROD])
    tips = np.empty((len(setup.t), 2))
    delta = params.period
    for k, t in enumerate(setup.t):
        tips[k] = kinematics.forward(m, x[plant.THETA])[:2]
        meas, ref = _tick_inputs(setup, k, x)
        out, state = cascade.step(params, state, meas, ref)
        xe0, xed = setup.env_position[k], setup.env_velocity[k]

        def f(tt, y, u=out.u, t0=t, xe0=xe0, xed=xed):
            return plant.derivative(m, y, u, tt, contact, xe0 + xed * (tt - t0), xed)

        sol = solve_ivp(f, (t, t + delta), x, method="LSODA", rtol=1e-8, atol=1e-10, max_step=1e-3)
        assert sol.success, sol.message
        x = sol.y[:, -1]
    return tips


def _reproduce_cold() -> float:
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as out:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        t0 = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "excavsim", "reproduce", "--out", out],
            env=env,
            check=True,
            capture_output=True,
        )
        return time.perf_counter() - t0


def main(with_reproduce: bool = True) -> dict:
    scenario = load_scenario("paper-levelling")
    setup = sim.build(scenario)
    compiled_loop.run(setup)  # compile (or load the cache)
    loop_times = []
    for _ in range(20):
        t0 = time.perf_counter()
        states, outputs, status, where, ticks = compiled_loop.run(setup)
        loop_times.append(time.perf_counter() - t0)
    full_times = []
    for _ in range(5):
        t0 = time.perf_counter()
        result = simulate(scenario, Backend.COMPILED)
        full_times.append(time.perf_counter() - t0)
    assert result.ok, result.stop
    t0 = time.perf_counter()
    tips = _scipy_loop(setup)
    scipy_s = time.perf_counter() - t0
    gap = float(np.max(np.hypot(tips[:, 0] - result["tip_x"], tips[:, 1] - result["tip_y"])))
    loop = statistics.median(loop_times)
    report = {
        "run": f"paper-levelling closed loop, {scenario.timing.duration:g} s, delta = 4 ms, h = 0.5 ms",
        "compiled_loop_s": loop,
        "compiled_loop_best_s": min(loop_times),
        "compiled_loop_realtime_factor": scenario.timing.duration / loop,
        "simulate_call_s": statistics.median(full_times),
        "scipy_lsoda_python_controller_s": scipy_s,
        "ratio_scipy_over_compiled": scipy_s / loop,
        "max_tip_gap_m": gap,
    }
    if with_reproduce:
        report["reproduce_cold_cache_s"] = _reproduce_cold()
    return report


if __name__ == "__main__":
    report = main(with_reproduce="--no-reproduce" not in sys.argv)
    width = max(map(len, report))
    for key, value in report.items():
        print(
            f"{key:<{width}}  {value:.4g}"
            if isinstance(value, float)
            else f"{key:<{width}}  {value}"
        )
    out = Path(__file__).with_name("results")
    out.mkdir(exist_ok=True)
    (out / "bench_closed_loop.json").write_text(json.dumps(report, indent=2) + "\n")
