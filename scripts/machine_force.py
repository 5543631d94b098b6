"""The machine's own contact force on the scoring window, per axis, in % of |F_d|.

For each scenario (default: the built-in ones with an environment), the mean and RMS error of the
machine's contact force (``force_x``, ``force_y``) against F_d on the scenario's force window, and
the RMS error after the motion, as docs/model.md quotes them:

    .venv/bin/python scripts/machine_force.py
    .venv/bin/python scripts/machine_force.py realistic-levelling --with controller.reference_timing=next-tick
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

import excavsim


def machine_force_errors(result, window) -> dict[str, tuple[float, float]]:
    """Per axis, (mean, RMS) error of the machine's force against F_d on ``window``, % of |F_d|."""
    t = result.t
    inside = (t >= window[0]) & (t <= window[1])
    out = {}
    for axis in "xy":
        desired = result[f"desired_force_{axis}"][inside]
        error = result[f"force_{axis}"][inside] - desired
        scale = float(np.mean(np.abs(desired)))
        out[axis] = (
            100.0 * float(np.mean(error)) / scale,
            100.0 * float(np.sqrt(np.mean(error**2))) / scale,
        )
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "scenarios", nargs="*", help="names or files (default: the built-ins in contact)"
    )
    parser.add_argument("--with", dest="changes", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args()
    names = args.scenarios or [
        n for n in excavsim.builtin_scenarios() if excavsim.load_scenario(n).environment.enabled
    ]
    for name in names:
        scenario = excavsim.load_scenario(name)
        for change in args.changes:
            key, value = change.split("=", 1)
            scenario = scenario.with_value(key, value)
        result = excavsim.simulate(scenario)
        inside = machine_force_errors(result, scenario.scoring.force)
        after = machine_force_errors(result, scenario.scoring.after_motion)
        stop = "" if result.stop is None else f"  stopped at {result.stop.time:.2f} s"
        cells = "  ".join(
            f"{a}: mean {inside[a][0]:+6.1f} rms {inside[a][1]:5.1f} after-motion rms {after[a][1]:5.1f}"
            for a in "xy"
        )
        print(f"{name:28s} {cells}{stop}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
