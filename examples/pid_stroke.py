"""Your own controller in 30 lines: a PI on every cylinder's stroke, on the arm stroke step.

A controller is an object with ``init(setup) -> state`` and ``step(state, observation) ->
(command, state)``; excavsim calls it every control period with the compiled plant in between.
The machine's pistons are sealed (C_tp = 1e-13 m^3/(s Pa)), so little damps the hydraulic mode
(zeta about 0.002 on the boom, 0.007 on the arm): this PI adds the dynamic pressure feedback of
the built-in servo, -K_pf times the high-passed load pressure p1 - (A2/A1) p2, with the gains
`excavsim tune` designed for step-arm. It settles the 20-mm arm step (2 % band) in 1.10 s (39 %
overshoot; without the pressure feedback it rings and never settles); the paper's nonlinear PI
(the built-in servo, the same gains) in 0.79 s. tests/test_examples.py checks both.

    .venv/bin/python examples/pid_stroke.py
    .venv/bin/excavsim run step-arm --controller examples/pid_stroke.py:StrokePID
"""

import numpy as np

import excavsim


class StrokePID:
    commands = "valve"  # the command: three valve voltages [V]

    def __init__(self, kp=(107, 141, 393), ki=(354, 812, 1560), kpf=(3.16e-7, 7.94e-8, 0), w=21.7):
        self.kp, self.ki, self.kpf = (np.asarray(g, dtype=float) for g in (kp, ki, kpf))
        self.w = w  # [rad/s], the high-pass corner of the pressure feedback

    def init(self, setup):
        m, dt = setup.scenario.machine, setup.params.period  # integral preset: u0 first (bumpless)
        return {"integral": np.asarray(setup.u0) / self.ki, "dt": dt, "low": None,
                "a": 1.0 - np.exp(-self.w * dt), "ratio": m.area_rod / m.area_head}  # fmt: skip

    def step(self, state, obs):
        error = obs.reference.stroke - obs.stroke  # [m]
        integral = state["integral"] + error * state["dt"]
        load = obs.p_head - state["ratio"] * obs.p_rod  # load pressure [Pa]
        low = load if state["low"] is None else state["low"] + state["a"] * (load - state["low"])
        u = self.kp * error + self.ki * integral - self.kpf * (load - low)
        return u, {**state, "integral": integral, "low": low}


def main():
    scenario = excavsim.load_scenario("step-arm")
    pid = excavsim.simulate(scenario, controller=StrokePID()).metrics()
    builtin = excavsim.simulate(scenario).metrics()
    return {"pid": pid["settling_time_2pct_s"], "built-in": builtin["settling_time_2pct_s"]}


if __name__ == "__main__":
    print(main())
