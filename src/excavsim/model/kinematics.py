"""Kinematics of the boom-arm-bucket chain: tip pose, its inverse, the Jacobian and its rate.

Planar frame of the spec (section 0): origin at the boom-foot pin, x forward, y up (the paper's z).
Joint angles ``q = (theta1, theta2, theta3)`` [rad]: theta1 is the boom angle from the horizontal,
theta2 and theta3 are relative angles (arm to boom, bucket to arm), counter-clockwise positive. The
absolute link angles are ``phi1 = theta1``, ``phi2 = theta1 + theta2`` and
``phi3 = gamma = theta1 + theta2 + theta3``. The arm works elbow-up, ``theta2 < 0``. The tip is the
bucket tip, ``l3`` from the bucket pin on the bucket axis.

Equations: paper Eqs. (1)-(2) with the spec's correction [C] of Eq. (1); spec section 3 for the
inverse, the Jacobian and its time derivative.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # a type only: the machine module imports the model
    from excavsim.model.machine import Machine


# |c2| may exceed 1 by rounding alone when the wrist is exactly at full stretch or fold.
_REACH_ROUNDING = 1e-12


class UnreachableError(ValueError):
    """A tip pose whose wrist point lies outside the annulus the boom and arm can reach."""


def _joint_vector(value, name: str) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.shape != (3,):
        raise ValueError(f"{name}: expected shape (3,), got {a.shape}")
    return a


def _link_angles(q: np.ndarray) -> np.ndarray:
    """Absolute link angles (phi1, phi2, phi3) [rad], shape (3,), from relative joint angles."""
    return np.cumsum(q)


def _wrap(angle):
    """Angle (a float or an array of them) wrapped to [-pi, pi) [rad]."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def forward(machine: Machine, q) -> np.ndarray:
    """Bucket-tip pose in the vertical plane.

    Parameters
    ----------
    machine : Machine
        Uses ``link_length`` (l1, l2, l3) [m].
    q : array_like, shape (3,)
        Joint angles (theta1, theta2, theta3) [rad].

    Returns
    -------
    numpy.ndarray, shape (3,)
        ``(x, y, gamma)``: tip position [m] (x forward, y up) and bucket angle gamma = phi3 [rad].
    """
    q = _joint_vector(q, "q")
    phi = _link_angles(q)
    l = machine.link_length
    # Eq. (2) (the paper's z is y here)
    x = l @ np.cos(phi)
    y = l @ np.sin(phi)
    return np.array([x, y, phi[2]])


def forward_3d(machine: Machine, swing: float, q) -> np.ndarray:
    """Bucket-tip pose with the swing angle, in the paper's own 3-D convention.

    The paper's frame is x forward, y lateral, z up, so **z here is the planar y** of
    :func:`forward` (and of the rest of excavsim); ``swing = 0`` gives ``(x, 0, y, gamma)``.

    Parameters
    ----------
    machine : Machine
        Uses ``link_length`` (l1, l2, l3) [m].
    swing : float
        Swing angle theta0 of the upper carriage about the vertical axis [rad].
    q : array_like, shape (3,)
        Joint angles (theta1, theta2, theta3) [rad].

    Returns
    -------
    numpy.ndarray, shape (4,)
        ``(x, y, z, gamma)``: tip position [m] and bucket angle [rad].

    Notes
    -----
    Follows the spec's correction [C] of Eq. (1): the paper's y line has ``sin`` of the link angles
    inside the bracket; the horizontal reach is a sum of cosines, so
    ``y = sin(theta0) [l1 cos(phi1) + l2 cos(phi2) + l3 cos(phi3)]``.
    """
    q = _joint_vector(q, "q")
    phi = _link_angles(q)
    l = machine.link_length
    reach = l @ np.cos(phi)  # horizontal distance from the swing axis [m]
    # Eq. (1) with [C]: the y line uses cos terms, like the x line
    return np.array(
        [math.cos(swing) * reach, math.sin(swing) * reach, l @ np.sin(phi), phi[2]],
    )


def inverse(machine: Machine, x: float, y: float, gamma: float) -> np.ndarray:
    """Joint angles of the elbow-up branch (theta2 <= 0) that put the tip at ``(x, y, gamma)``.

    Parameters
    ----------
    machine : Machine
        Uses ``link_length`` (l1, l2, l3) [m].
    x, y : float
        Tip position [m] (x forward, y up).
    gamma : float
        Bucket angle phi3 [rad].

    Returns
    -------
    numpy.ndarray, shape (3,)
        ``(theta1, theta2, theta3)`` [rad]; theta1 and theta3 wrapped to [-pi, pi), theta2 in
        [-pi, 0]. ``forward`` of the result gives ``gamma`` up to a multiple of 2 pi.

    Raises
    ------
    ValueError
        When a coordinate is not finite.
    UnreachableError
        When the wrist point (bucket pin) is outside ``|l1 - l2| <= r_w <= l1 + l2``. Joint ranges
        are not checked here.
    """
    if not all(math.isfinite(v) for v in (x, y, gamma)):
        raise ValueError(f"tip pose (x, y, gamma) = ({x}, {y}, {gamma}): not finite")
    l1, l2, l3 = (float(v) for v in machine.link_length)
    # Spec section 3: wrist point (bucket pin)
    x_w = x - l3 * math.cos(gamma)
    y_w = y - l3 * math.sin(gamma)
    c2 = (x_w * x_w + y_w * y_w - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    if not abs(c2) <= 1.0 + _REACH_ROUNDING:
        raise UnreachableError(
            f"tip pose (x, y, gamma) = ({x:.3f} m, {y:.3f} m, {math.degrees(gamma):.2f} deg) "
            f"is out of reach: wrist distance {math.hypot(x_w, y_w):.3f} m, "
            f"outside the boom-arm reach {abs(l1 - l2):.3f} .. {l1 + l2:.3f} m"
        )
    theta2 = -math.acos(min(1.0, max(-1.0, c2)))  # elbow-up branch
    theta1 = math.atan2(y_w, x_w) - math.atan2(l2 * math.sin(theta2), l1 + l2 * math.cos(theta2))
    theta1 = _wrap(theta1)
    theta3 = _wrap(gamma - theta1 - theta2)
    return np.array([theta1, theta2, theta3])


def inverse_batch(machine: Machine, points, gamma: float) -> np.ndarray:
    """Vectorised :func:`inverse` for (N, 2) tip positions at one orientation -> (N, 3) [rad].

    Rows that cannot be reached are NaN (no exception): for validation over dense samplings of a
    path. ``tests/test_kinematics.py`` holds it equal to :func:`inverse`.
    """
    p = np.atleast_2d(np.asarray(points, dtype=float))
    l1, l2, l3 = (float(v) for v in machine.link_length)
    x_w = p[:, 0] - l3 * math.cos(gamma)
    y_w = p[:, 1] - l3 * math.sin(gamma)
    c2 = (x_w * x_w + y_w * y_w - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    reachable = np.abs(c2) <= 1.0 + _REACH_ROUNDING
    theta2 = -np.arccos(np.clip(c2, -1.0, 1.0))
    theta1 = np.arctan2(y_w, x_w) - np.arctan2(l2 * np.sin(theta2), l1 + l2 * np.cos(theta2))
    theta1 = _wrap(theta1)
    theta3 = _wrap(gamma - theta1 - theta2)
    q = np.column_stack([theta1, theta2, theta3])
    q[~reachable] = np.nan
    return q


def jacobian(machine: Machine, q) -> np.ndarray:
    """Jacobian of the tip pose ``(x, y, gamma)`` with respect to the joint angles.

    Parameters
    ----------
    machine : Machine
        Uses ``link_length`` (l1, l2, l3) [m].
    q : array_like, shape (3,)
        Joint angles [rad].

    Returns
    -------
    numpy.ndarray, shape (3, 3)
        ``J`` with ``(xdot, ydot, gammadot) = J @ qdot``; rows 1-2 [m/rad], row 3 [-]. Rows 1-2 are
        ``J_xy``, which maps a tip force to joint torques (``tau_e = J_xy.T @ F_e``).
    """
    q = _joint_vector(q, "q")
    phi = _link_angles(q)
    l = machine.link_length
    # Spec section 3. Column j collects the links from j outwards: reverse cumulative sums.
    ls = (l * np.sin(phi))[::-1].cumsum()[::-1]
    lc = (l * np.cos(phi))[::-1].cumsum()[::-1]
    return np.array([-ls, lc, np.ones(3)])


def jacobian_dot(machine: Machine, q, qd) -> np.ndarray:
    """Time derivative of :func:`jacobian` along the joint velocity ``qd``.

    Parameters
    ----------
    machine : Machine
        Uses ``link_length`` (l1, l2, l3) [m].
    q : array_like, shape (3,)
        Joint angles [rad].
    qd : array_like, shape (3,)
        Joint velocities [rad/s].

    Returns
    -------
    numpy.ndarray, shape (3, 3)
        ``dJ/dt``; rows 1-2 [m/(rad s)], row 3 zero. The tip acceleration is
        ``J @ qdd + jacobian_dot(q, qd) @ qd``.
    """
    q = _joint_vector(q, "q")
    qd = _joint_vector(qd, "qd")
    phi = _link_angles(q)
    phid = np.cumsum(qd)  # (phi1dot, phi2dot, phi3dot)
    l = machine.link_length
    # Spec section 3: l_i s_i -> l_i c_i phidot_i and l_i c_i -> -l_i s_i phidot_i
    lc = (l * np.cos(phi) * phid)[::-1].cumsum()[::-1]
    ls = (l * np.sin(phi) * phid)[::-1].cumsum()[::-1]
    return np.array([-lc, -ls, np.zeros(3)])
