"""Cylinder linkages: joint angle <-> cylinder length, and the moment arm r = dL/dtheta.

The paper leaves the linkages implicit; the geometry is that of docs/basis.md §1.7 ("Cylinder
geometry and moment arms"). Boom and arm cylinders close a triangle with their joint,
``L = sqrt(a^2 + b^2 - 2ab cos(psi))``, ``psi = sigma*theta + phi``. The bucket cylinder drives the
bucket through a four-bar (rocker M-N, link N-K) in the arm frame (origin J2, u toward
J3 = (l2, 0)).
The stroke is ``x_p = L - L_min``; by virtual work the cylinder force F maps to the joint torque
``tau = r * F`` (one cylinder per joint, so the map is diagonal).

All functions take ``q``: (3,) joint angles (theta1, theta2, theta3) [rad] and return (3,) arrays
ordered (boom, arm, bucket).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from excavsim.model.joints import JOINTS

if TYPE_CHECKING:  # a type only: the machine module imports the model
    from excavsim.model.machine import Machine

_FD_STEP = 1e-6  # [rad] central-difference step for the bucket's dr/dtheta

#: The Machine fields the linkages read (tests/test_linkage.py checks no other field changes a
#: cylinder length): what is derived from the geometry alone can be cached on these.
GEOMETRY_FIELDS = (
    "link_length",
    "stroke_max",
    "cylinder_length_min",
    "triangle_pin_a",
    "triangle_pin_b",
    "triangle_pin_angle",
    "triangle_direction",
    "fourbar_base",
    "fourbar_rocker_pivot",
    "fourbar_crank_length",
    "fourbar_crank_angle",
    "fourbar_link_length",
    "fourbar_rocker_length",
)


def geometry_key(machine: Machine) -> tuple[bytes, ...]:
    """A hashable key of the machine's linkage geometry (:data:`GEOMETRY_FIELDS`)."""
    return tuple(np.asarray(getattr(machine, f), dtype=float).tobytes() for f in GEOMETRY_FIELDS)


def _triangle(machine: Machine, i: int, theta: float) -> tuple[float, float, float]:
    """Length L [m], moment arm r [m/rad] and dr/dtheta [m/rad^2] of triangle cylinder i (0, 1)."""
    a, b = machine.triangle_pin_a[i], machine.triangle_pin_b[i]
    sigma = machine.triangle_direction[i]
    psi = sigma * theta + machine.triangle_pin_angle[i]
    length = math.sqrt(a * a + b * b - 2.0 * a * b * math.cos(psi))
    r = sigma * a * b * math.sin(psi) / length
    r_prime = (a * b * math.cos(psi) - r * r) / length
    return length, r, r_prime


def fourbar_points(machine: Machine, theta3: float) -> dict[str, np.ndarray]:
    """Points of the bucket four-bar in the arm frame [m]: J3, K (bucket), M (rocker pivot), N, C.

    N, where rocker and link meet the cylinder rod, is the intersection of the circles
    |N-K| = l_KN and |N-M| = l_MN on the side away from the arm (larger v). Raises ``ValueError``
    when the four-bar cannot close at ``theta3``.
    """
    l2 = machine.link_length[1]
    j3 = np.array([l2, 0.0])
    ang = theta3 + machine.fourbar_crank_angle
    k = j3 + machine.fourbar_crank_length * np.array([math.cos(ang), math.sin(ang)])
    m = j3 + machine.fourbar_rocker_pivot
    d_vec = k - m
    d = math.hypot(d_vec[0], d_vec[1])
    r_mn, r_kn = machine.fourbar_rocker_length, machine.fourbar_link_length
    along = (r_mn**2 - r_kn**2 + d**2) / (2.0 * d)
    h2 = r_mn**2 - along**2
    if not h2 >= 0.0:
        raise ValueError(f"bucket four-bar cannot close at theta3 = {math.degrees(theta3):.2f} deg")
    h = math.sqrt(h2)
    base = m + along * d_vec / d
    perp = np.array([-d_vec[1], d_vec[0]]) / d
    n1, n2 = base + h * perp, base - h * perp
    n = n1 if n1[1] >= n2[1] else n2
    return {"J3": j3, "K": k, "M": m, "N": n, "C": np.asarray(machine.fourbar_base, dtype=float)}


def _bucket(machine: Machine, theta3: float) -> tuple[float, float]:
    """Length L3 [m] and moment arm r3 = dL3/dtheta3 [m/rad] of the bucket cylinder."""
    pts = fourbar_points(machine, theta3)
    k, m, n, c, j3 = pts["K"], pts["M"], pts["N"], pts["C"], pts["J3"]
    nc = n - c
    length = math.hypot(nc[0], nc[1])
    k_rate = np.array([-(k - j3)[1], (k - j3)[0]])  # dK/dtheta3 = z x (K - J3)
    # Rigid link and rocker: (N-K).(dN - dK) = 0 and (N-M).dN = 0.
    a = np.array([n - k, n - m])
    n_rate = np.linalg.solve(a, np.array([(n - k) @ k_rate, 0.0]))
    return length, float(nc @ n_rate) / length


def cylinder_length(machine: Machine, q: np.ndarray) -> np.ndarray:
    """Pin-to-pin cylinder lengths L_i(theta_i) [m], shape (3,)."""
    return np.array(
        [_triangle(machine, 0, q[0])[0], _triangle(machine, 1, q[1])[0], _bucket(machine, q[2])[0]]
    )


def stroke(machine: Machine, q: np.ndarray) -> np.ndarray:
    """Cylinder strokes x_p = L(theta) - L_min [m], shape (3,); valid in [0, S]."""
    return cylinder_length(machine, q) - machine.cylinder_length_min


def moment_arm(machine: Machine, q: np.ndarray) -> np.ndarray:
    """Moment arms r_i = dL_i/dtheta_i [m/rad], shape (3,); stroke rate is r * thetadot."""
    return np.array(
        [_triangle(machine, 0, q[0])[1], _triangle(machine, 1, q[1])[1], _bucket(machine, q[2])[1]]
    )


def moment_arm_derivative(machine: Machine, q: np.ndarray) -> np.ndarray:
    """dr_i/dtheta_i [m/rad^2], shape (3,).

    Analytic for the triangles; a central difference (step 1e-6 rad) for the bucket.
    """
    h = _FD_STEP
    bucket = (_bucket(machine, q[2] + h)[1] - _bucket(machine, q[2] - h)[1]) / (2.0 * h)
    return np.array([_triangle(machine, 0, q[0])[2], _triangle(machine, 1, q[1])[2], bucket])


def triangle_angle(machine: Machine, i: int, stroke: float, clamp: bool = False) -> float:
    """Joint angle [rad] of triangle cylinder i (0 boom, 1 arm) at ``stroke`` [m], any range.

    Inverts the law of cosines on the branch psi in [0, pi]. Raises ``ValueError`` naming the
    cylinder when no triangle closes with that length, unless ``clamp`` (then the nearest
    closing angle: the triangle folded flat).
    """
    a, b = machine.triangle_pin_a[i], machine.triangle_pin_b[i]
    length = stroke + machine.cylinder_length_min[i]
    cos_psi = (a * a + b * b - length * length) / (2.0 * a * b)
    if not -1.0 <= cos_psi <= 1.0:
        if not clamp:
            raise ValueError(
                f"{JOINTS[i]} cylinder stroke {stroke * 1e3:.1f} mm: no triangle closes with this "
                f"length"
            )
        cos_psi = min(1.0, max(-1.0, cos_psi))
    return (math.acos(cos_psi) - machine.triangle_pin_angle[i]) / machine.triangle_direction[i]


def joint_angle(machine: Machine, x_p: np.ndarray) -> np.ndarray:
    """Inverse of :func:`stroke`: joint angles [rad] for strokes ``x_p`` [m], shape (3,).

    Solved within each joint's declared range; raises ``ValueError`` naming the cylinder when a
    stroke is outside [0, S] or is not reached within the declared range.
    """
    x_p = np.asarray(x_p, dtype=float)
    for i, joint in enumerate(JOINTS):
        s_max = machine.stroke_max[i]
        if not 0.0 <= x_p[i] <= s_max:  # also rejects NaN
            raise ValueError(
                f"{joint} cylinder stroke {x_p[i] * 1e3:.1f} mm: outside the cylinder's stroke "
                f"[0, {s_max * 1e3:g}] mm"
            )
    q = np.empty(3)
    for i in range(2):
        q[i] = triangle_angle(machine, i, x_p[i])
    lo, hi = machine.joint_min[2], machine.joint_max[2]

    def residual(theta3: float) -> float:
        return _bucket(machine, theta3)[0] - machine.cylinder_length_min[2] - x_p[2]

    f_lo, f_hi = residual(lo), residual(hi)
    if f_lo * f_hi > 0.0:
        raise ValueError(
            f"bucket cylinder stroke {x_p[2] * 1e3:.1f} mm: not reached within the declared range "
            f"[{math.degrees(lo):g}, {math.degrees(hi):g}] deg"
        )
    from scipy.optimize import brentq  # late: ~0.3 s to import, rarely needed

    q[2] = brentq(residual, lo, hi, xtol=1e-14, rtol=1e-14)
    for i in range(2):
        lo, hi = machine.joint_min[i], machine.joint_max[i]
        if not lo - 1e-9 <= q[i] <= hi + 1e-9:
            raise ValueError(
                f"{JOINTS[i]} cylinder stroke {x_p[i] * 1e3:.1f} mm: gives "
                f"{math.degrees(q[i]):.2f} deg, outside the declared range "
                f"[{math.degrees(lo):g}, {math.degrees(hi):g}] deg"
            )
    return q


def cylinder_lengths(machine: Machine, q: np.ndarray) -> np.ndarray:
    """Vectorised :func:`cylinder_length`: ``q`` (N, 3) joint angles [rad] -> (N, 3) lengths [m].

    The same formulas over arrays (for validation over dense grids of poses); NaN where the bucket
    four-bar cannot close. ``tests/test_linkage.py`` holds it equal to the scalar functions.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    out = np.empty(q.shape)
    for i in range(2):
        a, b = machine.triangle_pin_a[i], machine.triangle_pin_b[i]
        psi = machine.triangle_direction[i] * q[:, i] + machine.triangle_pin_angle[i]
        out[:, i] = np.sqrt(a * a + b * b - 2.0 * a * b * np.cos(psi))
    l2 = machine.link_length[1]
    ang = q[:, 2] + machine.fourbar_crank_angle
    ku = l2 + machine.fourbar_crank_length * np.cos(ang)
    kv = machine.fourbar_crank_length * np.sin(ang)
    mu = l2 + machine.fourbar_rocker_pivot[0]
    mv = machine.fourbar_rocker_pivot[1]
    du, dv = ku - mu, kv - mv
    d = np.hypot(du, dv)
    r_mn, r_kn = machine.fourbar_rocker_length, machine.fourbar_link_length
    along = (r_mn**2 - r_kn**2 + d**2) / (2.0 * d)
    with np.errstate(invalid="ignore"):
        h = np.sqrt(r_mn**2 - along**2)  # NaN where the circles do not meet
    eu, ev = du / d, dv / d
    side = np.where(eu >= 0.0, 1.0, -1.0)  # N on the side of larger v
    nu = mu + along * eu - side * h * ev
    nv = mv + along * ev + side * h * eu
    out[:, 2] = np.hypot(nu - machine.fourbar_base[0], nv - machine.fourbar_base[1])
    return out
