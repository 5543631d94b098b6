"""Your own controller in 30 lines: a PID on every cylinder's stroke, on the arm stroke step.

A controller is an object with ``init(setup) -> state`` and ``step(state, observation) ->
(command, state)``; excavsim calls it every control period with the compiled plant in between.
This plain PID settles the 20-mm arm step (2 % band) in about 1.4 s; the paper's nonlinear PI
(the built-in servo) in 0.42 s. tests/test_examples.py checks both.

    .venv/bin/python examples/pid_stroke.py
    .venv/bin/excavsim run step-arm --controller examples/pid_stroke.py:StrokePID
"""

import numpy as np

import excavsim


class StrokePID:
    commands = "valve"  # the command: three valve voltages [V]

    def __init__(self, kp=(100.0, 160.0, 200.0), ki=(400.0, 800.0, 1000.0), kd=(2.0, 2.0, 2.0)):
        self.kp, self.ki, self.kd = (np.asarray(g, dtype=float) for g in (kp, ki, kd))

    def init(self, setup):
        # integral preset so that the first command is the holding command u0 (bumpless start)
        return {"integral": np.asarray(setup.u0) / self.ki, "dt": setup.params.period}

    def step(self, state, obs):
        error = obs.reference.stroke - obs.stroke  # [m]
        integral = state["integral"] + error * state["dt"]
        u = self.kp * error + self.ki * integral - self.kd * obs.stroke_rate
        return u, {**state, "integral": integral}


def main():
    scenario = excavsim.load_scenario("step-arm")
    pid = excavsim.simulate(scenario, controller=StrokePID()).metrics()
    builtin = excavsim.simulate(scenario).metrics()
    return {"pid": pid["settling_time_2pct_s"], "built-in": builtin["settling_time_2pct_s"]}


if __name__ == "__main__":
    print(main())
