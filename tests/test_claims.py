"""The paper's three claims as measured behaviour, on short runs, each direction with a margin.

These pin what `excavsim reproduce` reports (see docs/reproduction.md), so a change in the model or
the controllers that turns a verdict shows up here first.
"""

from __future__ import annotations

import numpy as np
import pytest

from excavsim.analysis import metrics
from excavsim.config.scenario import load_scenario
from excavsim.paper.reproduce import RunKind, RunSpec, build_scenario
from excavsim.sim.backend import Backend
from excavsim.sim.simulate import simulate


def _run(scenario):
    result = simulate(scenario, Backend.COMPILED)
    assert result.ok, result.stop
    return result


def _window(result, lo, hi):
    return (result.t >= lo) & (result.t <= hi)


def test_force_tracking_converges_on_the_reference_model():
    """Claim 1 (quick levelling, 3 s): model force within half the claim's thresholds on [2, 3] s."""
    scenario = build_scenario(RunSpec("q", "paper-levelling", RunKind.LEVELLING), quick=True)
    result = _run(scenario)
    w = _window(result, 2.0, 3.0)
    for axis in ("x", "y"):
        error = result[f"model_force_{axis}"][w] - result[f"desired_force_{axis}"][w]
        desired = abs(result[f"desired_force_{axis}"][0])
        assert abs(np.mean(error)) < 0.05 * desired
        assert np.sqrt(np.mean(error**2)) < 0.10 * desired


@pytest.mark.parametrize(("joint", "factor"), [("arm", 0.8), ("boom", 0.95)])
def test_nonlinear_pi_settles_faster_than_linear_pi(joint, factor):
    """Claim 3 with the servos the file designs (same K_p, K_i, K_ff, K_pf for both): NPI's 2 %
    settling time is below ``factor`` x the linear PI's (measured arm 0.79 vs 1.10 s, boom 1.56 vs
    1.78 s), and it overshoots less than half as much (arm 2.8 vs 39 %, boom 10 vs 35 %)."""
    times, peaks = {}, {}
    for kind in ("npi", "pi"):
        scenario = load_scenario(f"step-{joint}").with_value("controller.servo.kind", kind)
        result = _run(scenario)
        step = scenario.stroke_step
        stroke = result[f"stroke_{joint}"]
        times[kind] = metrics.settling_time(
            result.t, stroke, stroke[0] + step.size, step.size, 0.02, step.time
        )
        peaks[kind] = metrics.overshoot(
            stroke[result.t >= step.time], stroke[0], stroke[0] + step.size
        )
    assert np.isfinite(times["npi"])
    assert times["npi"] < factor * times["pi"], times
    assert peaks["npi"] < 0.5 * peaks["pi"], peaks


def _levelling_errors(gains_scale: float, compensate: bool):
    """RMS contour and tracking errors [m] on [1, 8.5] s of paper-levelling-wellposed (its outer
    loop on), its designed K_p and K_i x ``gains_scale``."""
    s = load_scenario("paper-levelling-wellposed")
    servo = s.controller.servo
    s = s.with_value(
        "controller.servo.proportional_gain", (gains_scale * servo.proportional_gain).tolist()
    ).with_value("controller.servo.integral_gain", (gains_scale * servo.integral_gain).tolist())
    s = s.with_value("controller.contour.enabled", compensate)
    r = _run(s)
    window = (1.0, 8.5)
    contour = metrics.rms(r.t, r["contour_error"], window)
    tracking = metrics.rms(r.t, np.hypot(r["ref_x"] - r["tip_x"], r["ref_y"] - r["tip_y"]), window)
    return contour, tracking


def test_contour_compensation_helps_a_lagging_servo():
    """Claim 2's mechanism: with half the designed servo gains the servo lags (~8 mm of servo
    contour error) and W = (0.2, 0.3) lowers the RMS contour error by > 5 % and the tracking error
    by > 1 % (measured 5.08 vs 6.14 mm, 14.70 vs 15.42 mm)."""
    c_on, t_on = _levelling_errors(0.5, True)
    c_off, t_off = _levelling_errors(0.5, False)
    assert c_on < 0.95 * c_off, (c_on, c_off)
    assert t_on < 0.99 * t_off, (t_on, t_off)


def test_contour_compensation_does_not_help_the_stiff_servo():
    """With the designed servo gains the servo lags < 1 mm (0.57 mm of servo contour error), so
    compensation changes the RMS contour error by less than 0.1 mm and does not lower it by more
    than 1 % (measured 4.16 vs 4.10 mm; on paper-levelling, where `excavsim reproduce` judges the
    claim, 18.06 vs 18.09 mm: it holds by 0.03 mm)."""
    c_on, _ = _levelling_errors(1.0, True)
    c_off, _ = _levelling_errors(1.0, False)
    assert abs(c_on - c_off) < 1e-4
    assert c_on > 0.99 * c_off
