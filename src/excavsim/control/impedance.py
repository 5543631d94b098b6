"""Force-tracking impedance with the adaptive law (Eqs. 19-21), run as an admittance.

Per Cartesian axis (x, y) the controller integrates a commanded tip state (X_c, Xdot_c) from the
force error (docs/basis.md §4.2). With the environment estimate Xhat_e (Xhat_e = X_r,
docs/basis.md §4.1) and the measured contact force F_e (the force the tip exerts on the
environment), each tick k:

    epsdot_c = Xdothat_e - Xdot_c                                          (eps = X_e - X, Eq. 20)
    V_k      = Xddhat_e + M^-1 [B (epsdot_c + w_k) + F_d - F_e,k]          Eq. (21) force branch [C]
    w_{k+1}  = w_k + eta (F_d - F_e,k) / B                                 adaptive law, Eq. (20)
    Xdot_c  <- Xdot_c + V_k delta,   X_c <- X_c + Xdot_c delta             (semi-implicit Euler)

Indexing of the adaptive law: the paper writes w(t) = w(t - delta) + eta (f_d(t - delta) -
f_e(t - delta)) / b. Here the ``w`` used in V at tick k is
w_k = w_{k-1} + eta (F_d - F_e)_{k-1} / B, i.e. it contains the force errors up to tick k-1 exactly
as in the paper; the state returned by :func:`step` at tick k holds w_{k+1} (already including
F_e,k), which is the value the next tick uses.

[C] The paper's Eq. (21) force branch omits the environment acceleration (it assumes Xdd_e = 0);
here X_e moves along the path, so Xddhat_e is added (docs/basis.md §0). Eq. (20) has no stiffness
term (K = 0 in the force-controlled direction, Jung & Hsia), so eps_c itself does not enter V.

Steady state with ideal tracking (X = X_c) against F_e = K_e (X - X_e) + B_e (Xdot - Xdot_e): the
only fixed point of the adaptive law is F_e = F_d; per axis the loop's characteristic polynomial
(continuous-time view, eta/delta as the adaptation rate) is

    M s^3 + (B + B_e) s^2 + (K_e + (eta/delta) B_e) s + (eta/delta) K_e       (docs/basis.md §4.9)

given by :func:`ideal_tracking_polynomial`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from excavsim.model.kernel import kernel


def _frozen_array(value, n: int) -> np.ndarray:
    a = np.broadcast_to(np.array(value, dtype=float), (n,)).copy()
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class ImpedanceParams:
    """Target impedance and adaptation of the force-controlled axes (Eqs. 20-21).

    Parameters
    ----------
    mass : (n,) M [kg] per axis
    damping : (n,) B [N s/m] per axis (the paper's b in the adaptive law)
    adaptation_gain : (n,) eta [-] per axis (applied once per tick)
    period : control period delta [s]

    Scalars are broadcast to ``n_axes`` entries (2 by default: x, y).
    """

    mass: np.ndarray
    damping: np.ndarray
    adaptation_gain: np.ndarray
    period: float
    n_axes: int = 2

    def __post_init__(self) -> None:
        for name in ("mass", "damping", "adaptation_gain"):
            object.__setattr__(self, name, _frozen_array(getattr(self, name), self.n_axes))
        if not (np.all(self.mass > 0.0) and np.all(self.damping > 0.0)):
            raise ValueError("ImpedanceParams: mass and damping must be > 0")
        if not np.all(self.adaptation_gain >= 0.0):
            raise ValueError("ImpedanceParams.adaptation_gain: must be >= 0")
        if not (math.isfinite(self.period) and self.period > 0.0):
            raise ValueError(f"ImpedanceParams.period: must be > 0 s, got {self.period}")


class ImpedanceState(NamedTuple):
    """Admittance state per axis.

    Attributes
    ----------
    position : (n,) commanded tip position X_c [m]
    velocity : (n,) commanded tip velocity Xdot_c [m/s]
    adaptive_offset : (n,) w [m/s], the value the next tick uses (see the module docstring)
    """

    position: np.ndarray
    velocity: np.ndarray
    adaptive_offset: np.ndarray


def init(position, velocity=0.0, adaptive_offset=0.0, n_axes: int = 2) -> ImpedanceState:
    """Admittance state at the start (docs/basis.md §4.2: X_c = P0, Xdot_c = 0, w = 0).

    Parameters
    ----------
    position : (n,) X_c [m]
    velocity : (n,) or scalar Xdot_c [m/s]
    adaptive_offset : (n,) or scalar w [m/s]
    """

    def vec(x):
        return np.broadcast_to(np.array(x, dtype=float), (n_axes,)).copy()

    return ImpedanceState(vec(position), vec(velocity), vec(adaptive_offset))


def step(
    params: ImpedanceParams,
    state: ImpedanceState,
    environment_velocity: np.ndarray,
    environment_acceleration: np.ndarray,
    desired_force: np.ndarray,
    measured_force: np.ndarray,
) -> tuple[np.ndarray, ImpedanceState]:
    """One tick of the force-tracking admittance (Eqs. 20-21 [C]), all axes at once.

    Parameters
    ----------
    params : target impedance, adaptation gain and period
    state : admittance state after the previous tick (:func:`init` before the first)
    environment_velocity : (n,) Xdothat_e [m/s], estimate of the environment's velocity
    environment_acceleration : (n,) Xddhat_e [m/s^2]
    desired_force : (n,) F_d [N]
    measured_force : (n,) F_e,k [N], force of the tip on the environment at this tick

    Returns
    -------
    acceleration : (n,) V_k [m/s^2], the commanded tip acceleration (input of Eq. 23)
    state : (X_c, Xdot_c, w) for the next tick
    """
    n = state.position.shape[0]
    fd = np.broadcast_to(np.asarray(desired_force, dtype=float), (n,))
    f = np.broadcast_to(np.asarray(measured_force, dtype=float), (n,))
    ve = np.broadcast_to(np.asarray(environment_velocity, dtype=float), (n,))
    ae = np.broadcast_to(np.asarray(environment_acceleration, dtype=float), (n,))
    mass = np.broadcast_to(params.mass, (n,))
    damping = np.broadcast_to(params.damping, (n,))
    eta = np.broadcast_to(params.adaptation_gain, (n,))
    acceleration, position, velocity, adaptive_offset = (np.empty(n) for _ in range(4))
    for a in range(n):
        acceleration[a], position[a], velocity[a], adaptive_offset[a] = admittance_law(
            float(state.position[a]),
            float(state.velocity[a]),
            float(state.adaptive_offset[a]),
            float(ve[a]),
            float(ae[a]),
            float(fd[a]),
            float(f[a]),
            float(mass[a]),
            float(damping[a]),
            float(eta[a]),
            float(params.period),
        )
    return acceleration, ImpedanceState(position, velocity, adaptive_offset)


@kernel
def admittance_law(position, velocity, w, env_velocity, env_acceleration, fd, f, m, b, eta, delta):
    """Eqs. (20)-(21) [C] on one axis: ``(V, X_c, Xdot_c, w)`` after this tick.

    ``position``, ``velocity`` X_c, Xdot_c [m, m/s] and ``w`` [m/s] before the tick;
    ``env_velocity``, ``env_acceleration`` Xdothat_e, Xddhat_e; ``fd``, ``f`` F_d and F_e,k [N];
    ``m``, ``b`` the target M [kg], B [N s/m]; ``eta`` [-]; ``delta`` [s]. V is the commanded
    acceleration (the input of Eq. 23); X_c, Xdot_c integrate it (explicit Euler), and the
    reference model's use (paper architecture) takes V and w only.
    """
    force_error = fd - f
    rate_error = env_velocity - velocity  # epsdot_c
    # Eq. (21) force branch [C]: environment acceleration added
    acceleration = env_acceleration + (b * (rate_error + w) + force_error) / m
    w_next = w + eta * force_error / b  # Eq. (20): w_{k+1} = w_k + eta (F_d - F_e,k) / B
    velocity_next = velocity + acceleration * delta
    return acceleration, position + velocity_next * delta, velocity_next, w_next


def position_control_acceleration(
    reference_acceleration,
    velocity_error,
    position_error,
    stiffness_gain,
    damping_gain,
) -> np.ndarray:
    """Eq. (21) position branch: V = Xdd_d + K_D edot + K_P e.

    Parameters
    ----------
    reference_acceleration : (n,) Xdd_d [m/s^2] (or [rad/s^2] for the orientation)
    velocity_error : (n,) edot = Xdot_d - Xdot [m/s]
    position_error : (n,) e = X_d - X [m]
    stiffness_gain : K_P [1/s^2]
    damping_gain : K_D [1/s]

    Returns
    -------
    (n,) commanded acceleration V [m/s^2]
    """
    return position_branch.py_func(
        np.asarray(reference_acceleration, dtype=float),
        np.asarray(velocity_error, dtype=float),
        np.asarray(position_error, dtype=float),
        stiffness_gain,
        damping_gain,
    )


@kernel
def position_branch(reference_acceleration, velocity_error, position_error, kp, kd):
    """Eq. (21) position branch, V = Xdd_d + K_D edot + K_P e (element-wise through ``py_func``)."""
    return reference_acceleration + kd * velocity_error + kp * position_error


def ideal_tracking_polynomial(
    mass: float,
    damping: float,
    adaptation_gain: float,
    period: float,
    environment_stiffness: float,
    environment_damping: float,
) -> np.ndarray:
    """Characteristic polynomial of one axis of the adaptive admittance with ideal tracking.

    M s^3 + (B + B_e) s^2 + (K_e + (eta/delta) B_e) s + (eta/delta) K_e  (docs/basis.md §4.9), from
    M zddd + (B + B_e) zdd + K_e zd = (eta/delta)(F_d - K_e z - B_e zd), z = X - X_e.

    Returns
    -------
    (4,) coefficients, highest power first (for ``numpy.roots``)
    """
    rate = adaptation_gain / period
    return np.array(
        [
            mass,
            damping + environment_damping,
            environment_stiffness + rate * environment_damping,
            rate * environment_stiffness,
        ]
    )


def ground_scaled(mass, damping, reference_stiffness, stiffness) -> tuple[np.ndarray, np.ndarray]:
    """M, B given for a ground of stiffness ``reference_stiffness``, on a ground of ``stiffness``.

    Both scale by ``stiffness / reference_stiffness`` (per axis). Every coefficient of
    :func:`ideal_tracking_polynomial` then scales by the same factor when the ground's damping
    keeps its ratio to the stiffness (B_e / K_e), so the force loop keeps its roots: a target
    impedance designed on one ground holds its dynamics on a stiffer or softer one, where fixed M
    and B would make the loop faster and, past a point, unstable (docs/parts/controllers.md).
    """
    factor = np.asarray(stiffness, dtype=float) / np.asarray(reference_stiffness, dtype=float)
    return np.asarray(mass, dtype=float) * factor, np.asarray(damping, dtype=float) * factor


def matched_to_ground(
    mass: float,
    damping: float,
    adaptation_gain: float,
    period: float,
    reference_stiffness: float,
    reference_damping: float,
    stiffness: float,
    environment_damping: float,
) -> tuple[float, float, float] | None:
    """M, B, eta that give the adaptive loop on a ground (K_e, B_e) the roots it has with
    (``mass``, ``damping``, ``adaptation_gain``) on the reference ground; None where no positive
    M, B, eta does.

    The monic :func:`ideal_tracking_polynomial` s^3 + c2 s^2 + c1 s + c0 of the reference is
    kept: c0 = rate K_e / M and c1 = (K_e + rate B_e) / M give M = K_e / (c1 - c0 B_e / K_e) and
    rate = eta / delta = c0 M / K_e, and c2 = (B + B_e) / M gives B = c2 M - B_e. That needs
    B_e / K_e < c1 / c0 and c2 M > B_e: a ground much more damped, relative to its stiffness,
    than the reference (one softened with its damping kept) has no such M, B, eta. On a ground
    with the reference's B_e / K_e it is :func:`ground_scaled` with eta kept; on one stiffened
    with its damping kept it lowers eta, whose rate times B_e is most of the reference's c1
    (the paper's eta = 0.2, B_e = 100 N s/m: 5000 of c1 M = 6000 N/m): fixed, the loop loses
    its damping.
    """
    ref = ideal_tracking_polynomial(
        mass, damping, adaptation_gain, period, reference_stiffness, reference_damping
    )
    c2, c1, c0 = ref[1] / ref[0], ref[2] / ref[0], ref[3] / ref[0]
    if not (stiffness > 0.0 and environment_damping >= 0.0):
        return None
    room = c1 - c0 * environment_damping / stiffness
    if not room > 0.0:
        return None
    new_mass = stiffness / room
    new_damping = c2 * new_mass - environment_damping
    if not new_damping > 0.0:
        return None
    return float(new_mass), float(new_damping), float(c0 * new_mass / stiffness * period)
