"""Contact between the bucket tip and its environment: the paper's spring-damper (Eq. 24) and a
fixed ground.

``F_e = K_e (X - X_e) + B_e (Xd - Xd_e)`` per axis (x, y) of the vertical plane, with F_e the force
the *tip exerts on the environment* (docs/basis.md §6.1): pressing into the ground (X below X_e)
gives F_e < 0, and in the dynamics the joint torque ``J_xy^T F_e`` enters with a minus sign.
Stiffness and damping of each axis are ``a + b sin(omega t)`` (:class:`Sinusoid`), which covers the
paper's constant x axis and its time-varying y axis. The paper's law is bilateral (the surface can
pull the tip back); the unilateral option clips each axis to ``min(F_e_i, 0)`` (docs/basis.md §6.1).

:class:`FixedGround` is not in the paper: a terrain profile (a polyline in the world frame, ground
below it) that does not move with the reference; the tip penetrating it meets a unilateral normal
spring-damper and regularised Coulomb friction (:func:`ground_force`, docs/parts/
hydraulics_environment.md).

A contact model is anything with ``force(t, x, xdot, x_env, xdot_env) -> (2,)``
(:class:`ContactModel`); soil models can implement the same protocol. For the compiled plant core
a contact model is one flat float64 block laid out by :data:`CONTACT` (the spring-damper's numbers
first, then the kind and the fixed ground's numbers). The spring-damper exposes its numbers as plain
arrays (:meth:`SpringDamper.coefficients`) and the law itself as :func:`spring_damper_force`, a
scalar-loop function that numba can compile unchanged; the fixed ground's law
:func:`ground_force` is compiled (numba, no allocation) and called both by the compiled core and by
:meth:`FixedGround.force`, so each law has one implementation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np

from excavsim.model.kernel import inline_kernel, kernel
from excavsim.model.layout import Field, Layout


@dataclass(frozen=True)
class Sinusoid:
    """A coefficient ``offset + amplitude sin(angular_frequency t)``.

    Attributes
    ----------
    offset : float
        a, the mean value (unit of the coefficient: N/m for stiffness, N s/m for damping).
    amplitude : float
        b, same unit as ``offset``.
    angular_frequency : float
        omega [rad/s]; the paper's y axis uses pi/6 rad/s.
    """

    offset: float
    amplitude: float = 0.0
    angular_frequency: float = 0.0

    def __post_init__(self) -> None:
        for name in ("offset", "amplitude", "angular_frequency"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"Sinusoid.{name}: must be finite, got {getattr(self, name)!r}")

    @classmethod
    def constant(cls, value: float) -> Sinusoid:
        """A coefficient that does not change with time."""
        return cls(float(value), 0.0, 0.0)

    def __call__(self, t: float) -> float:
        """The value at time ``t`` [s]."""
        return self.offset + self.amplitude * math.sin(self.angular_frequency * t)

    @property
    def minimum(self) -> float:
        """The smallest value over all time, ``offset - |amplitude|``."""
        return self.offset - abs(self.amplitude)

    def as_array(self) -> np.ndarray:
        """``(offset, amplitude, angular_frequency)``, shape (3,)."""
        return np.array([self.offset, self.amplitude, self.angular_frequency])


class ContactModelError(ValueError):
    """A contact model in Python that failed: the message names it and the time."""


@runtime_checkable
class ContactModel(Protocol):
    """What the plant needs from a contact model."""

    def force(self, t: float, x, xdot, x_env, xdot_env) -> np.ndarray:
        """Force the tip exerts on the environment [N], shape (2,) (x, y).

        Parameters
        ----------
        t : float
            Time [s].
        x, xdot : array_like, shape (2,)
            Tip position [m] and velocity [m/s] in the plane (x forward, y up).
        x_env, xdot_env : array_like, shape (2,)
            Environment (surface) position [m] and velocity [m/s].
        """
        ...


class SpringDamperCoefficients(NamedTuple):
    """The numbers of a :class:`SpringDamper` as plain arrays, for a compiled kernel.

    ``stiffness`` and ``damping`` have rows ``(offset, amplitude, angular_frequency)`` of
    :class:`Sinusoid` and columns (x, y): ``stiffness[0]`` is the offsets of both axes, and so on.
    Unpacked, the tuple is ``((offsets, amplitudes, omegas), (offsets, amplitudes, omegas),
    unilateral)``.
    """

    stiffness: np.ndarray  # (3, 2): offset [N/m], amplitude [N/m], omega [rad/s]; columns x, y
    damping: np.ndarray  # (3, 2): offset [N s/m], amplitude [N s/m], omega [rad/s]; columns x, y
    unilateral: bool


def spring_damper_force(t, x, xdot, x_env, xdot_env, stiffness, damping, unilateral):
    """Paper Eq. (24) per axis, on plain arrays; the law :class:`SpringDamper` evaluates.

    It evaluates the compiled core's own law (:func:`contact_coefficients` and
    :func:`contact_law` on the block of :func:`spring_damper_block`): one implementation.

    Parameters
    ----------
    t : float
        Time [s].
    x, xdot, x_env, xdot_env : numpy.ndarray, shape (2,)
        Tip and environment positions [m] and velocities [m/s].
    stiffness, damping : numpy.ndarray, shape (3, 2)
        Rows offset, amplitude, angular frequency; columns x, y (:class:`SpringDamperCoefficients`).
    unilateral : bool
        Clip each axis to ``min(F_i, 0)``: the surface pushes, never pulls.

    Returns
    -------
    numpy.ndarray, shape (2,)
        F_e [N], the force the tip exerts on the environment.
    """
    E = spring_damper_block(stiffness, damping, unilateral)
    kx, ky, bx, by = contact_coefficients(E, float(t))
    out = np.empty(2)
    out[0], out[1] = contact_law(
        E, kx, ky, bx, by, float(x[0]), float(x[1]), float(xdot[0]), float(xdot[1]),
        np.ascontiguousarray(x_env, dtype=float), np.ascontiguousarray(xdot_env, dtype=float),
    )  # fmt: skip
    return out


def spring_damper_block(stiffness, damping, unilateral) -> np.ndarray:
    """The contact block (:data:`CONTACT`) of a spring-damper: rows (offset, amplitude, omega) of
    ``stiffness`` and ``damping`` (3, 2), columns x, y."""
    k0, k1, kw = stiffness
    b0, b1, bw = damping
    return CONTACT.pack(
        {
            "active": 1.0,
            "unilateral": 1.0 if unilateral else 0.0,
            "stiffness_offset": k0,
            "stiffness_amplitude": k1,
            "stiffness_frequency": kw,
            "damping_offset": b0,
            "damping_amplitude": b1,
            "damping_frequency": bw,
            "kind": KIND_SPRING_DAMPER,
        }
    )


def _plane_vector(value, name: str) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.shape != (2,):
        raise ValueError(f"{name}: expected shape (2,), got {a.shape}")
    return a


@dataclass(frozen=True)
class SpringDamper:
    """The paper's environment, Eq. (24): a spring and a damper per axis, each ``a + b sin(omega t)``.

    Attributes
    ----------
    stiffness : tuple of two Sinusoid
        K_e of the x and y axes [N/m].
    damping : tuple of two Sinusoid
        B_e of the x and y axes [N s/m].
    unilateral : bool
        False (default, the paper): bilateral. True: each axis ``min(F_e_i, 0)``.

    Raises
    ------
    ValueError
        When a coefficient can become negative (its ``offset - |amplitude|`` is below zero). The
        paper's k_ey = 1000 + 1000 sin(pi t / 6) touches zero at t = 9 s and is accepted.
    """

    stiffness: tuple[Sinusoid, Sinusoid]
    damping: tuple[Sinusoid, Sinusoid]
    unilateral: bool = False

    def __post_init__(self) -> None:
        for name in ("stiffness", "damping"):
            value = getattr(self, name)
            if len(value) != 2 or not all(isinstance(s, Sinusoid) for s in value):
                raise ValueError(
                    f"SpringDamper.{name}: expected two Sinusoid (x, y), got {value!r}"
                )
            object.__setattr__(self, name, tuple(value))
            for axis, s in zip("xy", value, strict=True):
                if s.minimum < 0.0:
                    raise ValueError(
                        f"SpringDamper.{name} {axis}: {s.offset:g} + {s.amplitude:g} sin(...) reaches "
                        f"{s.minimum:g}, a negative coefficient"
                    )

    @classmethod
    def constant(cls, stiffness, damping, unilateral: bool = False) -> SpringDamper:
        """A spring-damper with constant coefficients, ``stiffness`` and ``damping`` of shape (2,)."""
        k = _plane_vector(stiffness, "stiffness")
        b = _plane_vector(damping, "damping")
        return cls(
            (Sinusoid.constant(k[0]), Sinusoid.constant(k[1])),
            (Sinusoid.constant(b[0]), Sinusoid.constant(b[1])),
            unilateral,
        )

    def stiffness_at(self, t: float) -> np.ndarray:
        """K_e of (x, y) at time ``t`` [N/m], shape (2,)."""
        return np.array([s(t) for s in self.stiffness])

    def damping_at(self, t: float) -> np.ndarray:
        """B_e of (x, y) at time ``t`` [N s/m], shape (2,)."""
        return np.array([s(t) for s in self.damping])

    def coefficients(self) -> SpringDamperCoefficients:
        """The arrays a compiled kernel needs to evaluate :func:`spring_damper_force`."""
        return SpringDamperCoefficients(
            np.ascontiguousarray(np.array([s.as_array() for s in self.stiffness]).T),
            np.ascontiguousarray(np.array([s.as_array() for s in self.damping]).T),
            bool(self.unilateral),
        )

    def force(self, t: float, x, xdot, x_env, xdot_env) -> np.ndarray:
        """Force the tip exerts on the environment [N], shape (2,); see :class:`ContactModel`."""
        c = self.coefficients()
        return spring_damper_force(
            float(t),
            _plane_vector(x, "x"),
            _plane_vector(xdot, "xdot"),
            _plane_vector(x_env, "x_env"),
            _plane_vector(xdot_env, "xdot_env"),
            c.stiffness,
            c.damping,
            c.unilateral,
        )


@dataclass(frozen=True)
class FreeSpace:
    """No contact: the tip moves in air (the stroke step tests of docs/basis.md §8.2)."""

    def force(self, t: float, x, xdot, x_env, xdot_env) -> np.ndarray:
        """Zero force, shape (2,)."""
        return np.zeros(2)


# --------------------------------------------------------------------------- the compiled block
#: Contact kinds of the compiled block's ``kind`` field.
KIND_SPRING_DAMPER = 0  # Eq. (24), located at X_e (the reference path plus an offset)
KIND_FIXED_GROUND = 1  # a terrain polyline in the world frame (FixedGround)
#: Most vertices a fixed-ground profile may have (the block reserves room for this many).
MAX_GROUND_VERTICES = 64

#: The flat contact block of the compiled core. The spring-damper's numbers keep the offsets they
#: had before the block was declared (0-13); the kind and the fixed ground's numbers follow. The
#: ground's segments are stored with their unit tangents and lengths, so the law takes no square
#: root per segment.
CONTACT = Layout(
    "contact parameters",
    (
        Field("active", 1, "-", "1.0 when a contact model acts, 0.0 in free space"),
        Field("unilateral", 1, "-", "spring-damper: 1.0 clips each axis to min(F_e_i, 0)"),
        Field("stiffness_offset", 2, "N/m", "spring-damper K_e = a + b sin(w t): a, per axis"),
        Field("stiffness_amplitude", 2, "N/m", "spring-damper K_e: b"),
        Field("stiffness_frequency", 2, "rad/s", "spring-damper K_e: w"),
        Field("damping_offset", 2, "N*s/m", "spring-damper B_e = a + b sin(w t): a, per axis"),
        Field("damping_amplitude", 2, "N*s/m", "spring-damper B_e: b"),
        Field("damping_frequency", 2, "rad/s", "spring-damper B_e: w"),
        Field("kind", 1, "-", "0 spring-damper (Eq. 24), 1 fixed ground"),
        Field("normal_stiffness", 1, "N/m", "fixed ground k_n"),
        Field("normal_damping", 1, "N*s/m", "fixed ground b_n"),
        Field("friction_coefficient", 1, "-", "fixed ground Coulomb mu"),
        Field("inverse_slip_velocity", 1, "s/m", "fixed ground 1/v_s of tanh(v_t/v_s)"),
        Field("vertex_count", 1, "-", "fixed ground: number of profile vertices n"),
        Field("vertex_x", MAX_GROUND_VERTICES, "m", "fixed ground profile x_i (increasing)"),
        Field("vertex_y", MAX_GROUND_VERTICES, "m", "fixed ground profile y_i"),
        Field("tangent_x", MAX_GROUND_VERTICES - 1, "-", "unit tangent of segment i, x"),
        Field("tangent_y", MAX_GROUND_VERTICES - 1, "-", "unit tangent of segment i, y"),
        Field("segment_length", MAX_GROUND_VERTICES - 1, "m", "length of segment i"),
    ),
)
# the offsets numba reads (module-level integers are compile-time constants)
_KIND = CONTACT.offset("kind")
_K_N = CONTACT.offset("normal_stiffness")
_B_N = CONTACT.offset("normal_damping")
_MU = CONTACT.offset("friction_coefficient")
_INV_VS = CONTACT.offset("inverse_slip_velocity")
_COUNT = CONTACT.offset("vertex_count")
_VX = CONTACT.offset("vertex_x")
_VY = CONTACT.offset("vertex_y")
_TX = CONTACT.offset("tangent_x")
_TY = CONTACT.offset("tangent_y")
_LEN = CONTACT.offset("segment_length")
assert CONTACT.offset("stiffness_offset") == 2 and _KIND == 14  # the spring-damper stays put


_ACTIVE = CONTACT.offset("active")
_UNILATERAL = CONTACT.offset("unilateral")
_K0 = CONTACT.offset("stiffness_offset")
_K1 = CONTACT.offset("stiffness_amplitude")
_KW = CONTACT.offset("stiffness_frequency")
_B0 = CONTACT.offset("damping_offset")
_B1 = CONTACT.offset("damping_amplitude")
_BW = CONTACT.offset("damping_frequency")


@kernel
def contact_coefficients(E, t):
    """Eq. (24)'s coefficients at time t: (k_x, k_y, b_x, b_y), each a + b sin(w t).

    A damping that varies at its axis's stiffness frequency shares that sine (the paper's case),
    so an RK4 step evaluates one sine per axis and distinct time. Zeros when no contact and for a
    contact of another kind (the fixed ground has no time-varying coefficients).
    """
    if E[_ACTIVE] == 0.0 or E[_KIND] != KIND_SPRING_DAMPER:
        return 0.0, 0.0, 0.0, 0.0
    kx, bx = _axis_coefficients(E, 0, t)
    ky, by = _axis_coefficients(E, 1, t)
    return kx, ky, bx, by


@inline_kernel
def _axis_coefficients(E, j, t):
    # (k, b) of axis j at time t; see contact_coefficients
    k_amplitude = E[_K1 + j]
    b_amplitude = E[_B1 + j]
    sine = 0.0
    if k_amplitude == 0.0:
        k = E[_K0 + j]
    else:
        sine = math.sin(E[_KW + j] * t)
        k = E[_K0 + j] + k_amplitude * sine
    if b_amplitude == 0.0:
        b = E[_B0 + j]
    elif k_amplitude != 0.0 and E[_BW + j] == E[_KW + j]:
        b = E[_B0 + j] + b_amplitude * sine
    else:
        b = E[_B0 + j] + b_amplitude * math.sin(E[_BW + j] * t)
    return k, b


@inline_kernel
def _spring_damper(E, kx, ky, bx, by, tip_x, tip_y, vx, vy, xe, xed):
    """Eq. (24): force (fx, fy) of the tip at (tip_x, tip_y) moving at (vx, vy) on the environment,
    with the coefficients (k, b) at this time (:func:`contact_coefficients`)."""
    fx = kx * (tip_x - xe[0]) + bx * (vx - xed[0])
    fy = ky * (tip_y - xe[1]) + by * (vy - xed[1])
    if E[_UNILATERAL] != 0.0:
        fx = min(fx, 0.0)
        fy = min(fy, 0.0)
    return fx, fy


@inline_kernel
def contact_law(E, kx, ky, bx, by, tip_x, tip_y, vx, vy, xe, xed):
    """The contact law of ``E``'s kind: force (fx, fy) [N] of the tip at (tip_x, tip_y) moving at
    (vx, vy) on the environment. Spring-damper (Eq. 24, :func:`_spring_damper`, coefficients from
    :func:`contact_coefficients`, environment at ``xe`` moving at ``xed``) or fixed ground
    (:func:`excavsim.model.environment.ground_force`, which ignores the coefficients and ``xe``).
    Call only for an active contact."""
    if E[_KIND] == KIND_FIXED_GROUND:
        return ground_force(E, tip_x, tip_y, vx, vy)
    return _spring_damper(E, kx, ky, bx, by, tip_x, tip_y, vx, vy, xe, xed)


@kernel
def ground_force(E, px, py, vx, vy):
    """Fixed-ground contact: force (fx, fy) [N] the tip at (px, py) [m] moving at (vx, vy) [m/s]
    exerts on the ground whose numbers are in the contact block ``E`` (:data:`CONTACT`).

    The profile is the polyline through the vertices, its first and last segments extended to
    infinity; the ground lies below it. A tip above the profile (``py`` at or above its height at
    ``px``) feels nothing. Below it, with c the nearest point of the profile:

    * penetration d = |c - p| and the outward normal n = (c - p) / d (the segment's own unit
      normal when c lies inside a segment, so that n stays exact at small d); d_dot = -n . v;
    * normal force F_n = max(0, k_n d + b_n d_dot): the ground pushes, never pulls;
    * tangent t = (n_y, -n_x) (forward along the surface), slip v_t = t . v, friction on the tip
      -mu F_n tanh(v_t / v_s) t (Coulomb, regularised below the slip velocity v_s);
    * the ground pushes the tip with F_n n - mu F_n tanh(v_t / v_s) t, so the tip exerts
      F_e = -F_n n + mu F_n tanh(v_t / v_s) t on it (the sign convention of Eq. 24: pressing
      down gives F_e,y < 0).

    Scalar code, no allocation; one implementation for the compiled core and
    :meth:`FixedGround.force`.
    """
    n = int(E[_COUNT])
    # height of the profile at px: the segment whose x-span holds px (end segments extended)
    j = 0
    while j < n - 2 and px > E[_VX + j + 1]:
        j += 1
    surface = E[_VY + j] + (px - E[_VX + j]) * (E[_TY + j] / E[_TX + j])
    if not py < surface:
        return 0.0, 0.0
    # the nearest point of the profile (first and last segments unbounded outwards)
    best = math.inf
    nearest = 0  # the segment holding it
    vertex = False  # True when it is an end of that segment (clamped)
    cx = px
    cy = py
    for i in range(n - 1):
        ax = E[_VX + i]
        ay = E[_VY + i]
        tx = E[_TX + i]
        ty = E[_TY + i]
        s = (px - ax) * tx + (py - ay) * ty
        clamped = False
        if i > 0 and s < 0.0:
            s = 0.0
            clamped = True
        if i < n - 2 and s > E[_LEN + i]:
            s = E[_LEN + i]
            clamped = True
        qx = ax + s * tx
        qy = ay + s * ty
        d2 = (px - qx) * (px - qx) + (py - qy) * (py - qy)
        if d2 < best:
            best = d2
            nearest = i
            vertex = clamped
            cx = qx
            cy = qy
    if vertex:
        # a concave corner: the normal points from the tip to the vertex
        d = math.sqrt(best)
        if d == 0.0:
            return 0.0, 0.0
        nx = (cx - px) / d
        ny = (cy - py) / d
    else:
        # inside a segment: its own normal (exact, however small the depth)
        nx = -E[_TY + nearest]
        ny = E[_TX + nearest]
        d = (E[_VX + nearest] - px) * nx + (E[_VY + nearest] - py) * ny
    normal = E[_K_N] * d - E[_B_N] * (nx * vx + ny * vy)
    if not normal > 0.0:
        return 0.0, 0.0
    slip = ny * vx - nx * vy
    friction = E[_MU] * normal * math.tanh(slip * E[_INV_VS])
    return -normal * nx + friction * ny, -normal * ny - friction * nx


@dataclass(frozen=True, eq=False)
class FixedGround:
    """A fixed ground: a terrain profile in the world frame that the tip can press into.

    Not in the paper (which has only Eq. 24): the ground does not move with the reference, its
    surface is a polyline and the contact is unilateral with Coulomb friction (:func:`ground_force`
    states the law; docs/parts/hydraulics_environment.md its assumptions).

    Attributes
    ----------
    profile : numpy.ndarray, shape (n, 2)
        Vertices (x_i, y_i) [m] in the world frame (x forward, y up), x strictly increasing,
        2 <= n <= :data:`MAX_GROUND_VERTICES`; the ground is below the line, which continues
        beyond the end vertices along the first and last segments.
    normal_stiffness : float
        k_n [N/m], > 0.
    normal_damping : float
        b_n [N s/m], >= 0.
    friction_coefficient : float
        mu [-], >= 0.
    slip_velocity : float
        v_s [m/s], > 0: the friction is mu F_n tanh(v_t / v_s), 76 % of mu F_n at v_t = v_s.

    Raises
    ------
    ValueError
        For a profile of the wrong shape, too few or too many vertices, x not strictly
        increasing, a non-finite number, or a coefficient of the wrong sign.
    """

    profile: np.ndarray
    normal_stiffness: float
    normal_damping: float
    friction_coefficient: float
    slip_velocity: float
    _block: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        profile = np.array(self.profile, dtype=float)
        if profile.ndim != 2 or profile.shape[1] != 2:
            raise ValueError(f"FixedGround.profile: expected shape (n, 2), got {profile.shape}")
        n = profile.shape[0]
        if not 2 <= n <= MAX_GROUND_VERTICES:
            raise ValueError(
                f"FixedGround.profile: needs 2 to {MAX_GROUND_VERTICES} vertices, got {n}"
            )
        if not np.all(np.isfinite(profile)):
            raise ValueError("FixedGround.profile: every vertex must be finite")
        if not np.all(np.diff(profile[:, 0]) > 0.0):
            raise ValueError("FixedGround.profile: the vertices' x must be strictly increasing")
        profile.setflags(write=False)
        object.__setattr__(self, "profile", profile)
        for name, positive in (
            ("normal_stiffness", True),
            ("normal_damping", False),
            ("friction_coefficient", False),
            ("slip_velocity", True),
        ):
            value = float(getattr(self, name))
            if not math.isfinite(value) or (value <= 0.0 if positive else value < 0.0):
                rule = "positive (> 0)" if positive else "finite and >= 0"
                raise ValueError(f"FixedGround.{name}: must be {rule}, got {value!r}")
            object.__setattr__(self, name, value)
        object.__setattr__(self, "_block", self._pack())

    def _pack(self) -> np.ndarray:
        p = self.profile
        n = p.shape[0]
        delta = np.diff(p, axis=0)
        length = np.hypot(delta[:, 0], delta[:, 1])
        room = MAX_GROUND_VERTICES
        vertex_x, vertex_y = np.zeros(room), np.zeros(room)
        vertex_x[:n], vertex_y[:n] = p[:, 0], p[:, 1]
        tangent_x, tangent_y, seg = np.zeros(room - 1), np.zeros(room - 1), np.zeros(room - 1)
        tangent_x[: n - 1] = delta[:, 0] / length
        tangent_y[: n - 1] = delta[:, 1] / length
        seg[: n - 1] = length
        block = CONTACT.pack(
            {
                "active": 1.0,
                "kind": KIND_FIXED_GROUND,
                "normal_stiffness": self.normal_stiffness,
                "normal_damping": self.normal_damping,
                "friction_coefficient": self.friction_coefficient,
                "inverse_slip_velocity": 1.0 / self.slip_velocity,
                "vertex_count": n,
                "vertex_x": vertex_x,
                "vertex_y": vertex_y,
                "tangent_x": tangent_x,
                "tangent_y": tangent_y,
                "segment_length": seg,
            }
        )
        block.setflags(write=False)
        return block

    def block(self) -> np.ndarray:
        """The flat contact block (:data:`CONTACT`) of the compiled core for this ground (a copy)."""
        return self._block.copy()

    def height(self, x) -> np.ndarray:
        """The profile's height y [m] at ``x`` [m] (end segments extended), shape of ``x``."""
        p = self.profile
        x = np.asarray(x, dtype=float)
        j = np.clip(np.searchsorted(p[:, 0], x, side="left") - 1, 0, p.shape[0] - 2)
        slope = (p[j + 1, 1] - p[j, 1]) / (p[j + 1, 0] - p[j, 0])
        return p[j, 1] + (x - p[j, 0]) * slope

    def force(self, t: float, x, xdot, x_env=None, xdot_env=None) -> np.ndarray:
        """Force the tip exerts on the ground [N], shape (2,); see :class:`ContactModel`.

        ``t``, ``x_env`` and ``xdot_env`` are not used: the ground is fixed in the world.
        """
        p = _plane_vector(x, "x")
        v = _plane_vector(xdot, "xdot")
        fx, fy = ground_force(self._block, float(p[0]), float(p[1]), float(v[0]), float(v[1]))
        return np.array([fx, fy])
