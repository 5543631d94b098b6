"""Force control on the machine itself: the outer force loop, with a sensor or without one.

``realistic-levelling`` draws the tip along the paper's line against a stiff ground (K_e = 2e5 N/m)
pressing F_d = (-1, -2) kN. In the paper architecture the impedance law tracks F_d on its rigid-body
reference model; the machine's own contact force is what a user of a real excavator cares about.
This script compares, on the force window [2, 8] s, the machine's force error (mean and RMS, in %
of |F_d| per axis):

* ``paper``: the paper's controller alone (no loop on the machine's force);
* ``outer-loop``: with ``[controller.force_feedback]``, k_F designed from the model;
* ``outer-loop, estimate``: the same loop fed by a force *estimated* from the chamber pressures
  (``[force_sensor] kind = "pressure-estimate"``), no force sensor at all;
* ``outer-loop, noisy sensor``: a tip sensor with 50 N of white noise through a 20 rad/s low-pass.

    .venv/bin/python examples/machine_force.py

tests/test_examples.py runs it and checks the numbers it returns.
"""

from __future__ import annotations

import numpy as np

import excavsim
from excavsim.analysis.scoring import machine_force_error_percent


def study(name: str = "realistic-levelling") -> dict[str, dict[str, tuple[float, float]]]:
    """Per variant, per axis: (mean, RMS) of the machine's force error [% of |F_d|]."""
    base = excavsim.load_scenario(name).with_value("controller.force_feedback.enabled", False)
    loop = base.with_value("controller.force_feedback.enabled", True)
    variants = {
        "paper": base,
        "outer-loop": loop,
        "outer-loop, estimate": loop.with_value("force_sensor.kind", "pressure-estimate"),
        "outer-loop, noisy sensor": loop.replace(
            force_sensor__noise=np.array([50.0, 50.0]), force_sensor__cutoff=20.0
        ),
    }
    table = {}
    for label, scenario in variants.items():
        result = excavsim.simulate(scenario)
        table[label] = machine_force_error_percent(result, scenario.scoring.force)
    return table


def main() -> dict[str, dict[str, tuple[float, float]]]:
    table = study()
    print("machine force error on [2, 8] s, mean / RMS in % of |F_d|")
    for label, axes in table.items():
        cells = "   ".join(f"{a}: {m:+6.1f} / {r:5.1f}" for a, (m, r) in axes.items())
        print(f"  {label:26s} {cells}")
    return table


if __name__ == "__main__":
    main()
