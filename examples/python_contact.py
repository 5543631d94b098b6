"""Your own ground in Python: a Hunt-Crossley soil under the levelling task, in the closed loop.

A contact model is any object with ``force(t, x, xdot, x_env, xdot_env) -> (fx, fy)``: the force
the bucket tip (at ``x``, moving at ``xdot``) exerts on the environment [N], which the scenario
places at ``x_env``. Here the paper's environment of Eq. (24) with Hunt & Crossley's nonlinear,
unilateral law on each axis instead of the linear spring-damper: with penetration d = X_e - X,
F = -k d^1.5 (1 + c ddot) while d > 0, else 0 (the soil pushes, never pulls). It runs in Python
(the plant then integrates in numpy, about 100x slower than the compiled models): fine for trying
a law out; docs/architecture.md says how to make it a compiled one. On this 3-s run the tip stays
in the soil and the reference model's force on [2, 3] s is about (-7, -15) N for F_d = (-5, -10) N:
the force loop, tuned for the linear spring, has not converged on the stiffening soil by then.
It runs the paper's controller (``paper-levelling``): the outer loop on the machine's force of
``paper-levelling-wellposed``, its gain designed for the linear spring, diverges on this soil
(NaN at t = 2.9 s).

    .venv/bin/python examples/python_contact.py
"""

import numpy as np

import excavsim


class HuntCrossley:
    def __init__(self, stiffness=1.0e4, damping=0.1):
        self.k, self.c = stiffness, damping  # [N/m^1.5], [s/m]

    def force(self, t, x, xdot, x_env, xdot_env):
        depth = np.asarray(x_env) - np.asarray(x)  # penetration per axis [m]
        rate = np.asarray(xdot_env) - np.asarray(xdot)
        push = self.k * np.maximum(depth, 0.0) ** 1.5 * (1.0 + self.c * rate)
        return -np.maximum(push, 0.0)  # the tip presses on the soil: F_e < 0 where it is in


def main(name="paper-levelling"):
    # the levelling task's first quarter at the paper's speed (as `excavsim reproduce --quick`)
    scenario = excavsim.load_scenario(name)
    start, end = np.asarray(scenario.path.points)
    for key, value in [
        ("path.points", [start.tolist(), (start + 0.25 * (end - start)).tolist()]),
        ("path.end_time", 2.5),
        ("timing.duration", 3.0),
    ]:
        scenario = scenario.with_value(key, value)
    result = excavsim.simulate(scenario, contact=HuntCrossley())
    keep = result.t >= 2.0
    return {
        "complete": result.ok,
        "model_force_mean_N": [float(np.mean(result[f"model_force_{a}"][keep])) for a in "xy"],
        "machine_force_mean_N": [float(np.mean(result[f"force_{a}"][keep])) for a in "xy"],
        "desired_force_N": [float(result[f"desired_force_{a}"][0]) for a in "xy"],
    }


if __name__ == "__main__":
    print(main())
