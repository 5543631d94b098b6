"""Does throttling the arm valve's outflow stop its head chamber cavitating? A short excavsim study.

Late in the paper's levelling task the arm extends under an over-running load, and with the
symmetric valve of docs/basis.md §1.3 its head chamber sits at the model's cavitation floor
(docs/reproduction.md). A valve whose edge to tank is smaller than its edge from supply (meter-out
ratio r < 1, the machine file's ``meter_out_ratio``) keeps pressure on the meter-in side. This
script runs the task for a few ratios and measures the time at the floor, the late force oscillation
and the machine's force error.

    .venv/bin/python examples/meter_out_study.py

tests/test_examples.py runs it and checks the numbers it returns.
"""

from __future__ import annotations

import numpy as np

import excavsim


def study(ratios=(1.0, 0.7, 0.5, 0.35)) -> dict[float, dict[str, float]]:
    """Per arm meter-out ratio: % of [6, 8.5] s with the arm head chamber at the floor, peak to
    peak of F_x on [7, 8.5] s [N], RMS of F_x - F_d,x on [2, 8] s [N], RMS contour error [mm]."""
    base = excavsim.load_scenario("paper-levelling")
    floor = base.machine.minimum_pressure
    desired_x = base.desired_force[0]  # F_d,x [N]
    table = {}
    for r in ratios:
        result = excavsim.simulate(base.with_value("machine.arm.meter_out_ratio", r))
        t, force_x = result.t, result["force_x"]
        late, scoring = (t > 6.0) & (t < 8.5), (t >= 2.0) & (t <= 8.0)
        table[r] = {
            "at_floor_pct": 100.0 * float(np.mean(result["p_head_arm"][late] <= floor * 1.0001)),
            "force_x_peak_to_peak_N": float(np.ptp(force_x[(t > 7.0) & (t < 8.5)])),
            "force_x_rms_error_N": float(np.sqrt(np.mean((force_x[scoring] - desired_x) ** 2))),
            "contour_error_rms_mm": result.metrics()["contour_error_rms_mm"],
        }
    return table


if __name__ == "__main__":
    print("arm r   at floor [%]   F_x p-p [N]   F_x RMS error [N]   contour RMS [mm]")
    for r, row in study().items():
        print(
            f"{r:5g}   {row['at_floor_pct']:12.0f}   {row['force_x_peak_to_peak_N']:11.1f}   "
            f"{row['force_x_rms_error_N']:17.2f}   {row['contour_error_rms_mm']:16.2f}"
        )
