"""Old and new code side by side in one run: is a redesign as fast as the code it replaced?

Extracts the ``src/`` of a git commit (default: the last commit before the open-architecture
redesign) into a temporary folder and times the same jobs, through the public API only, with that
code and with this checkout's, in interleaved rounds (old, new, old, new, ...), each round in
fresh processes, so that both see the same machine load:

* ``closed_loop_ms``: ``excavsim.simulate`` of the 10-s ``paper-levelling`` (compiled), median;
* ``open_loop_ms``: ``excavsim.simulate_open_loop`` of the paper machine, 10 s at h = 0.5 ms;
* ``sweep_runs_per_s``: ``excavsim.sweep`` of ``--sweep-runs`` random variants of
  ``paper-levelling`` (+-20 % boom mass and bulk modulus) on every core, the table in memory.

Prints and writes (``benchmarks/results/bench_side_by_side.json``) the medians of ``--rounds``
rounds, their ratios new / old, and the median of each round's own ratio (old and new ran back to
back in it, so a drift of the shared machine's speed cancels); a time ratio below 1 is faster, a
rate ratio above 1 is.

    .venv/bin/python benchmarks/bench_side_by_side.py [--against COMMIT] [--rounds 5]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
from pathlib import Path

from old_and_new import ROOT, extract_src, interleaved_rounds, summary

RESULTS = Path(__file__).with_name("results") / "bench_side_by_side.json"
BEFORE_REDESIGN = "d8d0c94"  # main before issue 8's redesign (its behaviour snapshot)

# The job, through the public API both versions have; prints one JSON line.
WORKER = r"""
import json, statistics, sys, time
import numpy as np
import excavsim

def median_ms(fn, n):
    fn()
    times = []
    for _ in range(n):
        t0 = time.perf_counter(); fn(); times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times)

def main(sweep_runs):
    scenario = excavsim.load_scenario("paper-levelling")
    machine = excavsim.Machine.load("paper")
    u = np.zeros((2500, 3))
    u[:, 1] = np.where(np.arange(2500) < 1000, 1.0, -0.5)
    out = {
        "closed_loop_ms": median_ms(lambda: excavsim.simulate(scenario), 15),
        "open_loop_ms": median_ms(lambda: excavsim.simulate_open_loop(machine, u, 10.0), 15),
    }
    if sweep_runs:
        random = ["machine.boom.mass=-20%:+20%", "machine.hydraulics.bulk_modulus=-20%:+20%"]
        t0 = time.perf_counter()
        table = excavsim.sweep("paper-levelling", random=random, samples=sweep_runs, seed=1)
        out["sweep_runs_per_s"] = table.num_rows / (time.perf_counter() - t0)
    print(json.dumps(out))

if __name__ == "__main__":
    main(int(sys.argv[1]))
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--against", default=BEFORE_REDESIGN, help="the old code's commit")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--sweep-runs", type=int, default=400)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        sources = {"old": extract_src(args.against, folder), "new": ROOT / "src"}
        rounds = interleaved_rounds(
            sources, WORKER, folder, args.rounds, str(args.sweep_runs), log=True
        )
    summed = summary(rounds)
    report = {
        "against": args.against,
        "rounds": args.rounds,
        "sweep_runs": args.sweep_runs,
        "load_average": os.getloadavg(),
        **summed,
    }
    RESULTS.parent.mkdir(exist_ok=True)
    RESULTS.write_text(json.dumps(report, indent=2) + "\n")
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
