"""Contact between the bucket tip and its environment: the paper's spring-damper, paper Eq. (24).

``F_e = K_e (X - X_e) + B_e (Xd - Xd_e)`` per axis (x, y) of the vertical plane, with F_e the force
the *tip exerts on the environment* (spec section 6): pressing into the ground (X below X_e) gives
F_e < 0, and in the dynamics the joint torque ``J_xy^T F_e`` enters with a minus sign. Stiffness and
damping of each axis are ``a + b sin(omega t)`` (:class:`Sinusoid`), which covers the paper's
constant x axis and its time-varying y axis. The paper's law is bilateral (the surface can pull the
tip back); the unilateral option clips each axis to ``min(F_e_i, 0)`` (spec section 6).

A contact model is anything with ``force(t, x, xdot, x_env, xdot_env) -> (2,)``
(:class:`ContactModel`); soil models can implement the same protocol. For a compiled plant core the
spring-damper exposes its numbers as plain arrays (:meth:`SpringDamper.coefficients`) and the law
itself as :func:`spring_damper_force`, a scalar-loop function that numba can compile unchanged, so
the compiled and the readable paths evaluate one implementation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np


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

    Written as a scalar loop with :mod:`math` so that ``numba.njit`` compiles it as is.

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
    out = np.empty(2)
    for i in range(2):
        k = stiffness[0, i] + stiffness[1, i] * math.sin(stiffness[2, i] * t)
        b = damping[0, i] + damping[1, i] * math.sin(damping[2, i] * t)
        f = k * (x[i] - x_env[i]) + b * (xdot[i] - xdot_env[i])  # Eq. (24)
        if unilateral and f > 0.0:
            f = 0.0
        out[i] = f
    return out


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
    """No contact: the tip moves in air (the stroke step tests of spec section 8)."""

    def force(self, t: float, x, xdot, x_env, xdot_env) -> np.ndarray:
        """Zero force, shape (2,)."""
        return np.zeros(2)
