"""Does throttling the arm valve's outflow stop its head chamber cavitating? A short excavsim study.

Late in the paper's levelling task the arm extends under an over-running load. On the machine of
the engineering basis (docs/basis.md: every piston leaking C_tp = 3e-11 m^3/(s Pa), a lumped valve
null flow-pressure gain, and its servo gains K_p 100, 160, 200 V/m, K_i 800, 2560, 3200 V/(m s))
the arm's head chamber drains across the piston and sits at the model's cavitation floor with the
symmetric valve of docs/basis.md §1.3. A valve whose edge to tank is smaller than its edge from
supply (meter-out ratio r < 1, the machine file's ``meter_out_ratio``) keeps pressure on the
meter-in side. This script runs the task for a few ratios and measures the time at the floor, the
late force oscillation and the machine's force error. Measured (r = 1 / 0.5): 37 / 10 % at the
floor, F_x peak to peak 34.7 / 19.7 N, RMS error 3.13 / 1.77 N.

The built-in machine has a sealed piston (C_tp = 1e-13) and designed servos: its head chamber
never reaches the floor on this task (``study(basis=False)``: 0 % at every ratio), and throttling
then only costs force accuracy (RMS error 0.63 N at r = 1, 2.14 N at r = 0.5).

    .venv/bin/python examples/meter_out_study.py

tests/test_examples.py runs it and checks the numbers it returns.
"""

from __future__ import annotations

import numpy as np

import excavsim

BASIS_LEAKAGE = 3e-11  # [m^3/(s Pa)], C_tp of docs/basis.md, every joint
BASIS_SERVO = {  # docs/basis.md §9.6, without pressure feedback
    "proportional_gain": np.array([100.0, 160.0, 200.0]),  # [V/m]
    "integral_gain": np.array([800.0, 2560.0, 3200.0]),  # [V/(m s)]
    "feedforward_gain": np.array([0.040, 0.0063, 0.0032]),  # [s^2]
    "pressure_feedback_gain": np.zeros(3),  # [V/Pa]
}


def basis_machine(scenario):
    """``scenario`` on the machine and servos of the engineering basis (the module docstring)."""
    for joint in ("boom", "arm", "bucket"):
        scenario = scenario.with_value(f"machine.{joint}.leakage", BASIS_LEAKAGE)
    return scenario.replace(**{f"controller__servo__{k}": v for k, v in BASIS_SERVO.items()})


def study(ratios=(1.0, 0.7, 0.5, 0.35), basis=True) -> dict[float, dict[str, float]]:
    """Per arm meter-out ratio: % of [6, 8.5] s with the arm head chamber at the floor, peak to
    peak of F_x on [7, 8.5] s [N], RMS of F_x - F_d,x on [2, 8] s [N], RMS contour error [mm];
    ``basis``: on the machine of the engineering basis, else on the built-in one."""
    base = excavsim.load_scenario("paper-levelling")
    if basis:
        base = basis_machine(base)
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
    for basis in (True, False):
        print("the machine of docs/basis.md" if basis else "the built-in machine")
        print("arm r   at floor [%]   F_x p-p [N]   F_x RMS error [N]   contour RMS [mm]")
        for r, row in study(basis=basis).items():
            print(
                f"{r:5g}   {row['at_floor_pct']:12.0f}   {row['force_x_peak_to_peak_N']:11.1f}   "
                f"{row['force_x_rms_error_N']:17.2f}   {row['contour_error_rms_mm']:16.2f}"
            )
