"""Metrics against analytic values: RMS of a sine, step-response settling time and overshoot."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from excavsim.analysis import metrics


def test_rms_and_mean_of_a_sine_over_whole_periods():
    t = np.linspace(0.0, 4.0, 4001)  # 2 Hz: 8 periods
    amplitude = 3.0
    y = amplitude * np.sin(2.0 * math.pi * 2.0 * t)
    assert metrics.rms(t, y) == pytest.approx(amplitude / math.sqrt(2.0), rel=1e-9)
    assert metrics.mean(t, y) == pytest.approx(0.0, abs=1e-12)
    assert metrics.rms(t, y + 1.0) == pytest.approx(math.sqrt(amplitude**2 / 2.0 + 1.0), rel=1e-9)
    # window [1, 2] s holds 2 periods
    assert metrics.rms(t, y, window=(1.0, 2.0)) == pytest.approx(
        amplitude / math.sqrt(2.0), rel=1e-9
    )


def test_rms_is_time_weighted_on_a_non_uniform_grid():
    rng = np.random.default_rng(2)
    t = np.sort(np.concatenate([[0.0, 1.0], rng.uniform(0.0, 1.0, 5000)]))
    assert metrics.rms(t, t) == pytest.approx(1.0 / math.sqrt(3.0), rel=1e-5)  # sqrt(int_0^1 t^2)


def test_rms_per_column():
    t = np.linspace(0.0, 1.0, 11)
    y = np.column_stack([np.full(11, 2.0), np.full(11, -3.0)])
    np.testing.assert_allclose(metrics.rms(t, y), [2.0, 3.0])


def test_running_rms():
    t = np.linspace(0.0, 2.0, 2001)
    np.testing.assert_allclose(metrics.running_rms(t, np.full_like(t, -0.5)), 0.5)
    y = np.sin(2.0 * math.pi * t)
    run = metrics.running_rms(t, y)
    assert run[0] == 0.0
    assert run[1000] == pytest.approx(math.sqrt(0.5), rel=1e-6)  # after one whole period
    assert run[-1] == pytest.approx(metrics.rms(t, y))
    ramp = metrics.running_rms(t, t)
    # sqrt(t^2 / 3), up to the trapezoidal error near t = 0
    np.testing.assert_allclose(ramp[100:], t[100:] / math.sqrt(3.0), rtol=1e-4)


def first_order_step(t, tau):
    return 1.0 - np.exp(-t / tau)


@pytest.mark.parametrize(("band", "log_arg"), [(0.02, 50.0), (0.05, 20.0)])
def test_settling_time_of_a_first_order_step(band, log_arg):
    tau = 0.3
    t = np.arange(0.0, 5.0, 1e-3)
    y = first_order_step(t, tau)
    assert metrics.settling_time(t, y, 1.0, 1.0, band) == pytest.approx(
        tau * math.log(log_arg), abs=1e-5
    )
    assert metrics.overshoot(y, 0.0, 1.0) == 0.0


def second_order_step(t, zeta, omega):
    wd = omega * math.sqrt(1.0 - zeta**2)
    return 1.0 - np.exp(-zeta * omega * t) * (
        np.cos(wd * t) + zeta / math.sqrt(1.0 - zeta**2) * np.sin(wd * t)
    )


def exact_settling_time(zeta, omega, band):
    """Last time |y - 1| = band, from the continuous response: bracket the last band exit."""
    envelope_end = -math.log(band * math.sqrt(1.0 - zeta**2)) / (zeta * omega)  # after: inside

    def excess(t):
        return abs(second_order_step(t, zeta, omega) - 1.0) - band

    grid = np.linspace(0.0, envelope_end, 200001)
    values = np.abs(second_order_step(grid, zeta, omega) - 1.0) - band
    j = np.nonzero(values > 0.0)[0][-1]
    return brentq(excess, grid[j], grid[j + 1], xtol=1e-12)


@pytest.mark.parametrize("zeta", [0.2, 0.5, 0.7])
@pytest.mark.parametrize("band", [0.02, 0.05])
def test_settling_time_and_overshoot_of_a_second_order_step(zeta, band):
    omega, step_time, height, start = 4.0, 0.5, 0.02, 0.1  # a 20 mm step from 0.1 m at 0.5 s
    t = np.arange(0.0, 10.0, 1e-3)
    y = start + height * np.where(
        t >= step_time, second_order_step(t - step_time, zeta, omega), 0.0
    )
    ts = metrics.settling_time(t, y, start + height, height, band, step_time=step_time)
    assert ts == pytest.approx(exact_settling_time(zeta, omega, band), abs=2e-4)
    expected_os = 100.0 * math.exp(-zeta * math.pi / math.sqrt(1.0 - zeta**2))
    assert metrics.overshoot(y[t >= step_time], start, start + height) == pytest.approx(
        expected_os, rel=1e-4
    )
    summary = metrics.step_response_metrics(t, y, start, start + height, step_time)
    assert summary.overshoot_pct == pytest.approx(expected_os, rel=1e-4)
    if band == 0.02:
        assert summary.settling_time_2pct == pytest.approx(ts)
    else:
        assert summary.settling_time_5pct == pytest.approx(ts)


def test_downward_step_overshoot_and_settling():
    t = np.arange(0.0, 6.0, 1e-3)
    y = 1.0 - second_order_step(t, 0.3, 5.0)  # step from 1 to 0
    assert metrics.overshoot(y, 1.0, 0.0) == pytest.approx(
        100.0 * math.exp(-0.3 * math.pi / math.sqrt(1 - 0.09)), rel=1e-4
    )
    assert metrics.settling_time(t, y, 0.0, -1.0, 0.05) == pytest.approx(
        exact_settling_time(0.3, 5.0, 0.05), abs=2e-4
    )


def test_settling_time_edge_cases():
    t = np.linspace(0.0, 1.0, 101)
    assert metrics.settling_time(t, np.ones_like(t), 1.0, 1.0) == 0.0  # never leaves the band
    assert metrics.settling_time(t, t, 2.0, 2.0) == math.inf  # still outside at the end


def test_tracking_force_stroke_and_contour_errors():
    t = np.linspace(0.0, 2.0, 2001)
    reference = np.column_stack([np.zeros_like(t), np.zeros_like(t)])
    actual = np.column_stack([np.full_like(t, 0.003), np.full_like(t, -0.004)])
    result = metrics.tracking_error_rms(t, reference, actual)
    np.testing.assert_allclose(result.per_axis, [0.003, 0.004])
    assert result.norm == pytest.approx(0.005)

    force = np.column_stack([-5.0 + np.sin(2 * math.pi * t), np.full_like(t, -9.0)])
    stats = metrics.force_error_stats(t, force, np.array([-5.0, -10.0]), window=(0.0, 2.0))
    np.testing.assert_allclose(stats.mean, [0.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(stats.rms, [math.sqrt(0.5), 1.0], rtol=1e-9)

    strokes = np.column_stack([np.full_like(t, 0.6), np.full_like(t, 0.3), np.full_like(t, 0.4)])
    np.testing.assert_allclose(
        metrics.stroke_error_rms(t, strokes, strokes - [0.001, -0.002, 0.0]), [0.001, 0.002, 0.0]
    )

    # points 1 cm above the paper's line: contour error +0.01 m everywhere
    line = np.array([[6.0, 1.5], [4.5, 0.0]])
    along = np.linspace(0.0, 1.0, t.size)[:, None]
    normal = np.array([math.sqrt(0.5), -math.sqrt(0.5)])
    points = line[0] + along * (line[1] - line[0]) - 0.01 * normal
    assert metrics.contour_error_rms(t, points, line) == pytest.approx(0.01)


def test_bad_inputs_are_refused():
    t = np.linspace(0.0, 1.0, 11)
    with pytest.raises(ValueError, match="window"):
        metrics.rms(t, t, window=(2.0, 3.0))
    with pytest.raises(ValueError, match="increasing"):
        metrics.rms(t[::-1], t)
    with pytest.raises(ValueError, match="match"):
        metrics.rms(t, t[:5])
