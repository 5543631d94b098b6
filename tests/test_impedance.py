"""Force-tracking admittance (Eqs. 19-21 [C]): fixed point, adaptive-law indexing, stability."""

from __future__ import annotations

import math

import numpy as np
import pytest

from excavsim.control import impedance
from excavsim.control.trajectory import paper_line

DELTA = 0.004
F_D = np.array([-5.0, -10.0])  # [N] paper section 4
MODE_A = dict(mass=400.0, damping=1200.0, adaptation_gain=0.005)  # docs/basis.md §9.7
MODE_B = dict(mass=10.0, damping=300.0, adaptation_gain=0.2)


def simulate(gains, t_end, env_stiffness, env_damping, path=None, use_env_acceleration=True):
    """Admittance with ideal tracking (X = X_c) against F_e = K_e (X - X_e) + B_e (Xdot - Xdot_e).

    ``env_stiffness(t)`` and ``env_damping(t)`` return (2,) arrays; the environment lies on
    ``path`` (the paper's line by default) and its estimate is exact. Returns (t, F_e, states).
    """
    path = path or paper_line()
    params = impedance.ImpedanceParams(period=DELTA, **gains)
    state = impedance.init(path.position(0.0))
    times = np.arange(0.0, t_end, DELTA)
    forces, states = np.empty((times.size, 2)), []
    for k, t in enumerate(times):
        x_e, xd_e, xdd_e = path.position(t), path.velocity(t), path.acceleration(t)
        force = env_stiffness(t) * (state.position - x_e) + env_damping(t) * (state.velocity - xd_e)
        acc_estimate = xdd_e if use_env_acceleration else np.zeros(2)
        _, state = impedance.step(params, state, xd_e, acc_estimate, F_D, force)
        forces[k] = force
        states.append(state)
    return times, forces, states


def constant_env(t):
    return np.array([1000.0, 1000.0])


def constant_env_damping(t):
    return np.array([100.0, 100.0])


def well_posed_stiffness(t):
    """docs/basis.md §6.2 well-posed variant: k_ey = 1000 + 500 sin(pi t / 6)."""
    return np.array([1000.0, 1000.0 + 500.0 * math.sin(math.pi * t / 6.0)])


def well_posed_damping(t):
    return np.array([100.0, 100.0 + 50.0 * math.sin(math.pi * t / 6.0)])


def test_force_converges_to_desired_on_a_static_environment_mode_a():
    # Mode A gains: slow outer loop (dominant poles -0.31 +- 1.04j rad/s).
    t, force, states = simulate(MODE_A, 40.0, constant_env, constant_env_damping)
    np.testing.assert_allclose(force[-1], F_D, rtol=1e-3)
    # At the fixed point the tip sits F_d / K_e into the environment and w returns to zero.
    end = paper_line().position(40.0)
    np.testing.assert_allclose(states[-1].position - end, F_D / 1000.0, rtol=1e-3)
    np.testing.assert_allclose(states[-1].adaptive_offset, 0.0, atol=1e-5)


def test_force_tracks_desired_on_the_moving_time_varying_environment_mode_b():
    t, force, _ = simulate(MODE_B, 8.5, well_posed_stiffness, well_posed_damping)
    window = (t >= 2.0) & (t <= 8.0)  # docs/basis.md §8.1 scoring window
    err = force[window] - F_D
    assert np.all(np.sqrt(np.mean(err**2, axis=0)) < 0.02 * np.abs(F_D))


def test_environment_acceleration_term_matters_while_the_environment_accelerates():
    # [C] Eq. (21): without Xdd_e the force error during the motion is much larger.
    kwargs = dict(env_stiffness=constant_env, env_damping=constant_env_damping)
    t, with_term, _ = simulate(MODE_B, 8.5, **kwargs)
    _, without_term, _ = simulate(MODE_B, 8.5, use_env_acceleration=False, **kwargs)
    window = (t >= 1.0) & (t <= 8.0)
    rms_with = np.sqrt(np.mean((with_term[window] - F_D) ** 2))
    rms_without = np.sqrt(np.mean((without_term[window] - F_D) ** 2))
    assert rms_with < 0.1 * rms_without


def test_adaptive_law_uses_the_previous_force_error():
    # Eq. (20): the w in V at tick k holds force errors up to k-1; the state carries w_{k+1}.
    params = impedance.ImpedanceParams(period=DELTA, **MODE_B)
    state = impedance.init(np.zeros(2))
    measured = np.array([3.0, -4.0])
    acc, new = impedance.step(params, state, np.zeros(2), np.zeros(2), F_D, measured)
    np.testing.assert_allclose(acc, (F_D - measured) / 10.0)  # w_0 = 0 in V
    np.testing.assert_allclose(new.adaptive_offset, 0.2 * (F_D - measured) / 300.0)
    np.testing.assert_allclose(new.velocity, acc * DELTA)
    np.testing.assert_allclose(new.position, acc * DELTA**2)  # semi-implicit Euler


def one_axis_map(mass, damping, eta, k_e, b_e):
    """The admittance step with ideal tracking as a linear map on (X_c, Xdot_c, w), X_e = 0."""
    params = impedance.ImpedanceParams(mass, damping, eta, DELTA, n_axes=1)
    columns = []
    for basis in np.eye(3):
        state = impedance.ImpedanceState(basis[:1], basis[1:2], basis[2:])
        force = k_e * state.position + b_e * state.velocity
        _, new = impedance.step(params, state, np.zeros(1), np.zeros(1), np.zeros(1), force)
        columns.append([new.position[0], new.velocity[0], new.adaptive_offset[0]])
    return np.array(columns).T


@pytest.mark.parametrize(
    ("gains", "stable"),
    [
        (MODE_A, True),
        (dict(MODE_A, adaptation_gain=0.05), False),
        (dict(MODE_A, adaptation_gain=0.2), False),  # Mode A cannot use it: docs/basis.md §4.9
        (MODE_B, True),
    ],
)
def test_characteristic_polynomial_matches_the_discrete_loop(gains, stable):
    k_e, b_e = 1000.0, 100.0
    poly = impedance.ideal_tracking_polynomial(
        gains["mass"], gains["damping"], gains["adaptation_gain"], DELTA, k_e, b_e
    )
    poles = np.sort_complex(np.roots(poly))
    eig = np.linalg.eigvals(
        one_axis_map(gains["mass"], gains["damping"], gains["adaptation_gain"], k_e, b_e)
    )
    discrete_poles = np.sort_complex(np.log(eig.astype(complex)) / DELTA)
    np.testing.assert_allclose(discrete_poles, poles, rtol=0.05)
    assert (np.max(poles.real) < 0.0) == stable
    assert (np.max(np.abs(eig)) < 1.0) == stable


def test_routh_limit_of_mode_a_gains():
    # (B + B_e)(K_e + r B_e) > M r K_e with r = eta / delta: eta < 0.0193 for M = 400, B = 1200.
    m, b, k_e, b_e = 400.0, 1200.0, 1000.0, 100.0
    rate_limit = (b + b_e) * k_e / (m * k_e - (b + b_e) * b_e)
    eta_limit = rate_limit * DELTA
    assert eta_limit == pytest.approx(0.01926, abs=1e-4)
    for eta, stable in [(0.9 * eta_limit, True), (1.1 * eta_limit, False)]:
        poles = np.roots(impedance.ideal_tracking_polynomial(m, b, eta, DELTA, k_e, b_e))
        assert (np.max(poles.real) < 0.0) == stable


def test_mode_a_gains_with_eta_0_2_diverge_in_simulation():
    gains = dict(MODE_A, adaptation_gain=0.2)
    _, force, _ = simulate(gains, 15.0, constant_env, constant_env_damping)
    assert np.max(np.abs(force[-500:] - F_D)) > 100.0 * np.max(np.abs(F_D))


def test_position_branch_eq21():
    v = impedance.position_control_acceleration(
        np.array([0.1, -0.2]), np.array([0.01, 0.02]), np.array([0.001, -0.003]), 25.0, 10.0
    )
    np.testing.assert_allclose(v, [0.1 + 0.1 + 0.025, -0.2 + 0.2 - 0.075])


def test_invalid_parameters_are_refused():
    with pytest.raises(ValueError):
        impedance.ImpedanceParams(mass=0.0, damping=300.0, adaptation_gain=0.2, period=DELTA)
    with pytest.raises(ValueError):
        impedance.ImpedanceParams(mass=10.0, damping=300.0, adaptation_gain=-0.1, period=DELTA)
