"""The machine's own contact force on the scoring window, per axis, in % of |F_d|.

For each scenario (default: the built-in ones with an environment), the mean and RMS error of the
machine's contact force (``force_x``, ``force_y``) against F_d on the scenario's force window, and
the RMS error after the motion, as docs/model.md quotes them (the time-weighted statistics of
``Result.metrics()``, :func:`excavsim.analysis.scoring.machine_force_error_percent`):

    .venv/bin/python scripts/machine_force.py
    .venv/bin/python scripts/machine_force.py realistic-levelling --with controller.reference_timing=next-tick
"""

from __future__ import annotations

import argparse
import sys

import excavsim
from excavsim.analysis.scoring import machine_force_error_percent
from excavsim.study.variation import with_settings


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "scenarios", nargs="*", help="names or files (default: the built-ins in contact)"
    )
    parser.add_argument(
        "--with",
        dest="changes",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a change as --set takes it (a value in the file's unit, true/false, a choice)",
    )
    args = parser.parse_args()
    names = args.scenarios or [
        n for n in excavsim.builtin_scenarios() if excavsim.load_scenario(n).environment.enabled
    ]
    for name in names:
        scenario = excavsim.load_scenario(name)
        scenario = with_settings(scenario, args.changes, "--with")
        result = excavsim.simulate(scenario)
        inside = machine_force_error_percent(result, scenario.scoring.force)
        after = machine_force_error_percent(result, scenario.scoring.after_motion)
        stop = "" if result.stop is None else f"  stopped at {result.stop.time:.2f} s"
        cells = "  ".join(
            f"{a}: mean {inside[a][0]:+6.1f} rms {inside[a][1]:5.1f} after-motion rms {after[a][1]:5.1f}"
            for a in "xy"
        )
        print(f"{name:28s} {cells}{stop}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
