"""Valve, spool and cylinder model: orifice law, valve quadrants, mass bookkeeping of the chambers,
the static hold as a true equilibrium, and the linearised view against the numbers of
docs/basis.md §9.5, the nonlinear model's own Jacobian and python-control."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import fsolve

from excavsim.model import dynamics, kinematics, linkage
from excavsim.model.hydraulics import (
    Direction,
    HoldingState,
    chamber_volumes,
    cylinder_force,
    cylinder_transfer_function,
    equivalent_volume,
    holding_pressures,
    holding_pressures_for_pose,
    holding_state,
    holding_state_for_force,
    hydraulic_frequency,
    linearise,
    orifice,
    pressure_rates,
    spool_acceleration,
    static_force,
    transfer_function,
    valve_flows,
    valve_transfer_function,
)
from excavsim.model.machine import Machine

MACHINE = Machine.load("paper")
# The paper machine before commit 337a006: C_tp = 3e-11 m^3/(s Pa) lumped a valve null
# flow-pressure gain into the leak (docs/basis.md §9.4, "gives zeta_h ~ 0.18/0.14/0.10"); the file
# now has a sealed piston's 1e-13. Findings about that configuration build it explicitly.
LUMPED_LEAK = 3e-11
LUMPED = MACHINE.replace(leakage=[LUMPED_LEAK] * 3)
# docs/basis.md §7.2: theta(0) = IK(P0, gamma_r) = (40.89, -38.38, -92.51) deg.
POSE_T0 = kinematics.inverse(MACHINE, 6.0, 1.5, -math.pi / 2)
P_LIN = MACHINE.orifice_smoothing_pressure
FD_STEP_REL = 1e-7

joint_poses = st.tuples(
    *(
        st.floats(float(lo), float(hi))
        for lo, hi in zip(MACHINE.joint_min, MACHINE.joint_max, strict=True)
    )
).map(np.array)
# Whole pascals and spools of 1e-9 or more: the product K_v x_v f(dp) must not underflow to zero.
pressures3 = st.lists(st.integers(0, int(MACHINE.relief_pressure)), min_size=3, max_size=3).map(
    lambda v: np.array(v, dtype=float)
)
spools3 = st.lists(
    st.floats(-1.5, 1.5).filter(lambda v: v == 0.0 or abs(v) >= 1e-9), min_size=3, max_size=3
).map(np.array)


def _rest_rhs(machine: Machine, force: np.ndarray, mass: np.ndarray, spool: np.ndarray):
    """(v, p1, p2) rates of each cylinder carrying ``mass`` against ``force`` at fixed spool and stroke."""

    def rhs(y: np.ndarray, x_p: np.ndarray) -> np.ndarray:
        v, p1, p2 = y.reshape(3, 3)
        q1, q2 = valve_flows(machine, spool, p1, p2)
        dp1, dp2 = pressure_rates(machine, x_p, v, p1, p2, q1, q2)
        return np.concatenate([(cylinder_force(machine, p1, p2, v) - force) / mass, dp1, dp2])

    return rhs


def _joint_jacobian(rhs, y: np.ndarray, x_p: np.ndarray, joint: int) -> np.ndarray:
    """Central-difference Jacobian of ``rhs`` in (v, p1, p2) of one joint: (3, 3)."""
    idx = [joint, 3 + joint, 6 + joint]
    jac = np.zeros((3, 3))
    for col, k in enumerate(idx):
        step = FD_STEP_REL * max(1.0, abs(y[k]))
        e = np.zeros_like(y)
        e[k] = step
        jac[:, col] = ((rhs(y + e, x_p) - rhs(y - e, x_p)) / (2.0 * step))[idx]
    return jac


def _oscillatory_pair(eigenvalues: np.ndarray) -> tuple[float, float]:
    """(|lambda|, damping ratio) of the eigenvalue with the largest imaginary part."""
    lam = eigenvalues[np.argmax(eigenvalues.imag)]
    return abs(lam), -lam.real / abs(lam)


def _t0_rest_model(machine: Machine):
    force = static_force(machine, POSE_T0)
    mass = np.array([linearise(machine, j, POSE_T0).M_eq for j in range(3)])
    return force, mass, linkage.stroke(machine, POSE_T0)


# ------------------------------------------------------------------------------- orifice
@given(st.floats(100.0 * P_LIN, 1e8))
def test_orifice_is_the_square_root_far_from_zero(dp):
    value = float(orifice(dp, P_LIN))
    assert value == pytest.approx(math.sqrt(dp), rel=P_LIN / (2.0 * dp) * 1.01)
    assert value < math.sqrt(dp)


@given(st.floats(-1e8, 1e8))
def test_orifice_is_odd(dp):
    assert float(orifice(-dp, P_LIN)) == -float(orifice(dp, P_LIN))


def test_orifice_is_smooth_and_increasing_through_zero():
    dp = np.linspace(-5 * P_LIN, 5 * P_LIN, 2001)
    f = orifice(dp, P_LIN)
    assert np.all(np.diff(f) > 0.0)
    assert float(orifice(0.0, P_LIN)) == 0.0
    slope = (float(orifice(1e-3, P_LIN)) - float(orifice(-1e-3, P_LIN))) / 2e-3
    assert slope == pytest.approx(1.0 / math.sqrt(P_LIN), rel=1e-6)


# ------------------------------------------------------------------------------- valve
def test_valve_is_closed_at_null():
    rng = np.random.default_rng(1)
    for _ in range(10):
        q1, q2 = valve_flows(MACHINE, np.zeros(3), *rng.uniform(0.0, 3e7, size=(2, 3)))
        assert np.all(q1 == 0.0) and np.all(q2 == 0.0)


def test_valve_extends_and_retracts_in_normal_operation():
    p1, p2 = np.full(3, 8e6), np.full(3, 5e6)
    q1, q2 = valve_flows(MACHINE, np.full(3, 0.5), p1, p2)
    assert np.all(q1 > 0.0) and np.all(q2 > 0.0)  # supply -> head, rod -> tank: extends
    kv = MACHINE.valve_coefficient
    ps, pt = MACHINE.supply_pressure, MACHINE.tank_pressure
    np.testing.assert_allclose(q1, 0.5 * kv * orifice(ps - p1, P_LIN), rtol=1e-15)
    np.testing.assert_allclose(q2, 0.5 * kv * orifice(p2 - pt, P_LIN), rtol=1e-15)
    q1, q2 = valve_flows(MACHINE, np.full(3, -0.5), p1, p2)
    assert np.all(q1 < 0.0) and np.all(q2 < 0.0)  # head -> tank, supply -> rod: retracts
    np.testing.assert_allclose(q1, -0.5 * kv * orifice(p1 - pt, P_LIN), rtol=1e-15)
    np.testing.assert_allclose(q2, -0.5 * kv * orifice(ps - p2, P_LIN), rtol=1e-15)


@given(spools3, pressures3, pressures3)
def test_valve_flow_signs_in_all_four_quadrants(spool, p1, p2):
    """Sign of each port flow = sign(spool) x sign(drop across the edge that spool opens).

    The quadrants: spool +/- with the load driving or overrunning (chamber above supply or below
    tank reverses the flow through its edge).
    """
    ps, pt = MACHINE.supply_pressure, MACHINE.tank_pressure
    q1, q2 = valve_flows(MACHINE, spool, p1, p2)
    head_drop = np.where(spool >= 0.0, ps - p1, p1 - pt)
    rod_drop = np.where(spool >= 0.0, p2 - pt, ps - p2)
    np.testing.assert_array_equal(np.sign(q1), np.sign(spool) * np.sign(head_drop))
    np.testing.assert_array_equal(np.sign(q2), np.sign(spool) * np.sign(rod_drop))


def test_valve_saturates_the_spool():
    p1, p2 = np.full(3, 1e7), np.full(3, 4e6)
    for sign in (1.0, -1.0):
        full = valve_flows(MACHINE, np.full(3, sign), p1, p2)
        beyond = valve_flows(MACHINE, np.full(3, 3.0 * sign), p1, p2)
        np.testing.assert_array_equal(full, beyond)


# ------------------------------------------------------------------------------- chambers
def test_chamber_volumes_at_the_end_stops():
    v1, v2 = chamber_volumes(MACHINE, np.zeros(3))
    np.testing.assert_allclose(v1, MACHINE.dead_volume_head)
    np.testing.assert_allclose(v2, MACHINE.dead_volume_rod + MACHINE.area_rod * MACHINE.stroke_max)
    v1, v2 = chamber_volumes(MACHINE, MACHINE.stroke_max)
    np.testing.assert_allclose(
        v1, MACHINE.dead_volume_head + MACHINE.area_head * MACHINE.stroke_max
    )
    np.testing.assert_allclose(v2, MACHINE.dead_volume_rod)


def test_pressure_rates_keep_the_oil_mass_books():
    """Finite-volume bookkeeping: the oil mass rho V of each chamber changes by the mass that flows.

    For a constant bulk modulus rho = rho0 exp(p / beta); integrate the pressures from
    ``pressure_rates`` while the stroke and the spool follow prescribed motions, integrate beside
    them the mass flow rho (Q_port - leakage) in/out of each chamber, and compare with
    rho(p(T)) V(x_p(T)) - rho(p(0)) V(x_p(0)). The volumes come from ``chamber_volumes`` at the
    prescribed stroke, never from A xd_p, so a sign or area slip in either shows.

    The law holds for any C_tp; it is checked with the lumped leak 3e-11 (``LUMPED``), where the
    cross-piston flow is a few % of the port flows (so its sign and route show) and it keeps the
    chambers off the floor under this prescribed (not dynamically consistent) motion. With the
    sealed 1e-13 the rod chambers of this motion reach the floor, which breaks the books.
    """
    machine = LUMPED
    beta = machine.bulk_modulus
    x0, amp, w = 0.4 * machine.stroke_max, 0.01, 3.0

    def x_p(t):
        return x0 + amp * np.sin(w * t + np.array([0.0, 1.0, 2.0]))

    def xp_dot(t):
        return amp * w * np.cos(w * t + np.array([0.0, 1.0, 2.0]))

    def spool(t):
        return 0.3 * np.sin(5.0 * t + np.array([0.5, 1.5, 2.5]))

    def rhs(t, y):
        p1, p2 = y[0:3], y[3:6]
        q1, q2 = valve_flows(machine, spool(t), p1, p2)
        dp1, dp2 = pressure_rates(machine, x_p(t), xp_dot(t), p1, p2, q1, q2)
        leak = machine.leakage * (p1 - p2)
        return np.concatenate(
            [dp1, dp2, np.exp(p1 / beta) * (q1 - leak), np.exp(p2 / beta) * (-q2 + leak)]
        )

    y = np.concatenate([np.full(3, 1.0e7), np.full(3, 8.0e6), np.zeros(6)])
    h, n = 2e-4, 2500  # 0.5 s of RK4
    lowest = np.inf
    for k in range(n):
        t = k * h
        k1 = rhs(t, y)
        k2 = rhs(t + h / 2, y + h / 2 * k1)
        k3 = rhs(t + h / 2, y + h / 2 * k2)
        k4 = rhs(t + h, y + h * k3)
        y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        lowest = min(lowest, float(np.min(y[0:6])))
    p1, p2 = y[0:3], y[3:6]
    assert lowest > 2.0 * machine.minimum_pressure  # the floor, which breaks the books, never acts
    v1_0, v2_0 = chamber_volumes(machine, x_p(0.0))
    v1, v2 = chamber_volumes(machine, x_p(n * h))
    mass1 = np.exp(p1 / beta) * v1 - math.exp(1.0e7 / beta) * v1_0
    mass2 = np.exp(p2 / beta) * v2 - math.exp(8.0e6 / beta) * v2_0
    np.testing.assert_allclose(mass1, y[6:9], rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(mass2, y[9:12], rtol=1e-8, atol=1e-12)
    assert np.all(np.abs(y[6:12]) > 1e-6)  # the books moved: a real flow, not a trivial zero


def test_pressure_floor_stops_only_falling_pressures():
    p_min = MACHINE.minimum_pressure
    x_p, v = np.full(3, 0.3), np.zeros(3)
    at_floor, above = np.full(3, p_min), np.full(3, 5e6)
    # Falling head pressure at the floor: held. Rising rod pressure: not held. (The port flows
    # exceed the leakage C_tp * 4.9 MPa, 1.5e-4 m^3/s even with the lumped 3e-11, so that they set
    # the signs.)
    dp1, dp2 = pressure_rates(
        MACHINE, x_p, v, at_floor, above, np.full(3, -1e-3), np.full(3, -1e-3)
    )
    assert np.all(dp1 == 0.0) and np.all(dp2 > 0.0)
    dp1, dp2 = pressure_rates(MACHINE, x_p, v, above, at_floor, np.full(3, 1e-3), np.full(3, 1e-3))
    assert np.all(dp1 > 0.0) and np.all(dp2 == 0.0)
    just_above = np.full(3, 1.001 * p_min)
    dp1, _ = pressure_rates(MACHINE, x_p, v, just_above, above, np.full(3, -1e-3), np.zeros(3))
    assert np.all(dp1 < 0.0)


# ------------------------------------------------------------------------------- force, spool
def test_cylinder_force_friction():
    p1, p2 = np.full(3, 1e7), np.full(3, 4e6)
    static = p1 * MACHINE.area_head - p2 * MACHINE.area_rod
    np.testing.assert_allclose(cylinder_force(MACHINE, p1, p2, np.zeros(3)), static, rtol=1e-15)
    fast = 100.0 * MACHINE.friction_velocity
    for sign in (1.0, -1.0):
        expected = static - sign * (MACHINE.viscous_friction * fast + MACHINE.coulomb_friction)
        np.testing.assert_allclose(
            cylinder_force(MACHINE, p1, p2, sign * fast), expected, rtol=1e-12
        )


def test_spool_follows_eq13_step_response():
    """RK4 of ``spool_acceleration`` for a 1 V step against python-control's step of Z2 (Eq. 13)."""
    h, n = 1e-4, 3000
    x, xd = np.zeros(3), np.zeros(3)
    u = np.ones(3)
    out = []
    for _ in range(n):

        def f(state):
            return np.concatenate([state[3:], spool_acceleration(MACHINE, state[:3], state[3:], u)])

        y = np.concatenate([x, xd])
        k1 = f(y)
        k2 = f(y + h / 2 * k1)
        k3 = f(y + h / 2 * k2)
        k4 = f(y + h * k3)
        y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        x, xd = y[:3], y[3:]
        out.append(x.copy())
    t = h * np.arange(n + 1)
    for j in range(3):
        ref = control.step_response(valve_transfer_function(MACHINE, j), T=t).outputs[1:]
        np.testing.assert_allclose(np.array(out)[:, j], ref, atol=1e-9)
    np.testing.assert_allclose(
        spool_acceleration(MACHINE, MACHINE.valve_gain * 2.0, 0.0, 2.0), 0.0, atol=1e-12
    )


# ------------------------------------------------------------------------------- static hold
def test_holding_pressures_at_t0():
    """docs/basis.md §4.6 as xd -> 0+: the t = 0 pressures and their defining properties."""
    force = static_force(MACHINE, POSE_T0)
    np.testing.assert_allclose(force, [107.39e3, -28.516e3, 0.0], rtol=1e-4, atol=1e-6)
    a1, a2 = MACHINE.area_head, MACHINE.area_rod
    ps, pt = MACHINE.supply_pressure, MACHINE.tank_pressure
    for direction in Direction:
        p1, p2 = holding_pressures(MACHINE, force, direction)
        np.testing.assert_allclose(p1 * a1 - p2 * a2, force, rtol=1e-12, atol=1e-8)
        # the metering edges pass the displaced flows, in the area ratio
        meter_in, meter_out = (
            (ps - p1, p2 - pt) if direction is Direction.EXTEND else (ps - p2, p1 - pt)
        )
        ratio = np.sqrt(meter_out / meter_in)
        np.testing.assert_allclose(
            ratio, a2 / a1 if direction is Direction.EXTEND else a1 / a2, rtol=1e-12
        )
    p1, p2 = holding_pressures_for_pose(MACHINE, POSE_T0)
    np.testing.assert_allclose(p1 / 1e6, [8.9525, 0.7921, 2.9279], atol=1e-3)
    np.testing.assert_allclose(p2 / 1e6, [4.9529, 6.6564, 5.7410], atol=1e-3)


def test_holding_pressures_are_not_an_equilibrium_with_leakage():
    """With C_tp the initial state of docs/basis.md §7.2 leaks at null: arm and bucket need an
    open spool. With the lumped 3e-11 (docs/basis.md §9.4) the pressures run off at > 5 MPa/s
    (measured 10-49 MPa/s); the sealed 1e-13 of the machine file still leaks, 300 times slower
    (35-164 kPa/s): at null and at rest the rates are C_tp beta / V (p2 - p1), linear in C_tp."""
    x_p = linkage.stroke(MACHINE, POSE_T0)
    p1, p2 = holding_pressures_for_pose(MACHINE, POSE_T0)
    zeros = np.zeros(3)
    dp1, dp2 = pressure_rates(LUMPED, x_p, zeros, p1, p2, zeros, zeros)
    assert np.all(np.abs(dp1) > 5e6) and np.all(np.abs(dp2) > 5e6)  # [Pa/s]
    sealed1, sealed2 = pressure_rates(MACHINE, x_p, zeros, p1, p2, zeros, zeros)
    ratio = MACHINE.leakage / LUMPED_LEAK
    np.testing.assert_allclose(sealed1, ratio * dp1, rtol=1e-9)
    np.testing.assert_allclose(sealed2, ratio * dp2, rtol=1e-9)
    assert np.all(np.abs(sealed1) > 3e4) and np.all(np.abs(sealed2) > 3e4)
    leak_free = MACHINE.replace(leakage=[0.0, 0.0, 0.0])
    dp1, dp2 = pressure_rates(leak_free, x_p, zeros, p1, p2, zeros, zeros)
    assert np.all(dp1 == 0.0) and np.all(dp2 == 0.0)


def test_holding_pressures_reject_an_unholdable_force():
    with pytest.raises(ValueError, match="boom cylinder"):
        holding_pressures(MACHINE, np.array([1e6, 0.0, 0.0]))  # needs p1 above supply
    with pytest.raises(ValueError, match="arm cylinder"):
        holding_pressures(MACHINE, np.array([1e5, -2e5, 0.0]))  # p1 below the floor
    with pytest.raises(ValueError, match="bucket cylinder"):
        holding_state_for_force(MACHINE, np.array([1e5, 0.0, 5e5]))


@settings(max_examples=60, deadline=None)
@given(joint_poses)
def test_holding_state_is_an_exact_equilibrium(q):
    """At any pose in the declared ranges the arm is exactly still: pressure rates zero with the
    returned spool, the force balances G / r, the spool rests at the command spool / K_u."""
    p1, p2, spool = holding_state(MACHINE, q)
    x_p = linkage.stroke(MACHINE, q)
    q1, q2 = valve_flows(MACHINE, spool, p1, p2)
    dp1, dp2 = pressure_rates(MACHINE, x_p, np.zeros(3), p1, p2, q1, q2)
    np.testing.assert_allclose(dp1, 0.0, atol=1e-3)  # [Pa/s]; beta / V Q alone is ~1e7
    np.testing.assert_allclose(dp2, 0.0, atol=1e-3)
    torque = linkage.moment_arm(MACHINE, q) * cylinder_force(MACHINE, p1, p2, np.zeros(3))
    np.testing.assert_allclose(torque, dynamics.gravity(MACHINE, q), rtol=1e-10, atol=1e-6)
    np.testing.assert_allclose(p1 + p2, MACHINE.supply_pressure + MACHINE.tank_pressure, rtol=1e-14)
    acc = spool_acceleration(MACHINE, spool, np.zeros(3), spool / MACHINE.valve_gain)
    np.testing.assert_allclose(acc, 0.0, atol=1e-10)
    # measured up to 0.21 with the lumped 3e-11 (bucket curled in, arm folded), 300 times less
    # with the machine file's 1e-13
    assert np.all(np.abs(spool) < 0.5)
    assert np.all(np.sign(spool) == np.sign(p1 - p2))  # the spool feeds the chamber that leaks


def test_holding_state_at_t0():
    """The t = 0 hold: the pressures do not depend on C_tp (p1 + p2 = p_s, the force balance);
    the spool that feeds the leak scales with it: 1.79e-5 / -3.27e-4 / -3.15e-4 with the sealed
    1e-13 of the machine file, 0.00538 / -0.0981 / -0.0946 (about 10 % open on arm and bucket)
    with the lumped 3e-11 of docs/basis.md §9.4."""
    p1, p2, spool = holding_state(MACHINE, POSE_T0)
    np.testing.assert_allclose(p1 / 1e6, [12.9149, 6.8297, 8.4437], atol=1e-3)
    np.testing.assert_allclose(spool, [1.7935e-5, -3.2710e-4, -3.1523e-4], rtol=1e-3)
    p1, p2, spool = holding_state(LUMPED, POSE_T0)
    np.testing.assert_allclose(p1 / 1e6, [12.9149, 6.8297, 8.4437], atol=1e-3)
    np.testing.assert_allclose(spool, [0.00538, -0.09813, -0.09457], atol=1e-5)


def test_holding_state_is_the_slow_motion_limit_with_leakage():
    """Steady motion with leakage at +/- 1e-8 m/s has (nearly) the holding state's pressures."""
    force = static_force(MACHINE, POSE_T0)
    rest = holding_state(MACHINE, POSE_T0)
    a1, a2, c = MACHINE.area_head, MACHINE.area_rod, MACHINE.leakage
    for speed in (1e-8, -1e-8):

        def residual(z, speed=speed):
            p1, x_v = z[:3] * 1e6, z[3:] * 1e-2
            p2 = (p1 * a1 - force) / a2
            q1, q2 = valve_flows(MACHINE, x_v, p1, p2)
            leak = c * (p1 - p2)
            return np.concatenate([(q1 - a1 * speed - leak) * 1e4, (q2 - a2 * speed - leak) * 1e4])

        z = fsolve(residual, np.concatenate([rest.p1 / 1e6, rest.spool / 1e-2]), xtol=1e-13)
        np.testing.assert_allclose(z[:3] * 1e6, rest.p1, rtol=1e-3)


def test_holding_state_is_locally_stable_at_fixed_spool():
    """Velocity and pressures return to rest after a disturbance (stroke itself is neutral)."""
    force, mass, x_p = _t0_rest_model(MACHINE)
    p1, p2, spool = holding_state(MACHINE, POSE_T0)
    rhs = _rest_rhs(MACHINE, force, mass, spool)
    y = np.concatenate([np.zeros(3), p1, p2])
    np.testing.assert_allclose(rhs(y, x_p), 0.0, atol=1e-3)
    for j in range(3):
        assert np.all(np.linalg.eigvals(_joint_jacobian(rhs, y, x_p, j)).real < 0.0)


# ------------------------------------------------------------------------------- linearisation
def test_linearisation_at_t0_matches_the_basis():
    """docs/basis.md §9.5 "Derived at t = 0"; measured M_eq = 1.0099e5/1.1828e4/1864 kg,
    omega_h = 21.70/55.53/106.16 rad/s, K_vel = 0.0309/0.0622/0.0533 m/s/V. zeta_h (docs/basis.md
    §9.4) = 0.180/0.139/0.096 with the lumped C_tp 3e-11 the basis assumed; with the machine
    file's sealed 1e-13 only the friction is left: 0.00245/0.00747/0.0132."""
    lins = [linearise(MACHINE, j, POSE_T0) for j in range(3)]
    np.testing.assert_allclose([x.M_eq for x in lins], [1.01e5, 1.18e4, 1.86e3], rtol=5e-3)
    np.testing.assert_allclose([x.omega_h for x in lins], [21.7, 55.5, 106.0], rtol=3e-3)
    np.testing.assert_allclose([x.K_vel_extend for x in lins], [0.031, 0.062, 0.053], atol=5e-4)
    np.testing.assert_allclose([x.zeta_h for x in lins], [0.00245, 0.00747, 0.0132], atol=5e-5)
    lumped = [linearise(LUMPED, j, POSE_T0) for j in range(3)]
    np.testing.assert_allclose([x.zeta_h for x in lumped], [0.18, 0.14, 0.10], atol=5e-3)
    # Eq. (12) with Eq. (8)'s V_e gives lower frequencies on these asymmetric cylinders.
    np.testing.assert_allclose([x.omega_h_eq12 for x in lins], [19.18, 51.88, 91.26], rtol=1e-3)


def test_steady_retraction_gain_differs_from_the_basis():
    """The "retracting" K_vel of docs/basis.md §9.5 (0.062/0.103/0.098) is the rod edge's gain
    sqrt(p_s - p2) at the *extension* rest state; steady retraction runs at its own pressures and is
    0.032/0.038/0.038."""
    lins = [linearise(MACHINE, j, POSE_T0, "retract") for j in range(3)]
    np.testing.assert_allclose([x.K_vel_retract for x in lins], [0.0320, 0.0381, 0.0381], atol=2e-4)
    _, p2_ext = holding_pressures_for_pose(MACHINE, POSE_T0, Direction.EXTEND)
    at_extension = (
        MACHINE.valve_coefficient * np.sqrt(MACHINE.supply_pressure - p2_ext) * MACHINE.valve_gain
    )
    np.testing.assert_allclose(at_extension / MACHINE.area_rod, [0.062, 0.103, 0.098], atol=5e-4)


@pytest.mark.parametrize("joint", [0, 1, 2])
def test_two_chamber_omega_h_is_exact_for_the_nonlinear_model(joint):
    """Without leakage and friction the Jacobian of the nonlinear functions at rest has +-j omega_h."""
    lossless = MACHINE.replace(
        leakage=[0.0] * 3, viscous_friction=[0.0] * 3, coulomb_friction=[0.0] * 3
    )
    force, mass, x_p = _t0_rest_model(lossless)
    p1, p2 = holding_pressures(lossless, force)
    rhs = _rest_rhs(lossless, force, mass, np.zeros(3))
    eig = np.linalg.eigvals(_joint_jacobian(rhs, np.concatenate([np.zeros(3), p1, p2]), x_p, joint))
    omega, zeta = _oscillatory_pair(eig)
    assert omega == pytest.approx(linearise(lossless, joint, POSE_T0).omega_h, rel=1e-6)
    assert abs(zeta) < 1e-6


@pytest.mark.parametrize("leak", [1e-13, LUMPED_LEAK])
@pytest.mark.parametrize("joint", [0, 1, 2])
def test_zeta_h_approximates_the_two_chamber_damping(joint, leak):
    """Leakage and viscous friction, spool at null: the symmetric-cylinder zeta_h of
    docs/basis.md §1.6 is within 20 % of the two-chamber model's (measured with the lumped 3e-11:
    0.205/0.119/0.110 against 0.180/0.139/0.096; with the machine file's 1e-13:
    0.00250/0.00646/0.0130 against 0.00245/0.00747/0.0132). The smoothed Coulomb friction,
    linearised at rest (F_c / v_s = 3e5 N s/m), is left out: it would add far more
    (0.27/0.33/0.56 with 3e-11), which is why the linear view is the conservative one."""
    no_coulomb = MACHINE.replace(coulomb_friction=[0.0] * 3, leakage=[leak] * 3)
    force, mass, x_p = _t0_rest_model(no_coulomb)
    p1, p2 = holding_pressures(no_coulomb, force)
    rhs = _rest_rhs(no_coulomb, force, mass, np.zeros(3))
    eig = np.linalg.eigvals(_joint_jacobian(rhs, np.concatenate([np.zeros(3), p1, p2]), x_p, joint))
    omega, zeta = _oscillatory_pair(eig)
    lin = linearise(no_coulomb, joint, POSE_T0)
    assert omega == pytest.approx(lin.omega_h, rel=0.01)
    assert zeta == pytest.approx(lin.zeta_h, rel=0.2)


def test_flow_gain_is_the_valve_derivative_at_null():
    for direction, sign in ((Direction.EXTEND, 1.0), (Direction.RETRACT, -1.0)):
        for j in range(3):
            lin = linearise(MACHINE, j, POSE_T0, direction)
            eps = 1e-6
            q1, q2 = valve_flows(
                MACHINE, np.full(3, sign * eps), np.full(3, lin.p1), np.full(3, lin.p2)
            )
            meter_in = q1[j] if direction is Direction.EXTEND else q2[j]
            drop = MACHINE.supply_pressure - (lin.p1 if direction is Direction.EXTEND else lin.p2)
            kv = MACHINE.valve_coefficient[j]
            assert abs(meter_in) / eps == pytest.approx(kv * float(orifice(drop, P_LIN)), rel=1e-12)
            # K_q is the pure root of docs/basis.md §1.6: the model's smooth orifice is within
            # p_lin / (2 dp) of it
            assert abs(meter_in) / eps == pytest.approx(lin.K_q, rel=P_LIN / (2.0 * drop))
            # the two edges pass the flows the piston displaces: the load-flow gain is their mean
            assert 0.5 * (abs(q1[j]) + abs(q2[j])) / eps == pytest.approx(
                lin.K_qL, rel=P_LIN / drop
            )


def test_joint_names_and_directions():
    assert linearise(MACHINE, "arm", POSE_T0) == linearise(MACHINE, 1, POSE_T0)
    assert linearise(MACHINE, 2, POSE_T0, "retract").direction is Direction.RETRACT
    with pytest.raises(ValueError, match="stick"):
        linearise(MACHINE, "stick", POSE_T0)
    with pytest.raises(ValueError):
        linearise(MACHINE, 3, POSE_T0)
    with pytest.raises(ValueError):
        linearise(MACHINE, 0, POSE_T0, "sideways")


# ------------------------------------------------------------------------------- transfer functions
@pytest.mark.parametrize("joint", [0, 1, 2])
@pytest.mark.parametrize("direction", list(Direction))
def test_transfer_function_agrees_with_the_linearisation(joint, direction):
    lin = linearise(MACHINE, joint, POSE_T0, direction)
    g = transfer_function(MACHINE, joint, POSE_T0, direction)

    def pair(w, z):
        return [complex(-z * w, s * w * math.sqrt(1.0 - z * z)) for s in (1.0, -1.0)]

    expected = np.array([0.0, *pair(lin.omega_h, lin.zeta_h), *pair(lin.omega_v, lin.zeta_v)])
    poles = g.poles()
    assert len(poles) == 5
    for p in expected:
        assert np.min(np.abs(poles - p)) < 1e-6 * max(1.0, abs(p))
    velocity = control.minreal(control.tf("s") * g, verbose=False)
    assert float(np.real(control.dcgain(velocity))) == pytest.approx(lin.K_vel, rel=1e-9)
    # Eq. (14): G = Z1 Z2, compared on the frequency axis
    z1 = cylinder_transfer_function(MACHINE, joint, POSE_T0, direction)
    z2 = valve_transfer_function(MACHINE, joint)
    for w in (0.3, 5.0, lin.omega_h, 200.0):
        s = 1j * w
        assert complex(g(s)) == pytest.approx(complex(z1(s)) * complex(z2(s)), rel=1e-10)
    assert float(control.dcgain(z2)) == pytest.approx(lin.K_u)
    assert g.input_labels == ["u"] and g.output_labels == ["x_p"]


def test_eq12_is_the_symmetric_mid_stroke_case_of_the_two_chamber_frequency():
    """A double-rod cylinder (A1 = A2) is not a Machine (A2 = A1 - rod area), so the identity is
    checked on the formulas, then on a machine whose rod is vanishingly thin and whose dead volumes
    make V1 = V2 at the pose."""
    rng = np.random.default_rng(7)
    for _ in range(20):
        area, v_t, mass = rng.uniform(1e-3, 2e-2), rng.uniform(1e-3, 3e-2), rng.uniform(1e3, 1e5)
        beta = MACHINE.bulk_modulus
        eq12 = area * math.sqrt(
            4.0 * beta / (equivalent_volume(area, area, rng.uniform(0, v_t), v_t) * mass)
        )
        two_chamber = hydraulic_frequency(area, area, v_t / 2, v_t / 2, beta, mass)
        assert float(two_chamber) == pytest.approx(eq12, rel=1e-12)
        # off mid-stroke the two-chamber frequency rises; Eq. (8) gives V_e = V_t for any V1 (eta = 1)
        off = hydraulic_frequency(area, area, 0.2 * v_t, 0.8 * v_t, beta, mass)
        assert float(off) > eq12
    x_p = linkage.stroke(MACHINE, POSE_T0)
    a1 = MACHINE.area_head
    slack = 1e-3  # [m^3]
    v01 = slack + np.maximum(0.0, a1 * (MACHINE.stroke_max - 2.0 * x_p))
    v02 = v01 + a1 * (2.0 * x_p - MACHINE.stroke_max)
    symmetric = MACHINE.replace(rod_diameter=[1e-6] * 3, dead_volume_head=v01, dead_volume_rod=v02)
    for j in range(3):
        lin = linearise(symmetric, j, POSE_T0)
        assert lin.v1 == pytest.approx(lin.v2, rel=1e-9)
        assert lin.omega_h == pytest.approx(lin.omega_h_eq12, rel=1e-8)


def _steady_speed(machine: Machine, force: np.ndarray, u: float, guess: HoldingState) -> np.ndarray:
    """Steady stroke speed [m/s] of each cylinder at a constant command (nonlinear model, leakage
    and friction included): both chambers at rest in pressure, force balance with friction."""
    a1, a2, c = machine.area_head, machine.area_rod, machine.leakage
    spool = np.full(3, machine.valve_gain * u)

    def residual(z):
        p1, v = z[:3] * 1e6, z[3:] * 1e-2
        p2 = (
            p1 * a1
            - force
            - machine.viscous_friction * v
            - machine.coulomb_friction * np.tanh(v / machine.friction_velocity)
        ) / a2
        q1, q2 = valve_flows(machine, spool, p1, p2)
        leak = c * (p1 - p2)
        return np.concatenate([(q1 - a1 * v - leak) * 1e4, (q2 - a2 * v - leak) * 1e4])

    z, info, ok, msg = fsolve(
        residual, np.concatenate([guess.p1 / 1e6, np.full(3, np.sign(u))]), full_output=True
    )
    assert ok == 1, msg
    p1 = z[:3] * 1e6
    assert np.all(p1 > machine.minimum_pressure)  # the floor is not acting
    return z[3:] * 1e-2


def test_velocity_gains_are_the_slopes_of_the_nonlinear_steady_motion():
    """With leakage the steady speed is affine in the command (an offset of the holding command,
    about -1 V on arm and bucket); its slope between 3 and 5 V is K_vel of each direction. The
    "retracting" values of docs/basis.md §9.5 (0.062/0.103/0.098) are 2-3 times the slope the model
    shows."""
    force = static_force(MACHINE, POSE_T0)
    guess = holding_state(MACHINE, POSE_T0)
    for direction, sign in ((Direction.EXTEND, 1.0), (Direction.RETRACT, -1.0)):
        slope = (
            _steady_speed(MACHINE, force, 5.0 * sign, guess)
            - _steady_speed(MACHINE, force, 3.0 * sign, guess)
        ) / (2.0 * sign)
        gains = [
            getattr(linearise(MACHINE, j, POSE_T0), f"K_vel_{direction.value}") for j in range(3)
        ]
        np.testing.assert_allclose(slope, gains, rtol=0.08)


# ------------------------------------------------------------------ a meter-out restriction (r != 1)
THROTTLED = MACHINE.replace(meter_out_ratio=[0.5, 0.35, 0.8])


def test_the_meter_out_edge_takes_the_ratio():
    p1, p2 = np.full(3, 1.2e7), np.full(3, 5e6)
    r = THROTTLED.meter_out_ratio
    for spool in (0.4, -0.4):
        x = np.full(3, spool)
        q1, q2 = valve_flows(THROTTLED, x, p1, p2)
        s1, s2 = valve_flows(MACHINE, x, p1, p2)
        if spool > 0:  # supply -> head (meter-in), rod -> tank (meter-out)
            np.testing.assert_array_equal(q1, s1)
            np.testing.assert_allclose(q2, r * s2, rtol=1e-15)
        else:  # supply -> rod (meter-in), head -> tank (meter-out)
            np.testing.assert_allclose(q1, r * s1, rtol=1e-15)
            np.testing.assert_array_equal(q2, s2)


@settings(max_examples=40, deadline=None)
@given(joint_poses)
def test_holding_state_with_a_meter_out_restriction_is_an_exact_equilibrium(q):
    p1, p2, spool = holding_state(THROTTLED, q)
    x_p = linkage.stroke(THROTTLED, q)
    q1, q2 = valve_flows(THROTTLED, spool, p1, p2)
    dp1, dp2 = pressure_rates(THROTTLED, x_p, np.zeros(3), p1, p2, q1, q2)
    np.testing.assert_allclose(dp1, 0.0, atol=1e-3)  # [Pa/s]
    np.testing.assert_allclose(dp2, 0.0, atol=1e-3)
    torque = linkage.moment_arm(THROTTLED, q) * cylinder_force(THROTTLED, p1, p2, np.zeros(3))
    np.testing.assert_allclose(torque, dynamics.gravity(THROTTLED, q), rtol=1e-10, atol=1e-6)
    assert np.all(np.sign(spool) == np.sign(p1 - p2))
    # the throttled outflow edge needs the larger drop: no longer p_s - p1 = p2 - p_t
    assert not np.allclose(p1 + p2, MACHINE.supply_pressure + MACHINE.tank_pressure, rtol=1e-3)


@pytest.mark.parametrize("direction", [Direction.EXTEND, Direction.RETRACT])
def test_holding_pressures_with_a_meter_out_restriction_pass_the_area_ratio(direction):
    """Steady motion: edge flows in the area ratio, Q2 / Q1 = A2 / A1 (docs/basis.md §4.6)."""
    force = static_force(THROTTLED, POSE_T0)
    p1, p2 = holding_pressures(THROTTLED, force, direction)
    ps, pt, r = THROTTLED.supply_pressure, THROTTLED.tank_pressure, THROTTLED.meter_out_ratio
    if direction is Direction.EXTEND:
        ratio = r * np.sqrt(p2 - pt) / np.sqrt(ps - p1)
    else:
        ratio = np.sqrt(ps - p2) / (r * np.sqrt(p1 - pt))
    np.testing.assert_allclose(ratio, THROTTLED.area_rod / THROTTLED.area_head, rtol=1e-12)
    np.testing.assert_allclose(p1 * THROTTLED.area_head - p2 * THROTTLED.area_rod, force, atol=1e-6)


def test_meter_out_ratio_is_optional_and_positive():
    from excavsim.files.toml_reader import parse_toml
    from excavsim.model.machine import MachineError, _resolve

    data = parse_toml(_resolve("paper").read_text())
    file_reason = data["arm"]["meter_out_ratio"]["source"]
    for j in ("boom", "arm", "bucket"):
        del data[j]["meter_out_ratio"]
    m = Machine.from_dict(data)
    np.testing.assert_array_equal(m.meter_out_ratio, 1.0)
    assert m.sources["arm.meter_out_ratio"] == file_reason  # the default's reason is the file's
    data["arm"]["meter_out_ratio"] = {"value": 0.0, "unit": "-", "source": "test"}
    with pytest.raises(MachineError, match="arm.meter_out_ratio: must be positive"):
        Machine.from_dict(data)


# ------------------------------------------------------------------- supply: pump flow limit
@settings(max_examples=200, deadline=None)
@given(
    spool=st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3),
    p1=st.lists(st.floats(1e5, 300e5), min_size=3, max_size=3),
    p2=st.lists(st.floats(1e5, 300e5), min_size=3, max_size=3),
    pump_lpm=st.floats(20.0, 400.0),
)
def test_flow_sharing_delivers_at_most_the_rated_flow(spool, p1, p2, pump_lpm):
    """Above Q_max the meter-in flows are scaled together so that they sum to Q_max; the
    meter-out edges and any back-flow into the supply are untouched; below Q_max (and with no
    limit, pump_flow = 0) nothing changes, bit for bit."""
    from excavsim.model.hydraulic_laws import meter_in_flow_law
    from excavsim.model.hydraulics import supply_flows

    paper = Machine.load("paper")
    limited = paper.replace(pump_flow=pump_lpm / 6e4)
    spool, p1, p2 = np.array(spool), np.array(p1), np.array(p2)
    q1, q2 = valve_flows(paper, spool, p1, p2)
    same1, same2, demand = supply_flows(paper, spool, q1, q2)
    assert np.array_equal(same1, q1) and np.array_equal(same2, q2)
    s1, s2, demand_limited = supply_flows(limited, spool, q1, q2)
    assert demand_limited == demand
    meter_in = np.array([meter_in_flow_law(*a) for a in zip(spool, s1, s2, strict=True)])
    before = np.array([meter_in_flow_law(*a) for a in zip(spool, q1, q2, strict=True)])
    meter_out_same = np.where(spool >= 0.0, s2 == q2, s1 == q1)
    assert np.all(meter_out_same)
    assert np.all(meter_in[before <= 0.0] == before[before <= 0.0])  # back-flow untouched
    delivered = np.sum(np.maximum(meter_in, 0.0))
    if demand > limited.pump_flow:
        assert delivered == pytest.approx(limited.pump_flow, rel=1e-12)
        scale = meter_in[before > 0.0] / before[before > 0.0]
        assert np.allclose(scale, limited.pump_flow / demand, rtol=1e-12)
    else:
        assert np.array_equal(s1, q1) and np.array_equal(s2, q2)


def test_pump_flow_is_an_optional_non_negative_machine_value():
    from excavsim.model.machine import MachineError

    paper = Machine.load("paper")
    assert paper.pump_flow == 0.0
    assert paper.sources["hydraulics.pump_flow"].startswith("[A] 0: no flow limit")
    with pytest.raises(MachineError, match="pump_flow: must not be negative"):
        paper.replace(pump_flow=-1e-3)
