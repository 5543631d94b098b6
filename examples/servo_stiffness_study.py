"""When does contour compensation pay off? A study in ten lines of excavsim.

The paper claims that contour compensation (W1 = 0.2, W2 = 0.3) lowers the contour and tracking
errors of the levelling task. excavsim measures that it does not with the stiff stroke servos of
docs/basis.md §9.6, and that it does once the servos lag their references. This script shows it: it
softens the servo gains and runs the well-posed levelling task with and without compensation.

    .venv/bin/python examples/servo_stiffness_study.py

tests/test_examples.py runs it and checks the numbers it returns.
"""

from __future__ import annotations

import excavsim

BASIS_KP = [100.0, 160.0, 200.0]  # [V/m], docs/basis.md §9.6
BASIS_KI = [800.0, 2560.0, 3200.0]  # [V/(m s)]


def study(scales=(1.0, 0.5, 0.25)) -> dict[float, dict[str, float]]:
    """RMS contour error [mm] with and without compensation, for servo gains x ``scale``."""
    base = excavsim.load_scenario("paper-levelling-wellposed")
    table = {}
    for scale in scales:
        s = base.with_value("controller.servo.proportional_gain", [scale * k for k in BASIS_KP])
        s = s.with_value("controller.servo.integral_gain", [scale * k for k in BASIS_KI])
        row = {}
        for on in (True, False):
            result = excavsim.simulate(s.with_value("controller.contour.enabled", on))
            row["with" if on else "without"] = result.metrics()["contour_error_rms_mm"]
        table[scale] = row
    return table


if __name__ == "__main__":
    print("servo gains x   RMS contour error with / without compensation [mm]")
    for scale, row in study().items():
        print(f"{scale:>12g}   {row['with']:7.2f} / {row['without']:7.2f}")
