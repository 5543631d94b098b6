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


@pytest.mark.parametrize("joint", ["arm", "boom"])
def test_nonlinear_pi_settles_faster_than_linear_pi(joint):
    """Claim 3: NPI's 2 % settling time is under half the linear PI's (same K_p, K_i, K_ff)."""
    times = {}
    for kind in ("npi", "pi"):
        scenario = load_scenario(f"step-{joint}").with_value("controller.servo.kind", kind)
        result = _run(scenario)
        step = scenario.stroke_step
        stroke = result[f"stroke_{joint}"]
        times[kind] = metrics.settling_time(
            result.t, stroke, stroke[0] + step.size, step.size, 0.02, step.time
        )
    assert np.isfinite(times["npi"])
    assert times["npi"] < 0.5 * times["pi"], times


def _levelling_errors(gains_scale: float, compensate: bool):
    s = load_scenario("paper-levelling-wellposed")
    kp = [100.0 * gains_scale, 160.0 * gains_scale, 200.0 * gains_scale]
    ki = [800.0 * gains_scale, 2560.0 * gains_scale, 3200.0 * gains_scale]
    s = s.with_value("controller.servo.proportional_gain", kp).with_value(
        "controller.servo.integral_gain", ki
    )
    s = s.with_value("controller.contour.enabled", compensate)
    r = _run(s)
    window = (1.0, 8.5)
    contour = metrics.rms(r.t, r["contour_error"], window)
    tracking = metrics.rms(r.t, np.hypot(r["ref_x"] - r["tip_x"], r["ref_y"] - r["tip_y"]), window)
    return contour, tracking


def test_contour_compensation_helps_a_lagging_servo():
    """Claim 2's mechanism: with half the servo gains of docs/basis.md §9.6 the servo lags (~5 mm
    across the path) and W = (0.2, 0.3) lowers the RMS contour error by > 5 % and the tracking error
    by > 1 %."""
    c_on, t_on = _levelling_errors(0.5, True)
    c_off, t_off = _levelling_errors(0.5, False)
    assert c_on < 0.95 * c_off, (c_on, c_off)
    assert t_on < 0.99 * t_off, (t_on, t_off)


def test_contour_compensation_does_not_help_the_stiff_servo():
    """Claim 2 as measured with the gains of docs/basis.md §9.6: the servo lags < 1 mm, so
    compensation changes the RMS contour error by less than 0.1 mm (and does not lower it by more
    than 1 %)."""
    c_on, _ = _levelling_errors(1.0, True)
    c_off, _ = _levelling_errors(1.0, False)
    assert abs(c_on - c_off) < 1e-4
    assert c_on > 0.99 * c_off
