"""The sweep's rate, old code and new side by side in one run: 1000 runs of ``paper-levelling``.

Extracts the ``src/`` of a git commit (default ``main``) into a temporary folder (and the new
code's with ``--new COMMIT``; else this checkout's ``src/`` is the new code) and runs the sweep of
``bench_sweep.py`` (random +-20 % on the boom mass and the bulk modulus, seed 1, every core) with
the old code and with the new, in interleaved rounds (old, new, old, new, ...), each job in a
fresh process, as a user's script would start it:

* ``sweep_runs_per_s``: the sweep written to a temporary ``results.parquet`` with its figure, start
  to finish (``bench_sweep.py``'s headline);
* ``sweep_in_memory_runs_per_s``: the same sweep with the table in memory (no ``out``).

Prints and writes (``benchmarks/results/bench_sweep_old_and_new.json``) the medians of
``--rounds`` rounds, their ratios new / old and the median of each round's own ratio (old and new
ran back to back in it, so a drift of the shared machine's speed cancels), with the load average
before and after.

    .venv/bin/python benchmarks/bench_sweep_old_and_new.py [--against COMMIT] [--rounds 3] [--runs 1000]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
from pathlib import Path

from old_and_new import ROOT, extract_src, interleaved_rounds, summary

RESULTS = Path(__file__).with_name("results") / "bench_sweep_old_and_new.json"

# The job, through the public API both versions have; prints one JSON line.
WORKER = r"""
import json, sys, tempfile, time
from pathlib import Path

def main(runs):
    import excavsim

    random = ["machine.boom.mass=-20%:+20%", "machine.hydraulics.bulk_modulus=-20%:+20%"]
    if runs == 0:  # warm the numba cache of this source tree
        excavsim.simulate(excavsim.load_scenario("paper-levelling"))
        print(json.dumps({}))
        return
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "results.parquet"
        start = time.perf_counter()
        table = excavsim.sweep("paper-levelling", random=random, samples=runs, seed=1, out=out)
        written = time.perf_counter() - start
        assert table.num_rows == runs and out.with_suffix(".png").exists()
    start = time.perf_counter()
    table = excavsim.sweep("paper-levelling", random=random, samples=runs, seed=1)
    in_memory = time.perf_counter() - start
    print(json.dumps({
        "sweep_runs_per_s": runs / written,
        "sweep_in_memory_runs_per_s": runs / in_memory,
    }))

if __name__ == "__main__":
    main(int(sys.argv[1]))
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--against", default="main", help="the old code's commit")
    parser.add_argument("--new", help="the new code's commit (default: this checkout's src/)")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--runs", type=int, default=1000)
    args = parser.parse_args()
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        sources = {
            "old": extract_src(args.against, folder / "old"),
            "new": extract_src(args.new, folder / "new") if args.new else ROOT / "src",
        }
        rounds = interleaved_rounds(sources, WORKER, folder, args.rounds, str(args.runs), log=True)
    report = {
        "against": args.against,
        "new": args.new or "this checkout",
        "runs": args.runs,
        "rounds": args.rounds,
        "load_average_before": [round(x, 2) for x in load_before],
        "load_average_after": [round(x, 2) for x in os.getloadavg()],
        **summary(rounds),
        "all_rounds": rounds,
    }
    RESULTS.parent.mkdir(exist_ok=True)
    RESULTS.write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
