"""Kinematics: analytic identities (Jacobian and its rate by finite differences, IK/FK round trips),
the reach error, and the 3-D form of Eq. (1)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from excavsim.model import kinematics as km
from excavsim.model.kinematics import (
    UnreachableError,
    forward,
    forward_3d,
    inverse,
    jacobian,
    jacobian_dot,
)
from excavsim.model.machine import Machine

MACHINE = Machine.load("paper")
FD_STEP = 1e-6  # [rad] central differences: truncation ~1e-12, rounding ~1e-10 relative


def _random_state(seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A joint state inside the declared ranges and a joint velocity of order 1 rad/s."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(MACHINE.joint_min, MACHINE.joint_max)
    qd = rng.normal(scale=1.0, size=3)
    return q, qd


def _angle_difference(a: float, b: float) -> float:
    return abs((a - b + math.pi) % (2.0 * math.pi) - math.pi)


# ---------------------------------------------------------------- forward kinematics


def test_forward_at_a_known_pose():
    """Stretched horizontally the tip is at l1 + l2 + l3; folded straight down it hangs below J3."""
    l1, l2, l3 = MACHINE.link_length
    np.testing.assert_allclose(forward(MACHINE, [0.0, 0.0, 0.0]), [l1 + l2 + l3, 0.0, 0.0])
    np.testing.assert_allclose(
        forward(MACHINE, [math.pi / 2, -math.pi / 2, -math.pi / 2]),
        [l2, l1 - l3, -math.pi / 2],
        atol=1e-12,
    )


def test_forward_rejects_a_wrong_shape():
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        forward(MACHINE, [0.1, 0.2])


# ---------------------------------------------------------------- Jacobian and its rate


@pytest.mark.parametrize("seed", range(20))
def test_jacobian_matches_central_differences(seed):
    q, _ = _random_state(seed)
    numeric = np.empty((3, 3))
    for j in range(3):
        dq = np.zeros(3)
        dq[j] = FD_STEP
        numeric[:, j] = (forward(MACHINE, q + dq) - forward(MACHINE, q - dq)) / (2.0 * FD_STEP)
    np.testing.assert_allclose(jacobian(MACHINE, q), numeric, rtol=0.0, atol=1e-8)


@pytest.mark.parametrize("seed", range(20))
def test_jacobian_dot_matches_central_differences_along_qd(seed):
    q, qd = _random_state(seed)
    numeric = (jacobian(MACHINE, q + FD_STEP * qd) - jacobian(MACHINE, q - FD_STEP * qd)) / (
        2.0 * FD_STEP
    )
    np.testing.assert_allclose(jacobian_dot(MACHINE, q, qd), numeric, rtol=0.0, atol=1e-8)


@pytest.mark.parametrize("seed", range(5))
def test_jacobian_dot_gives_the_tip_acceleration(seed):
    """Second difference of the pose along q(t) = q + qd t + qdd t^2 / 2 equals J qdd + Jdot qd."""
    q, qd = _random_state(seed)
    qdd = np.random.default_rng(100 + seed).normal(size=3)
    dt = 1e-4

    def pose(t):
        return forward(MACHINE, q + qd * t + 0.5 * qdd * t * t)

    numeric = (pose(dt) - 2.0 * pose(0.0) + pose(-dt)) / dt**2
    analytic = jacobian(MACHINE, q) @ qdd + jacobian_dot(MACHINE, q, qd) @ qd
    np.testing.assert_allclose(analytic, numeric, rtol=0.0, atol=1e-5)


# ---------------------------------------------------------------- inverse kinematics

joint_states = st.tuples(
    *(
        st.floats(float(lo), float(hi), allow_nan=False)
        for lo, hi in zip(MACHINE.joint_min, MACHINE.joint_max, strict=True)
    )
)


@settings(max_examples=300, derandomize=True, database=None, deadline=None)
@given(joint_states)
def test_inverse_of_forward_returns_the_joint_angles(q):
    """Every state in the declared ranges (theta2 <= -10 deg, elbow-up) is recovered."""
    q = np.array(q)
    assert q[1] < 0.0
    x, y, gamma = forward(MACHINE, q)
    np.testing.assert_allclose(inverse(MACHINE, x, y, gamma), q, rtol=0.0, atol=1e-9)


l1, l2, l3 = (float(v) for v in MACHINE.link_length)
tip_poses = st.tuples(
    st.floats(abs(l1 - l2) + 1e-3, l1 + l2 - 1e-3),  # wrist distance [m]
    st.floats(-math.pi, math.pi),  # wrist direction [rad]
    st.floats(-math.pi, math.pi),  # gamma [rad]
)


@settings(max_examples=300, derandomize=True, database=None, deadline=None)
@given(tip_poses)
def test_forward_of_inverse_returns_the_pose(pose):
    """Any pose with the wrist inside the reachable annulus: elbow-up solution, same pose back."""
    r_w, direction, gamma = pose
    x = r_w * math.cos(direction) + l3 * math.cos(gamma)
    y = r_w * math.sin(direction) + l3 * math.sin(gamma)
    q = inverse(MACHINE, x, y, gamma)
    assert q[1] <= 0.0
    x2, y2, gamma2 = forward(MACHINE, q)
    assert abs(x2 - x) < 1e-9 and abs(y2 - y) < 1e-9
    assert _angle_difference(gamma2, gamma) < 1e-12


def test_inverse_at_the_task_start_pose():
    """Initial state (docs/basis.md §7.2): IK((6, 1.5) m, -90 deg) = (40.89, -38.38, -92.51) deg."""
    q = inverse(MACHINE, 6.0, 1.5, math.radians(-90.0))
    np.testing.assert_allclose(np.degrees(q), [40.89, -38.38, -92.51], atol=0.005)


def test_inverse_at_full_stretch_tolerates_rounding():
    q = inverse(MACHINE, *forward(MACHINE, [0.3, 0.0, -0.5]))
    np.testing.assert_allclose(q, [0.3, 0.0, -0.5], atol=1e-7)


def test_unreachable_far_point_names_the_point_and_the_reach():
    with pytest.raises(UnreachableError) as info:
        inverse(MACHINE, 20.0, 1.0, math.radians(-90.0))
    message = str(info.value)
    assert isinstance(info.value, ValueError)
    assert "\n" not in message
    wrist = math.hypot(20.0, 1.0 + l3)
    for part in ("20.000 m", "1.000 m", "-90.00 deg", f"{abs(l1 - l2):.3f}", f"{l1 + l2:.3f}"):
        assert part in message
    assert f"wrist distance {wrist:.3f} m" in message


def test_unreachable_near_point_inside_the_inner_radius():
    """A wrist closer to the boom foot than |l1 - l2| cannot be reached either."""
    with pytest.raises(UnreachableError, match="wrist distance 0.500 m"):
        inverse(MACHINE, 0.5 + l3, 0.0, 0.0)


def test_inverse_rejects_non_finite_input():
    with pytest.raises(ValueError, match="not finite"):
        inverse(MACHINE, math.nan, 1.0, 0.0)


# ---------------------------------------------------------------- 3-D form, Eq. (1)


@pytest.mark.parametrize("seed", range(5))
def test_forward_3d_without_swing_is_the_planar_pose(seed):
    q, _ = _random_state(seed)
    x, y, gamma = forward(MACHINE, q)
    np.testing.assert_allclose(forward_3d(MACHINE, 0.0, q), [x, 0.0, y, gamma], atol=1e-15)


@pytest.mark.parametrize("swing_deg", [-120.0, -30.0, 15.0, 90.0, 180.0])
def test_forward_3d_rotates_the_planar_tip_about_the_vertical(swing_deg):
    """Swing is a rotation about the vertical z axis: x, y rotate, z and gamma stay."""
    q, _ = _random_state(7)
    swing = math.radians(swing_deg)
    x, y, gamma = forward(MACHINE, q)
    c, s = math.cos(swing), math.sin(swing)
    rot_z = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    tip = forward_3d(MACHINE, swing, q)
    np.testing.assert_allclose(tip[:3], rot_z @ [x, 0.0, y], atol=1e-12)
    assert tip[3] == gamma


def test_forward_3d_lateral_line_uses_cosines():
    """The correction [C] of Eq. (1) in docs/basis.md §0: at theta0 = 90 deg the lateral offset is
    the horizontal reach, which the paper's sin-bracket would get wrong (it would give the
    height)."""
    q = np.array([0.6, -0.9, -1.2])
    x, y, _ = forward(MACHINE, q)
    tip = forward_3d(MACHINE, math.pi / 2, q)
    assert abs(tip[0]) < 1e-12
    assert tip[1] == pytest.approx(x, abs=1e-12)
    assert abs(tip[1] - y) > 0.1


def test_vectorised_inverse_equals_the_scalar_one():
    from excavsim.model import kinematics as km
    from excavsim.model.machine import Machine

    m = Machine.load("paper")
    rng = np.random.default_rng(9)
    points = np.column_stack([rng.uniform(2.0, 8.0, 400), rng.uniform(-3.0, 4.0, 400)])
    gamma = -np.pi / 2
    batch = km.inverse_batch(m, points, gamma)
    reached = 0
    for p, q in zip(points, batch, strict=True):
        try:
            expected = km.inverse(m, p[0], p[1], gamma)
        except km.UnreachableError:
            assert np.all(np.isnan(q))
            continue
        reached += 1
        assert np.allclose(q, expected, rtol=0, atol=1e-12)
    assert 50 < reached < 400


# --- the tip state of the compiled measurement and Cramer's rule --------------------------------
@given(
    st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3),
    st.lists(st.floats(-2.0, 2.0), min_size=3, max_size=3),
)
@settings(max_examples=200, deadline=None)
def test_tip_state_and_solve3(q, qd):
    """The tip state's velocity (its own form, on absolute link rates) against J qd, its pose
    against a plain sum over the links, and Cramer's rule against J. (forward, jacobian and
    jacobian_dot are the kernels; pinocchio and finite differences check them.)"""
    m = Machine.load("paper")
    lengths = np.ascontiguousarray(m.link_length)
    q, qd = np.array(q), np.array(qd)
    phi = np.cumsum(q)
    plain = [sum(m.link_length * np.cos(phi)), sum(m.link_length * np.sin(phi)), phi[2]]
    pose = km.forward(m, q)
    np.testing.assert_allclose(pose, plain, rtol=0, atol=1e-12)
    J = km.jacobian(m, q)
    x = np.concatenate([q, qd, np.zeros(12)])
    tx, ty, gamma, vx, vy = km.tip_state(lengths, x)
    np.testing.assert_allclose([tx, ty, gamma], pose, rtol=0, atol=1e-12)
    np.testing.assert_allclose([vx, vy], (J @ qd)[:2], rtol=0, atol=1e-11)
    if np.linalg.cond(J) < 1e6:  # Cramer's rule where J is not near its stretched-arm singularity
        b = np.array([0.3, -0.2, 0.1])
        solved = np.empty(3)
        km.solve3(J, b, solved)
        np.testing.assert_allclose(J @ solved, b, rtol=0, atol=1e-9)
