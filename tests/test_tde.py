"""Time-delay estimation (Eqs. 4, 22 [C]), Eq. (23) and the TDE stability check."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from excavsim.control import tde
from excavsim.control.trajectory import paper_line
from excavsim.model import dynamics, kinematics
from excavsim.model.machine import Machine

DELTA = 0.004
OMEGA_H = 1.0  # [rad/s] frequency of the known disturbance H(t) = h0 + h1 sin(omega t)


@pytest.fixture(scope="module")
def machine():
    return Machine.load("paper")


@pytest.fixture(scope="module")
def theta0(machine):
    return kinematics.inverse(machine, 6.0, 1.5, -math.pi / 2.0)


@pytest.fixture(scope="module")
def inertia0(machine, theta0):
    return dynamics.mass_matrix(machine, theta0)


def disturbance(t, h0, h1):
    return h0 + h1 * math.sin(OMEGA_H * t)


def simulate(d_true, d_tilde, delta, t_end, h0, h1, accel_command, ext_torque):
    """TDE on the rigid-body model D thetadd + H(t) = tau - tau_e with constant D, known H.

    The torque and the external torque are held over each tick; the motion over a tick is
    integrated exactly (H(t) sinusoidal). Returns times, H^ (N, 3), H(t_k) (N, 3), the measured
    angles (N, 3) and the actual mean acceleration over each tick (N, 3).
    """
    params = tde.TimeDelayParams(d_tilde, delta)
    d_inv = np.linalg.inv(d_true)
    q, qd = np.zeros(3), np.zeros(3)
    state = tde.init(q, torque=h0 + ext_torque(0.0), external_torque=ext_torque(0.0))  # at rest
    times = np.arange(0.0, t_end, delta)
    est, true, angles, accel = (np.empty((times.size, 3)) for _ in range(4))
    w = OMEGA_H
    for k, t in enumerate(times):
        tau_e = ext_torque(t)
        tau, state = tde.step(params, state, q, accel_command(t), tau_e)
        est[k], true[k], angles[k] = state.disturbance_estimate, disturbance(t, h0, h1), q
        net = tau - tau_e - h0
        once = h1 * (math.cos(w * t) - math.cos(w * (t + delta))) / w  # integral of h1 sin
        twice = h1 * (
            delta * math.cos(w * t) / w - (math.sin(w * (t + delta)) - math.sin(w * t)) / w**2
        )
        q = q + qd * delta + d_inv @ (net * delta**2 / 2.0 - twice)
        qd_new = qd + d_inv @ (net * delta - once)
        accel[k] = (qd_new - qd) / delta
        qd = qd_new
    return times, est, true, angles, accel


def smooth_command(t):
    return np.array([0.05, -0.1, 0.2]) * math.sin(2.0 * t)


def ext_torque(t):
    return np.array([2000.0, 500.0, 100.0]) * math.cos(0.5 * t)


@pytest.fixture(scope="module")
def known_h(machine, theta0):
    """H(t) = h0 + h1 sin(omega t): gravity at theta0 plus a bucket term (its gravity is ~0)."""
    h0 = dynamics.gravity(machine, theta0) + np.array([0.0, 0.0, 2000.0])
    return h0, 0.2 * h0


def test_estimate_recovers_known_disturbance_to_first_order(inertia0, known_h):
    h0, h1 = known_h
    worst = []
    for delta in (DELTA, DELTA / 2.0):
        t, est, true, _, _ = simulate(
            inertia0, inertia0, delta, 3.0, h0, h1, smooth_command, ext_torque
        )
        late = t > 0.5
        worst.append(np.max(np.abs(est[late] - true[late]), axis=0))
        # O(delta): a few ticks of the disturbance's rate of change
        assert np.all(worst[-1] < 3.0 * delta * OMEGA_H * np.abs(h1) + 1e-6 * np.abs(h0))
    ratio = worst[0] / worst[1]
    assert np.all((ratio > 1.6) & (ratio < 2.4))  # first order in delta


def test_estimate_with_inexact_inertia_contains_the_inertia_error(inertia0, known_h):
    # H^ = H + (D - D~) thetadd_{k-1} + O(delta)
    h0, h1 = known_h
    d_tilde = tde.scaled_diagonal_estimate(inertia0, 0.3)
    t, est, true, q, _ = simulate(inertia0, d_tilde, DELTA, 3.0, h0, h1, smooth_command, ext_torque)
    accel_prev = np.zeros_like(q)
    accel_prev[2:] = (q[2:] - 2.0 * q[1:-1] + q[:-2]) / DELTA**2
    corrected = est - accel_prev @ (inertia0 - d_tilde).T
    late = t > 1.0
    assert np.all(np.max(np.abs(corrected[late] - true[late]), axis=0) < 0.02 * np.abs(h1))


@pytest.mark.parametrize(("scale", "stable"), [(0.3, True), (1.0, False)])
def test_loop_stability_follows_the_spectral_radius(inertia0, known_h, scale, stable):
    h0, _ = known_h
    d_tilde = tde.scaled_diagonal_estimate(inertia0, scale)
    rho = tde.tde_spectral_radius(inertia0, d_tilde)
    assert (rho < 1.0) == stable
    command = np.array([0.05, -0.1, 0.2])
    with np.errstate(over="ignore", invalid="ignore"):
        _, _, _, _, accel = simulate(
            inertia0, d_tilde, DELTA, 1.0, h0, 0.0 * h0, lambda t: command, lambda t: np.zeros(3)
        )
    if stable:
        np.testing.assert_allclose(accel[-1], command, rtol=1e-6)  # fixed point: thetadd = U
    else:
        assert not np.all(np.abs(accel[-1]) < 1e3)


def test_torque_equals_the_incremental_form(inertia0):
    # Eq. (22): tau_k = tau_{k-1} + D~ (U - thetadd_{k-1}) + tau_e,k - tau_e,k-1
    params = tde.TimeDelayParams(inertia0, DELTA)
    rng = np.random.default_rng(1)
    state = tde.TimeDelayState(*(rng.normal(size=3) for _ in range(5)))
    q, u, tau_e = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
    tau, new = tde.step(params, state, q, u, tau_e)
    accel_prev = (q - 2.0 * state.joint_angle_prev + state.joint_angle_prev2) / DELTA**2
    expected = state.torque_prev + inertia0 @ (u - accel_prev) + tau_e - state.external_torque_prev
    np.testing.assert_allclose(tau, expected, rtol=1e-12)
    np.testing.assert_array_equal(new.joint_angle_prev, q)
    np.testing.assert_array_equal(new.joint_angle_prev2, state.joint_angle_prev)
    np.testing.assert_array_equal(new.torque_prev, tau)
    # A measured torque replaces the estimator's own previous command.
    measured = rng.normal(size=3)
    tau_m, _ = tde.step(params, state, q, u, tau_e, applied_torque_prev=measured)
    np.testing.assert_allclose(
        tau_m - tau, measured - state.torque_prev, atol=1e-12 * np.max(abs(tau))
    )


def test_joint_acceleration_command_inverts_the_task_acceleration(machine, theta0):
    qd = np.array([0.05, -0.12, 0.3])
    qdd = np.array([0.2, -0.4, 0.1])
    jac = kinematics.jacobian(machine, theta0)
    jac_dot = kinematics.jacobian_dot(machine, theta0, qd)
    task = jac @ qdd + jac_dot @ qd  # (xdd, ydd, gammadd)
    np.testing.assert_allclose(tde.joint_acceleration_command(jac, jac_dot, qd, task), qdd)


def test_spectral_radius_at_theta0(theta0, inertia0):
    # docs/basis.md §4.6: D~ = diag(D(theta0)) gives rho = 4.0; 0.3 diag gives 0.85 (see the path
    # test: 0.85 is the maximum over the path, at theta0 itself it is 0.82).
    np.testing.assert_allclose(np.degrees(theta0), [40.89, -38.38, -92.51], atol=5e-3)
    diag = tde.scaled_diagonal_estimate(inertia0, 1.0)
    assert tde.tde_spectral_radius(inertia0, diag) == pytest.approx(4.042, abs=1e-3)
    scaled = tde.scaled_diagonal_estimate(inertia0, 0.3)
    np.testing.assert_allclose(np.diag(scaled), [13085, 1164, 86.4], rtol=1e-3)
    assert tde.tde_spectral_radius(inertia0, scaled) == pytest.approx(0.823, abs=1e-3)
    # diagonal given as a vector, and a batch of matrices
    rho = tde.tde_spectral_radius(np.stack([inertia0, inertia0]), np.diag(scaled))
    np.testing.assert_allclose(rho, 0.823, atol=1e-3)


@pytest.fixture(scope="module")
def path_angles(machine):
    points = paper_line().position(np.linspace(0.5, 8.5, 101))  # start to end of the line
    return np.array([kinematics.inverse(machine, x, y, -math.pi / 2.0) for x, y in points])


def test_stability_check_along_the_paper_path(machine, inertia0, path_angles):
    scaled = tde.scaled_diagonal_estimate(inertia0, 0.3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        result = tde.check_tde_stability(machine, path_angles, scaled)
    assert result.ok
    assert result.max_spectral_radius == pytest.approx(0.849, abs=2e-3)
    assert result.where == len(path_angles) - 1  # worst at the end of the line, (4.5, 0) m
    assert result.spectral_radius.shape == (len(path_angles),)


@pytest.mark.parametrize("scale_or_full", [1.0, "full"])
def test_stability_check_warns_when_unstable(machine, inertia0, path_angles, scale_or_full):
    # diag(D(theta0)) (rho 4.0) and even the exact D(theta0) (rho 1.46 at the end of the path).
    if scale_or_full == "full":
        d_tilde = inertia0
    else:
        d_tilde = tde.scaled_diagonal_estimate(inertia0, scale_or_full)
    with pytest.warns(UserWarning, match="unstable"):
        result = tde.check_tde_stability(machine, path_angles, d_tilde)
    assert not result.ok
    assert result.max_spectral_radius > 1.0


def _rigid_body_tde_errors(machine, theta0, delta):
    """Track a smooth joint motion on the rigid-body arm (Eq. 3) under TDE control (Eq. 22);
    return the largest |H^_k - H(t_{k-1})| and the largest |tau| per joint over 1 s."""
    from excavsim.model import dynamics

    d_tilde = tde.scaled_diagonal_estimate(dynamics.mass_matrix(machine, theta0), 0.3)
    params = tde.TimeDelayParams(d_tilde, delta)
    state = tde.init(theta0, dynamics.gravity(machine, theta0), np.zeros(3))
    q, qd = theta0.copy(), np.zeros(3)
    amplitude = np.radians([3.0, 4.0, 6.0])

    def accel(q, qd, tau):
        return dynamics.acceleration(machine, q, qd, tau, np.zeros(2))

    errors, torques, true_prev = [], [], None
    n = round(1.0 / delta)
    for k in range(n):
        t = k * delta
        ref = theta0 + amplitude * np.sin(2.0 * t)
        ref_d = 2.0 * amplitude * np.cos(2.0 * t)
        ref_dd = -4.0 * amplitude * np.sin(2.0 * t)
        u = ref_dd + 20.0 * (ref_d - qd) + 100.0 * (ref - q)  # PD in joint space
        tau, state = tde.step(params, state, q, u, np.zeros(3))
        if true_prev is not None and t > 0.1:
            errors.append(np.abs(state.disturbance_estimate - true_prev))
        torques.append(np.abs(tau))
        # the lumped H = (D - D~) qdd + h + G at the start of this tick (torque held over it)
        qdd = accel(q, qd, tau)
        true_prev = (
            (dynamics.mass_matrix(machine, q) - d_tilde) @ qdd
            + dynamics.coriolis(machine, q, qd)
            + dynamics.gravity(machine, q)
        )
        h = delta / 8
        for _ in range(8):  # RK4 of the model over the tick
            k1q, k1v = qd, accel(q, qd, tau)
            k2q, k2v = qd + 0.5 * h * k1v, accel(q + 0.5 * h * k1q, qd + 0.5 * h * k1v, tau)
            k3q, k3v = qd + 0.5 * h * k2v, accel(q + 0.5 * h * k2q, qd + 0.5 * h * k2v, tau)
            k4q, k4v = qd + h * k3v, accel(q + h * k3q, qd + h * k3v, tau)
            q = q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
            qd = qd + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    tracking = np.max(np.abs(q - (theta0 + amplitude * np.sin(2.0 * n * delta))))
    return np.max(errors, axis=0), np.max(torques, axis=0), tracking


def test_estimate_recovers_h_of_the_rigid_body_model(machine, theta0):
    """TDE (Eq. 4 [C]) recovers the lumped H of the rigid-body model to first order in delta:
    within 5 % of each joint's torque at delta = 4 ms, and about half that at 2 ms."""
    err4, tau4, track4 = _rigid_body_tde_errors(machine, theta0, 0.004)
    err2, _, _ = _rigid_body_tde_errors(machine, theta0, 0.002)
    assert np.all(err4 < 0.05 * tau4), (err4, tau4)
    assert np.all(err2 < 0.65 * err4), (err2, err4)  # first order: the error halves with delta
    assert track4 < np.radians(1.0)  # the arm followed the motion
