"""Levelling on a fixed ground, and what friction does to the paper's force loop.

The built-in ``fixed-ground-levelling`` draws the tip 2 m along a terrain line (slope 1 in 10)
fixed in the world, pressing 2 kN into it along its normal (docs/parts/hydraulics_environment.md,
"Fixed ground"). This script runs it for a few friction coefficients and measures the normal force
(the reference model's, on which Mode B closes its loop, and the machine's) and how far the tip
follows the path along the ground.

Frictionless, the force is held and the tip follows the path. With friction it does not: the
paper's impedance regulates the force on both world axes, and on the ground the tangential force
is the friction mu F_n tanh(v_t / v_s), set by the slip and not by the tip's position; its error
against F_d (which has no tangential part) drives the adaptive offset w until the slip, and so the
friction, is nearly gone. The tip stays near its start.

    .venv/bin/python examples/fixed_ground.py

tests/test_examples.py runs it and checks the numbers it returns.
"""

from __future__ import annotations

import numpy as np

import excavsim


def study(frictions=(0.0, 0.1, 0.3)) -> dict[float, dict[str, float]]:
    """Per friction coefficient, on the force window [2, 8] s: RMS and mean of the normal force
    error F_n - F_d,n of the reference model and of the machine [N]; and on the tracking window
    the RMS tracking error along the path [mm] and the distance the tip travelled along x [m]."""
    base = excavsim.load_scenario("fixed-ground-levelling")
    ground = base.contact()
    assert ground is not None
    a, b = ground.profile[0], ground.profile[-1]
    inward = np.array([b[1] - a[1], -(b[0] - a[0])]) / np.hypot(*(b - a))  # into the ground
    desired = float(base.desired_force @ inward)
    table = {}
    for mu in frictions:
        result = excavsim.simulate(base.with_value("environment.friction_coefficient", mu))
        t = result.t
        window = (t >= 2.0) & (t <= 8.0)
        row: dict[str, float] = {}
        for name, prefix in (("model", "model_force"), ("machine", "force")):
            f = np.column_stack([result[f"{prefix}_x"], result[f"{prefix}_y"]])[window] @ inward
            row[f"{name}_rms_error_N"] = float(np.sqrt(np.mean((f - desired) ** 2)))
            row[f"{name}_mean_error_N"] = float(np.mean(f - desired))
        metrics = result.metrics()
        row["along_path_error_rms_mm"] = metrics["tracking_error_rms_mm"]["along_path"]
        row["travel_x_m"] = float(result["tip_x"][0] - result["tip_x"][-1])
        table[mu] = row
    return table


if __name__ == "__main__":
    print(
        "  mu   model F_n RMS / mean [N]   machine F_n RMS / mean [N]   along-path RMS [mm]   "
        "travel [m]"
    )
    for mu, row in study().items():
        print(
            f"{mu:4g}   {row['model_rms_error_N']:12.1f} / {row['model_mean_error_N']:6.1f}   "
            f"{row['machine_rms_error_N']:14.1f} / {row['machine_mean_error_N']:6.1f}   "
            f"{row['along_path_error_rms_mm']:19.0f}   {row['travel_x_m']:10.2f}"
        )
