"""Stroke servo (Eq. 15): leak, equivalence with the linear PI, anti-windup, saturation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from excavsim.control import servo

DELTA = 0.004  # [s] docs/basis.md §4 and §9.8


def make_params(max_command: float = 10.0, leak: float = 0.05) -> servo.StrokeServoParams:
    """The gains of docs/basis.md §9.6 (boom, arm, bucket)."""
    return servo.StrokeServoParams(
        proportional_gain=[100.0, 160.0, 200.0],
        integral_gain=[800.0, 2560.0, 3200.0],
        feedforward_gain=[0.040, 0.0063, 0.0032],
        leak_constant=leak,
        period=DELTA,
        max_command=max_command,
    )


def run(params, errors, accelerations=None, integral=None):
    """Feed a sequence of stroke errors (reference = error, measured = 0); (commands, states)."""
    state = servo.init(params, integral)
    commands, states = [], []
    for k, e in enumerate(errors):
        acc = np.zeros(3) if accelerations is None else accelerations[k]
        u, state = servo.step(params, state, np.asarray(e, dtype=float), np.zeros(3), acc)
        commands.append(u)
        states.append(state)
    return np.array(commands), states


def test_first_tick_has_no_error_rate_and_no_leak():
    params = make_params(max_command=1e9)
    e = np.array([0.01, -0.02, 0.005])
    acc = np.array([0.1, 0.2, -0.3])
    u, state = servo.step(params, servo.init(params), e, np.zeros(3), acc)
    expected_integral = e * DELTA + params.feedforward_gain * acc * DELTA  # factor exactly 1
    np.testing.assert_allclose(state.integral, expected_integral, rtol=1e-15)
    np.testing.assert_allclose(
        u, params.proportional_gain * e + params.integral_gain * expected_integral
    )
    assert state.primed
    np.testing.assert_array_equal(state.previous_error, e)


def test_one_tick_matches_eq15_written_out():
    params = make_params(max_command=1e9)
    i_prev = np.array([1e-4, -2e-4, 3e-5])
    e_prev = np.array([0.010, 0.000, -0.004])
    e = np.array([0.012, -0.003, -0.001])
    acc = np.array([0.05, -0.1, 0.2])
    state = servo.StrokeServoState(integral=i_prev, previous_error=e_prev, primed=True)
    u, new = servo.step(params, state, e, np.zeros(3), acc, feedforward_command=0.5)
    edot = (e - e_prev) / DELTA
    a = 0.05
    expected = (i_prev + e * DELTA + params.feedforward_gain * acc * DELTA) * a / (a + edot**2)
    np.testing.assert_allclose(new.integral, expected, rtol=1e-14)
    np.testing.assert_allclose(
        u, params.proportional_gain * e + params.integral_gain * expected + 0.5, rtol=1e-14
    )


def test_integral_leaks_when_the_error_moves_fast():
    params = make_params(max_command=1e9)
    speed = 0.5  # error rate [m/s]: edot^2 = 0.25 >> a = 0.05, factor 1/6 per tick
    errors = [np.full(3, speed * DELTA * k) for k in range(50)]
    _, npi = run(params, errors)
    _, lin = run(params.linear(), errors)
    assert np.all(np.abs(npi[-1].integral) < 0.05 * np.abs(lin[-1].integral))


def test_integral_does_not_leak_when_the_error_moves_slowly():
    params = make_params(max_command=1e9)
    speed = 1e-3  # [m/s]: edot^2 / a = 2e-5 per tick
    errors = [np.full(3, 0.01 + speed * DELTA * k) for k in range(50)]
    _, npi = run(params, errors)
    _, lin = run(params.linear(), errors)
    np.testing.assert_allclose(npi[-1].integral, lin[-1].integral, rtol=1e-3)


@settings(max_examples=50, deadline=None)
@given(
    error=st.floats(-0.05, 0.05),
    leak=st.floats(1e-4, 10.0),
    ticks=st.integers(1, 30),
    acc=st.floats(-1.0, 1.0),
)
def test_equals_linear_pi_when_error_rate_is_zero(error, leak, ticks, acc):
    params = make_params(leak=leak)
    errors = [np.full(3, error)] * ticks
    accs = [np.full(3, acc)] * ticks
    u_npi, s_npi = run(params, errors, accs)
    u_lin, s_lin = run(params.linear(), errors, accs)
    np.testing.assert_array_equal(u_npi, u_lin)
    np.testing.assert_array_equal(s_npi[-1].integral, s_lin[-1].integral)


def test_linear_baseline_keeps_gains():
    params = make_params()
    lin = params.linear()
    assert lin.is_linear and not params.is_linear
    np.testing.assert_array_equal(lin.proportional_gain, params.proportional_gain)
    np.testing.assert_array_equal(lin.integral_gain, params.integral_gain)
    np.testing.assert_array_equal(lin.feedforward_gain, params.feedforward_gain)
    assert servo.leak_factor(np.array([1e3]), np.array([math.inf]))[0] == 1.0


def test_anti_windup_holds_integral_when_saturated_in_error_direction():
    params = make_params()
    errors = [np.array([0.5, -0.5, 0.5])] * 20  # K_p e alone is 50-100 V
    u, states = run(params, errors)
    np.testing.assert_array_equal(u[-1], [10.0, -10.0, 10.0])
    for s in states:
        np.testing.assert_array_equal(s.integral, np.zeros(3))


def test_integral_unwinds_when_error_opposes_saturated_command():
    params = make_params()
    wound = np.array([0.05, 0.05, 0.05])  # K_i I = 40-160 V: saturated positive
    errors = [np.full(3, -0.001)] * 5  # error now negative, command still saturated positive
    u, states = run(params, errors, integral=wound)
    np.testing.assert_array_equal(u[0], [10.0, 10.0, 10.0])
    assert np.all(states[-1].integral < wound)


@settings(max_examples=100, deadline=None)
@given(
    e=st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3),
    e_prev=st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3),
    integral=st.lists(st.floats(-0.1, 0.1), min_size=3, max_size=3),
    u_ff=st.floats(-20.0, 20.0),
)
def test_command_is_saturated(e, e_prev, integral, u_ff):
    params = make_params()
    state = servo.StrokeServoState(np.array(integral), np.array(e_prev), True)
    u, new = servo.step(params, state, np.array(e), np.zeros(3), np.zeros(3), u_ff)
    assert np.all(np.abs(u) <= params.max_command)
    unsat = params.proportional_gain * np.array(e) + params.integral_gain * new.integral + u_ff
    np.testing.assert_allclose(u, np.clip(unsat, -10.0, 10.0), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize(
    "change",
    [{"leak_constant": 0.0}, {"period": 0.0}, {"max_command": -1.0}, {"integral_gain": math.nan}],
)
def test_invalid_parameters_are_refused(change):
    kwargs = dict(
        proportional_gain=100.0,
        integral_gain=800.0,
        feedforward_gain=0.04,
        leak_constant=0.05,
        period=DELTA,
        max_command=10.0,
    )
    kwargs.update(change)
    with pytest.raises(ValueError):
        servo.StrokeServoParams(**kwargs)
