"""Rigid-body dynamics of the boom-arm-bucket chain in the vertical plane.

Equation of motion, paper Eq. (3) with ``H = h + G`` split as in docs/basis.md §2::

    D(q) qdd + h(q, qd) + G(q) = tau - J_xy(q).T @ F_e

``q = (theta1, theta2, theta3)`` [rad] are the joint angles of :mod:`excavsim.model.kinematics`
(relative angles, phi_i their cumulative sums), ``tau`` [N m] the joint torques of the cylinders and
``F_e`` [N] the force the tip exerts on the environment (x forward, y up).

Link i is a rigid body of mass m_i with its centre of mass c_i from joint i on the link axis and
inertia I_i about that centre; the cylinder masses are lumped into the links [A] (the machine file
says so for each mass), and the I_i of the paper machine are slender-rod values m l^2 / 12 from the
data file, not a modelling choice made here.

The closed forms are those of docs/basis.md §2. They were re-derived (Lagrange, ``D = T.T D_phi T``
with ``T`` the lower-triangular matrix of ones) and found correct as printed; the tests hold them
against pinocchio, MuJoCo, the kinetic and potential energies and the Christoffel symbols of D.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from excavsim.model.kernel import inline_kernel
from excavsim.model.kinematics import jacobian

if TYPE_CHECKING:  # a type only: the machine module imports the model
    from excavsim.model.machine import Machine


def _joint_vector(value, name: str) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.shape != (3,):
        raise ValueError(f"{name}: expected shape (3,), got {a.shape}")
    return a


class RigidBodyConstants(NamedTuple):
    """The shorthand of docs/basis.md §2 for a machine: what D, h and G are made of."""

    d1: float  # [kg m^2], D's diagonal constants
    d2: float
    d3: float
    k_a: float  # [kg m^2], the couplings of D and h
    k_b: float
    k_c: float
    g1: float  # [N m], G_i = g_i cos(phi_i) + G_{i+1}
    g2: float
    g3: float


def rigid_body_constants(machine: Machine) -> RigidBodyConstants:
    """``d_i``, ``k_a, k_b, k_c`` and the gravity coefficients of docs/basis.md §2 (the one place
    they are derived: plant_params packs these into the compiled core's P)."""
    l1, l2, _ = machine.link_length
    m1, m2, m3 = machine.link_mass
    c1, c2, c3 = machine.com_distance
    i1, i2, i3 = machine.link_inertia
    g = machine.gravity
    return RigidBodyConstants(
        d1=i1 + i2 + i3 + m1 * c1**2 + m2 * (l1**2 + c2**2) + m3 * (l1**2 + l2**2 + c3**2),
        d2=i2 + i3 + m2 * c2**2 + m3 * (l2**2 + c3**2),
        d3=i3 + m3 * c3**2,
        k_a=l1 * (m2 * c2 + m3 * l2),
        k_b=m3 * l1 * c3,
        k_c=m3 * l2 * c3,
        g1=g * (m1 * c1 + (m2 + m3) * l1),
        g2=g * (m2 * c2 + m3 * l2),
        g3=g * m3 * c3,
    )


# --------------------------------------------------------------------------- the laws, compiled
# The terms of Eq. (3) as scalar kernels (excavsim.model.kernel), on the constants of
# :func:`rigid_body_constants` and the cosines and sines of the relative angles theta2, theta3,
# theta2 + theta3 (D, h) or of the absolute angles phi_i (G): the compiled plant and reference
# model call them with the numbers packed in P, the numpy functions below with those of
# rigid_body_constants. Written in pure arithmetic, so ``law.py_func`` also evaluates them on arrays.


@inline_kernel
def mass_matrix_law(d1, d2, d3, k_a, k_b, k_c, cos2, cos3, cos23):
    """(D11, D12, D13, D22, D23, D33) of D(q) (docs/basis.md §2, the paper's D of Eq. 3) from
    cos(theta2), cos(theta3), cos(theta2 + theta3)."""
    return (
        d1 + 2.0 * k_a * cos2 + 2.0 * k_b * cos23 + 2.0 * k_c * cos3,
        d2 + k_a * cos2 + k_b * cos23 + 2.0 * k_c * cos3,
        d3 + k_b * cos23 + k_c * cos3,
        d2 + 2.0 * k_c * cos3,
        d3 + k_c * cos3,
        d3,
    )


@inline_kernel
def velocity_products_law(k_a, k_b, k_c, sin2, sin3, sin23, w1, w2, w3):
    """(h1, h2, h3) = C(q, qd) qd (docs/basis.md §2) from sin(theta2), sin(theta3),
    sin(theta2 + theta3) and the joint rates ``w`` [rad/s]."""
    s_a = k_a * sin2 + k_b * sin23
    s_b = k_b * sin23 + k_c * sin3
    s_c = k_c * sin3
    h1 = (
        -2.0 * s_a * w1 * w2
        - 2.0 * s_b * w1 * w3
        - s_a * w2 * w2
        - 2.0 * s_b * w2 * w3
        - s_b * w3 * w3
    )
    h2 = s_a * w1 * w1 - 2.0 * s_c * w1 * w3 - 2.0 * s_c * w2 * w3 - s_c * w3 * w3
    h3 = s_b * w1 * w1 + 2.0 * s_c * w1 * w2 + s_c * w2 * w2
    return h1, h2, h3


@inline_kernel
def gravity_law(g1, g2, g3, cos1, cos2, cos3):
    """(G1, G2, G3) = dV/dq (docs/basis.md §2) from the cosines of the absolute link angles."""
    G3 = g3 * cos3
    G2 = g2 * cos2 + G3
    G1 = g1 * cos1 + G2
    return G1, G2, G3


@inline_kernel
def solve_symmetric3(D11, D12, D13, D22, D23, D33, b1, b2, b3):
    """x of D x = b for a symmetric 3x3 D (its six distinct entries), by the adjugate."""
    A11 = D22 * D33 - D23 * D23
    A12 = D13 * D23 - D12 * D33
    A13 = D12 * D23 - D13 * D22
    A22 = D11 * D33 - D13 * D13
    A23 = D12 * D13 - D11 * D23
    A33 = D11 * D22 - D12 * D12
    inv_det = 1.0 / (D11 * A11 + D12 * A12 + D13 * A13)
    return (
        (A11 * b1 + A12 * b2 + A13 * b3) * inv_det,
        (A12 * b1 + A22 * b2 + A23 * b3) * inv_det,
        (A13 * b1 + A23 * b2 + A33 * b3) * inv_det,
    )


# --------------------------------------------------------------------------- numpy functions
def mass_matrix(machine: Machine, q) -> np.ndarray:
    """Joint-space inertia matrix D(q).

    Parameters
    ----------
    machine : Machine
        Uses ``link_length``, ``link_mass``, ``com_distance``, ``link_inertia``.
    q : array_like, shape (3,) or (N, 3)
        Joint angles [rad]; (N, 3): N poses at once.

    Returns
    -------
    numpy.ndarray, shape (3, 3) or (N, 3, 3)
        D [kg m^2], symmetric positive definite; depends on theta2 and theta3 only.
    """
    c = rigid_body_constants(machine)
    if np.ndim(q) == 2:
        q = np.asarray(q, dtype=float)
        if q.shape[1] != 3:
            raise ValueError(f"q: expected shape (3,) or (N, 3), got {q.shape}")
        cos2, cos3, cos23 = np.cos(q[:, 1]), np.cos(q[:, 2]), np.cos(q[:, 1] + q[:, 2])
        d11, d12, d13, d22, d23, d33 = mass_matrix_law.py_func(
            c.d1, c.d2, c.d3, c.k_a, c.k_b, c.k_c, cos2, cos3, cos23
        )
        d = np.empty((len(q), 3, 3))
        d[:, 0, 0], d[:, 1, 1], d[:, 2, 2] = d11, d22, d33
        d[:, 0, 1] = d[:, 1, 0] = d12
        d[:, 0, 2] = d[:, 2, 0] = d13
        d[:, 1, 2] = d[:, 2, 1] = d23
        return d
    q = _joint_vector(q, "q")
    cos2, cos3, cos23 = math.cos(q[1]), math.cos(q[2]), math.cos(q[1] + q[2])
    d11, d12, d13, d22, d23, d33 = mass_matrix_law(
        c.d1, c.d2, c.d3, c.k_a, c.k_b, c.k_c, cos2, cos3, cos23
    )
    return np.array([[d11, d12, d13], [d12, d22, d23], [d13, d23, d33]])


def coriolis(machine: Machine, q, qd) -> np.ndarray:
    """Coriolis and centrifugal torques h(q, qd), the velocity-product part of the paper's H.

    Parameters
    ----------
    machine : Machine
        Uses ``link_length``, ``link_mass``, ``com_distance``.
    q : array_like, shape (3,)
        Joint angles [rad].
    qd : array_like, shape (3,)
        Joint velocities [rad/s].

    Returns
    -------
    numpy.ndarray, shape (3,)
        h [N m]; ``h = C(q, qd) @ qd`` with C from the Christoffel symbols of D.
    """
    q = _joint_vector(q, "q")
    w1, w2, w3 = _joint_vector(qd, "qd")
    c = rigid_body_constants(machine)
    sin2, sin3, sin23 = math.sin(q[1]), math.sin(q[2]), math.sin(q[1] + q[2])
    return np.array(velocity_products_law(c.k_a, c.k_b, c.k_c, sin2, sin3, sin23, w1, w2, w3))


def gravity(machine: Machine, q) -> np.ndarray:
    """Gravity torques G(q) = dV/dq, the position-only part of the paper's H.

    Parameters
    ----------
    machine : Machine
        Uses ``gravity``, ``link_length``, ``link_mass``, ``com_distance``.
    q : array_like, shape (3,)
        Joint angles [rad].

    Returns
    -------
    numpy.ndarray, shape (3,)
        G [N m]; the torques the joints must supply to hold ``q`` at rest.
    """
    q = _joint_vector(q, "q")
    c = rigid_body_constants(machine)
    cos_phi = np.cos(np.cumsum(q))
    return np.array(gravity_law(c.g1, c.g2, c.g3, cos_phi[0], cos_phi[1], cos_phi[2]))


def acceleration(machine: Machine, q, qd, tau, tip_force) -> np.ndarray:
    """Joint accelerations from Eq. (3): ``qdd = D^-1 (tau - J_xy.T F_e - h - G)``.

    Parameters
    ----------
    machine : Machine
        The rigid-body parameters.
    q, qd : array_like, shape (3,)
        Joint angles [rad] and velocities [rad/s].
    tau : array_like, shape (3,)
        Joint torques from the cylinders [N m].
    tip_force : array_like, shape (2,)
        Force the tip exerts on the environment, ``(F_x, F_y)`` [N]; zeros in free space.

    Returns
    -------
    numpy.ndarray, shape (3,)
        qdd [rad/s^2].
    """
    tau = _joint_vector(tau, "tau")
    f_e = np.asarray(tip_force, dtype=float)
    if f_e.shape != (2,):
        raise ValueError(f"tip_force: expected shape (2,), got {f_e.shape}")
    tau_e = jacobian(machine, q)[:2].T @ f_e  # Eq. (3): tau_e = J_xy^T F_e
    rhs = tau - tau_e - coriolis(machine, q, qd) - gravity(machine, q)
    d = mass_matrix(machine, q)
    return np.array(solve_symmetric3(d[0, 0], d[0, 1], d[0, 2], d[1, 1], d[1, 2], d[2, 2], *rhs))


def link_com_positions(machine: Machine, q) -> np.ndarray:
    """Positions of the three link centres of mass.

    Parameters
    ----------
    machine : Machine
        Uses ``link_length``, ``com_distance``.
    q : array_like, shape (3,)
        Joint angles [rad].

    Returns
    -------
    numpy.ndarray, shape (3, 2)
        Row i is ``(x, y)`` [m] of link i (boom, arm, bucket) in the base frame.
    """
    q = _joint_vector(q, "q")
    phi = np.cumsum(q)
    axis = np.column_stack([np.cos(phi), np.sin(phi)])  # (3, 2) unit vectors along the links
    joints = np.vstack([np.zeros(2), np.cumsum(machine.link_length[:2, None] * axis[:2], axis=0)])
    return joints + machine.com_distance[:, None] * axis


def kinetic_energy(machine: Machine, q, qd) -> float:
    """Kinetic energy of the three links [J], from their centre-of-mass and angular velocities.

    Computed body by body (``sum m_i |v_i|^2 / 2 + I_i phidot_i^2 / 2``), not from D, so that
    ``qd @ D @ qd / 2`` can be checked against it.

    Parameters
    ----------
    machine : Machine
        Uses ``link_length``, ``link_mass``, ``com_distance``, ``link_inertia``.
    q : array_like, shape (3,)
        Joint angles [rad].
    qd : array_like, shape (3,)
        Joint velocities [rad/s].
    """
    q = _joint_vector(q, "q")
    qd = _joint_vector(qd, "qd")
    phi = np.cumsum(q)
    phid = np.cumsum(qd)
    normal = np.column_stack([-np.sin(phi), np.cos(phi)])  # d(axis_i)/d(phi_i)
    # Velocity of each link's proximal joint, then of its centre of mass.
    joint_vel = np.vstack(
        [np.zeros(2), np.cumsum((machine.link_length * phid)[:2, None] * normal[:2], axis=0)]
    )
    com_vel = joint_vel + (machine.com_distance * phid)[:, None] * normal
    translation = machine.link_mass @ np.sum(com_vel**2, axis=1)
    rotation = machine.link_inertia @ phid**2
    return 0.5 * float(translation + rotation)


def potential_energy(machine: Machine, q) -> float:
    """Potential energy of the three links [J]; zero with every centre of mass at y = 0.

    Parameters
    ----------
    machine : Machine
        Uses ``gravity``, ``link_length``, ``link_mass``, ``com_distance``.
    q : array_like, shape (3,)
        Joint angles [rad].
    """
    return float(machine.gravity * (machine.link_mass @ link_com_positions(machine, q)[:, 1]))
