"""Sweep speed: 1000 runs of ``paper-levelling`` through ``excavsim.sweep()`` against a plain loop.

The runs: random +-20 % on the boom mass and on the oil's bulk modulus (seed 1), each the full
10-s task (delta = 4 ms, the scenario's integrator, the Dormand-Prince pair at rtol = atol = 1e-7;
"plant steps" count 20 000 RK4 steps of h = 0.5 ms a run, the unit of the figures measured when
that was the default), written in chunks to a temporary
``results.parquet`` with its figure, as ``excavsim sweep`` does. Measured:

* the sweep on every core (the default), start to finish (worker start-up, chunks, merge, figure);
  and the same sweep without ``out`` (the table in memory, no file, no figure), which does what
  the one-by-one loop below does and gives the like-for-like ratio; every figure is the median of
  ``--repeats`` rounds (default 5), each round all four timings;
* the sweep with one worker, in this process, on the first ``--baseline`` runs (default 200),
  and ``batch.estimated_seconds`` of those runs over the time they took;
* the same first runs one by one the way a user would write it: ``with_value`` per changed key,
  ``excavsim.sim.simulate.simulate`` (compiled backend), ``run_metrics``; scaled to 1000 runs; the
  rows of the sweep are checked to hold the same metrics;
* for reference, the kernel alone (``compiled_loop.run`` of one setup, median) and the validation of one
  variant (``Scenario.from_dict``, median): their sum bounds one core's runs/s; and the kernel's
  speed with every core running one at once against alone (``core_efficiency``), which bounds
  what any number of processes can gain on this machine.

Run: ``.venv/bin/python benchmarks/bench_sweep.py [--runs N] [--baseline M] [--repeats K]``.
Wall clock on a
shared machine: the load average is recorded beside the figures.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

from excavsim.analysis.scoring import run_metrics, windows_for
from excavsim.config.scenario import Scenario, load_scenario
from excavsim.sim import compiled_loop as compiled_loop
from excavsim.sim.backend import Backend
from excavsim.sim.closed_loop import build
from excavsim.sim.simulate import simulate
from excavsim.study.batch import default_workers, estimated_seconds, sweep
from excavsim.study.variation import make_plan, parse_axes

SCENARIO = "paper-levelling"
SPECS = ["machine.boom.mass=-20%:+20%", "machine.hydraulics.bulk_modulus=-20%:+20%"]
SEED = 1
RESULTS = Path(__file__).with_name("results") / "bench_sweep.json"


def _median_time(fn, repeats: int) -> float:
    fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def _kernel_seconds(n: int = 60) -> float:
    """Median seconds of one ``compiled_loop.run`` of paper-levelling in this process (after a warm-up)."""
    setup = build(load_scenario(SCENARIO))
    return _median_time(lambda: compiled_loop.run(setup), n)


def core_efficiency(cores: int) -> float:
    """How much of a core each of ``cores`` kernels side by side gets: (time alone) / (time when
    all run at once). 1.0 on truly separate cores; below it where they share one (SMT, a host)."""
    import multiprocessing

    alone = _kernel_seconds()
    with multiprocessing.get_context("spawn").Pool(cores) as pool:
        pool.map(_kernel_seconds, [5] * cores)  # start and warm every process first
        together = pool.map(_kernel_seconds, [60] * cores)
    return alone / statistics.mean(together)


def one_by_one(base: Scenario, plan, ids) -> list[dict]:
    """The user's loop: with_value per key, simulate, run_metrics."""
    metrics = []
    for i in ids:
        scenario = base
        for target, value in zip(plan.targets, plan.values[i], strict=True):
            scenario = scenario.with_value(target.key, target.nominal * (1.0 + value / 100.0))
        result = simulate(scenario, backend=Backend.COMPILED)
        metrics.append(run_metrics(result, windows_for(scenario)))
    return metrics


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1000)
    parser.add_argument("--baseline", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=5, help="medians of this many rounds")
    args = parser.parse_args()
    base = load_scenario(SCENARIO)
    steps_per_run = round(base.timing.duration / base.timing.plant_step)
    plan = make_plan(base, random=parse_axes(SPECS, "random"), samples=args.runs, seed=SEED)
    n_base = min(args.baseline, args.runs)
    load_before = os.getloadavg()

    setup = build(base)
    kernel_s = _median_time(lambda: compiled_loop.run(setup), 10)
    template = plan.variants.template
    validate_s = _median_time(lambda: Scenario.from_dict(copy.deepcopy(template)), 10)

    sweep_times, memory_times, serial_times, loop_times = [], [], [], []
    for _ in range(args.repeats):  # interleaved, so a noisy spell of the machine hits all four
        start = time.perf_counter()
        in_memory = sweep(SCENARIO, random=SPECS, samples=args.runs, seed=SEED)
        memory_times.append(time.perf_counter() - start)

        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "results.parquet"
            start = time.perf_counter()
            table = sweep(SCENARIO, random=SPECS, samples=args.runs, seed=SEED, out=out)
            sweep_times.append(time.perf_counter() - start)
            assert table.num_rows == args.runs and out.exists()
            assert out.with_suffix(".png").exists()

        start = time.perf_counter()
        serial = sweep(SCENARIO, random=SPECS, samples=n_base, seed=SEED, workers=1)
        serial_times.append(time.perf_counter() - start)

        start = time.perf_counter()
        loop = one_by_one(base, plan, range(n_base))
        loop_times.append(time.perf_counter() - start)
    statuses = table.column("status").to_pylist()
    assert in_memory.equals(table)
    memory_s = statistics.median(memory_times)
    sweep_s = statistics.median(sweep_times)
    serial_s = statistics.median(serial_times)
    loop_s = statistics.median(loop_times)
    rows = table.slice(0, n_base).to_pylist()
    for row, m in zip(rows, loop, strict=True):  # the same runs
        assert row["contour_error_rms_mm"] == m["contour_error_rms_mm"]
        assert row["tracking_error_rms_mm.norm"] == m["tracking_error_rms_mm"]["norm"]
    assert serial.equals(table.slice(0, n_base))

    efficiency = core_efficiency(default_workers())
    runs_per_s = args.runs / sweep_s
    loop_runs_per_s = n_base / loop_s
    report = {
        "run": f"{SCENARIO}, 10 s, delta = 4 ms, integrator {base.timing.integrator.value} "
        f"(plant steps counted as {steps_per_run} RK4 steps of h a run); "
        f"random {', '.join(SPECS)}, seed {SEED}",
        "cores": default_workers(),
        "load_average_before": [round(x, 2) for x in load_before],
        "load_average_after": [round(x, 2) for x in os.getloadavg()],
        "runs": args.runs,
        "complete": statuses.count("complete"),
        "repeats": args.repeats,
        "sweep_s": sweep_s,
        "sweep_s_all": [round(x, 3) for x in sweep_times],
        "sweep_runs_per_s": runs_per_s,
        "sweep_plant_steps_per_s": runs_per_s * steps_per_run,
        "serial_sweep_runs": n_base,
        "serial_sweep_runs_per_s": n_base / serial_s,
        # batch.estimated_seconds (what decides a small sweep runs in the process) against it
        "serial_estimate_over_measured": estimated_seconds(base.timing, n_base) / serial_s,
        "one_by_one_runs": n_base,
        "one_by_one_runs_per_s": loop_runs_per_s,
        "one_by_one_1000_runs_s_scaled": 1000 / loop_runs_per_s,
        "sweep_in_memory_s": memory_s,
        "sweep_in_memory_runs_per_s": args.runs / memory_s,
        # like for like: the loop keeps its rows in memory too, writes no file and draws no figure
        "speedup_over_one_by_one": args.runs / memory_s / loop_runs_per_s,
        "speedup_with_files_over_one_by_one": runs_per_s / loop_runs_per_s,
        # the like-for-like ratio cannot beat cores x this x (loop's / sweep's time a run)
        "kernel_core_efficiency_all_cores_busy": efficiency,
        "kernel_s": kernel_s,
        "validate_variant_s": validate_s,
        "bound_runs_per_s_all_cores": default_workers() / (kernel_s + validate_s),
        "bound_runs_per_s_kernel_only": default_workers() / kernel_s,
    }
    RESULTS.parent.mkdir(exist_ok=True)
    RESULTS.write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    for key, value in report.items():
        print(f"{key:36s} {value:.4g}" if isinstance(value, float) else f"{key:36s} {value}")


if __name__ == "__main__":
    main()
