"""When does contour compensation pay off? A study in ten lines of excavsim.

The paper claims that contour compensation (W1 = 0.2, W2 = 0.3) lowers the contour and tracking
errors of the levelling task. It acts on the servos' lag only: with the stroke servos the scenario
designs (`excavsim tune`: GM >= 6 dB, PM >= 45 deg; they lag their command by ~0.6 mm) it changes
the RMS contour error by 0.05 mm, and once the servos lag (gains halved: ~8 mm) it lowers it by a
sixth. This script shows it: it scales the servo gains of the well-posed levelling task and runs
it with and without compensation. Measured (with / without, mm): x 1 4.16 / 4.10,
x 0.5 5.08 / 6.14, x 0.25 10.98 / 13.48.

    .venv/bin/python examples/servo_stiffness_study.py

tests/test_examples.py runs it and checks the numbers it returns.
"""

from __future__ import annotations

import excavsim


def study(scales=(1.0, 0.5, 0.25)) -> dict[float, dict[str, float]]:
    """RMS contour error [mm] with and without compensation, the file's servo gains x ``scale``."""
    base = excavsim.load_scenario("paper-levelling-wellposed")
    kp, ki = base.controller.servo.proportional_gain, base.controller.servo.integral_gain
    table = {}
    for scale in scales:
        s = base.with_value("controller.servo.proportional_gain", (scale * kp).tolist())
        s = s.with_value("controller.servo.integral_gain", (scale * ki).tolist())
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
