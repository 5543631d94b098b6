"""Time-delay estimation of the unknown dynamics (Eqs. 4, 22) and the task-space map of Eq. (23).

Rigid-body model (Eq. 3): D(theta) thetadd + H(theta, thetadot) = tau - tau_e, with H the lumped
Coriolis, centrifugal, gravity and friction terms and tau_e = J_xy^T F_e. With a constant estimate
D~ of the inertia, each control tick k (period delta):

    thetadd_{k-1} = (theta_k - 2 theta_{k-1} + theta_{k-2}) / delta^2        (central difference)
    H^_k          = tau_{k-1} - tau_e,k-1 - D~ thetadd_{k-1}                   Eq. (4) [C]
    tau_k         = D~ U_k + H^_k + tau_e,k                                   Eq. (22) [C]

equivalently tau_k = tau_{k-1} + D~ (U_k - thetadd_{k-1}) + tau_e,k - tau_e,k-1.

Corrections [C] (docs/basis.md §0): Eq. (4) uses thetadd(t - delta), not thetadot(t - delta);
Eq. (22) adds tau_e(t) (the current external torque), where the paper writes tau_e(t - delta) and a
stray "tau(t) = tau(t - delta)".

H^ estimates H + (D - D~) thetadd to O(delta); it equals H only when D~ = D. With D~ != D the
closed loop is thetadd_k = D^-1 D~ U_k + (I - D^-1 D~) thetadd_{k-1} + O(delta), stable when
rho(I - D^-1 D~) < 1 along the task (:func:`tde_spectral_radius`, :func:`check_tde_stability`).

Eq. (23): U = J^-1 (V - Jdot thetadot) (:func:`joint_acceleration_command`).

First tick: :func:`init` assumes the machine starts at rest, theta_{-1} = theta_{-2} = theta_0, so
the first acceleration estimate is zero.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from excavsim.model.kernel import kernel

if TYPE_CHECKING:
    from excavsim.model.machine import Machine


@dataclass(frozen=True, eq=False)
class TimeDelayParams:
    """Parameters of the time-delay estimator.

    Parameters
    ----------
    inertia_estimate : (n, n) constant D~ [kg m^2]; docs/basis.md §4.6 uses 0.3 diag(D(theta0))
    period : control period delta [s]
    """

    inertia_estimate: np.ndarray
    period: float

    def __post_init__(self) -> None:
        d = np.array(self.inertia_estimate, dtype=float)
        if d.ndim == 1:
            d = np.diag(d)
        if d.ndim != 2 or d.shape[0] != d.shape[1]:
            raise ValueError(f"TimeDelayParams.inertia_estimate: must be (n, n), got {d.shape}")
        d.setflags(write=False)
        object.__setattr__(self, "inertia_estimate", d)
        if not (math.isfinite(self.period) and self.period > 0.0):
            raise ValueError(f"TimeDelayParams.period: must be > 0 s, got {self.period}")


class TimeDelayState(NamedTuple):
    """Memory of the estimator.

    Attributes
    ----------
    joint_angle_prev : (n,) theta_{k-1} [rad]
    joint_angle_prev2 : (n,) theta_{k-2} [rad]
    torque_prev : (n,) tau_{k-1} [N m], the joint torque applied over the previous tick
    external_torque_prev : (n,) tau_e,k-1 [N m]
    disturbance_estimate : (n,) H^ of the last tick [N m] (zero before the first)
    """

    joint_angle_prev: np.ndarray
    joint_angle_prev2: np.ndarray
    torque_prev: np.ndarray
    external_torque_prev: np.ndarray
    disturbance_estimate: np.ndarray


def init(joint_angle, torque, external_torque) -> TimeDelayState:
    """Estimator memory for a machine at rest at ``joint_angle``.

    Parameters
    ----------
    joint_angle : (n,) theta_0 [rad]; theta_{-1} = theta_{-2} = theta_0 (at rest)
    torque : (n,) joint torque tau_{-1} applied before the start [N m] (e.g. the holding torque)
    external_torque : (n,) tau_e,-1 [N m]
    """
    q = np.array(joint_angle, dtype=float)
    return TimeDelayState(
        joint_angle_prev=q.copy(),
        joint_angle_prev2=q.copy(),
        torque_prev=np.array(torque, dtype=float),
        external_torque_prev=np.array(external_torque, dtype=float),
        disturbance_estimate=np.zeros_like(q),
    )


def step(
    params: TimeDelayParams,
    state: TimeDelayState,
    joint_angle: np.ndarray,
    acceleration_command: np.ndarray,
    external_torque: np.ndarray,
    applied_torque_prev: np.ndarray | None = None,
) -> tuple[np.ndarray, TimeDelayState]:
    """One tick of time-delay control (Eqs. 4 and 22 [C]).

    Parameters
    ----------
    params : D~ and the period
    state : memory from the previous tick (:func:`init` before the first)
    joint_angle : (n,) measured theta_k [rad]
    acceleration_command : (n,) U_k [rad/s^2] (Eq. 23)
    external_torque : (n,) tau_e,k = J_xy^T F_e,k [N m]
    applied_torque_prev : (n,) torque actually applied over the previous tick [N m]. ``None`` uses
        the estimator's own previous command (the reference-model use, Mode B of
        docs/basis.md §4.8); pass the torque measured from the chamber pressures,
        diag(r)(p1 A1 - p2 A2)_{k-1}, on the hydraulic machine (docs/basis.md §4.6).

    Returns
    -------
    torque : (n,) tau_k [N m]
    state : memory for the next tick (``disturbance_estimate`` holds H^_k)
    """
    d_tilde = np.ascontiguousarray(params.inertia_estimate, dtype=float)
    n = d_tilde.shape[0]
    q = np.ascontiguousarray(joint_angle, dtype=float)
    tau_prev = state.torque_prev if applied_torque_prev is None else applied_torque_prev
    tau_e = np.ascontiguousarray(external_torque, dtype=float)
    torque = np.empty(n)
    disturbance = np.empty(n)
    tde_law(
        d_tilde.reshape(n * n),
        q,
        np.ascontiguousarray(state.joint_angle_prev, dtype=float),
        np.ascontiguousarray(state.joint_angle_prev2, dtype=float),
        np.ascontiguousarray(tau_prev, dtype=float),
        np.ascontiguousarray(state.external_torque_prev, dtype=float),
        np.ascontiguousarray(acceleration_command, dtype=float),
        tau_e,
        float(params.period),
        torque,
        disturbance,
    )
    new_state = TimeDelayState(
        joint_angle_prev=q.copy(),
        joint_angle_prev2=state.joint_angle_prev,
        torque_prev=torque,
        external_torque_prev=tau_e.copy(),
        disturbance_estimate=disturbance,
    )
    return torque, new_state


@kernel
def tde_law(
    d_tilde, q, q_prev, q_prev2, tau_prev, tau_e_prev, u_acc, tau_e, delta, torque, disturbance
):
    """Eqs. (4) and (22) [C] into ``torque`` and ``disturbance`` (n,), n joints.

    ``d_tilde`` D~ (n*n,) row-major [kg m^2]; ``q``, ``q_prev``, ``q_prev2`` theta_k, theta_{k-1},
    theta_{k-2} [rad]; ``tau_prev`` the torque applied over the previous tick and ``tau_e_prev``
    tau_e,{k-1} [N m]; ``u_acc`` U_k [rad/s^2]; ``tau_e`` tau_e,k [N m]; ``delta`` [s]. H^_k =
    tau_{k-1} - tau_e,{k-1} - D~ qdd_{k-1} with qdd_{k-1} from the backward second difference;
    tau_k = D~ U_k + H^_k + tau_e,k.
    """
    n = q.shape[0]
    for i in range(n):
        d_acc = 0.0
        d_u = 0.0
        for j in range(n):
            acc_j = (q[j] - 2.0 * q_prev[j] + q_prev2[j]) / (delta * delta)
            d_acc += d_tilde[n * i + j] * acc_j
            d_u += d_tilde[n * i + j] * u_acc[j]
        disturbance[i] = tau_prev[i] - tau_e_prev[i] - d_acc  # Eq. (4) [C]
        torque[i] = d_u + disturbance[i] + tau_e[i]  # Eq. (22)


def joint_acceleration_command(
    jacobian, jacobian_rate, joint_velocity, task_acceleration
) -> np.ndarray:
    """Eq. (23): U = J^-1 (V - Jdot thetadot).

    Parameters
    ----------
    jacobian : (3, 3) J = d(x, y, gamma)/d(theta) [m/rad; rows 1-2 in m/rad, row 3 in rad/rad]
    jacobian_rate : (3, 3) Jdot [m/(rad s)]
    joint_velocity : (3,) thetadot [rad/s]
    task_acceleration : (3,) V = (xdd, ydd, gammadd) commanded [m/s^2, m/s^2, rad/s^2]

    Returns
    -------
    (3,) U [rad/s^2]
    """
    rhs = np.asarray(task_acceleration, dtype=float) - np.asarray(jacobian_rate) @ np.asarray(
        joint_velocity, dtype=float
    )
    return np.linalg.solve(np.asarray(jacobian, dtype=float), rhs)


def tde_spectral_radius(mass_matrix, inertia_estimate) -> np.ndarray:
    """Spectral radius rho(I - D^-1 D~) of the time-delay loop (it is stable when < 1).

    Parameters
    ----------
    mass_matrix : (n, n) or (N, n, n) D(theta) [kg m^2], values along a path
    inertia_estimate : (n, n) or (n,) (diagonal) D~ [kg m^2]

    Returns
    -------
    () or (N,) rho [-]
    """
    d = np.asarray(mass_matrix, dtype=float)
    d_tilde = np.asarray(inertia_estimate, dtype=float)
    if d_tilde.ndim == 1:
        d_tilde = np.diag(d_tilde)
    n = d.shape[-1]
    error_map = np.eye(n) - np.linalg.solve(d, np.broadcast_to(d_tilde, d.shape))
    return np.max(np.abs(np.linalg.eigvals(error_map)), axis=-1)


def scaled_diagonal_estimate(mass_matrix, scale: float) -> np.ndarray:
    """D~ = scale * diag(D(theta0)) [kg m^2], shape (n, n); docs/basis.md §4.6 uses scale = 0.3.

    Parameters
    ----------
    mass_matrix : (n, n) D(theta0) [kg m^2]
    scale : factor on the diagonal [-]
    """
    return scale * np.diag(np.diag(np.asarray(mass_matrix, dtype=float)))


class TDEStability(NamedTuple):
    """Result of :func:`check_tde_stability`.

    Attributes
    ----------
    max_spectral_radius : max over the path of rho(I - D^-1 D~) [-]
    where : index of the path sample where the maximum occurs [-]
    joint_angle : (n,) the joint angles there [rad]
    spectral_radius : (N,) rho at every sample [-]
    ok : True when rho < 1 at every sample
    """

    max_spectral_radius: float
    where: int
    joint_angle: np.ndarray
    spectral_radius: np.ndarray
    ok: bool


def check_tde_stability(machine: Machine, path_joint_angles, inertia_estimate) -> TDEStability:
    """Check rho(I - D(theta)^-1 D~) < 1 along a joint path; warn when it is not.

    Parameters
    ----------
    machine : the machine (for D(theta) of :mod:`excavsim.model.dynamics`)
    path_joint_angles : (N, 3) joint angles along the task [rad]
    inertia_estimate : (3, 3) or (3,) D~ [kg m^2]

    Returns
    -------
    TDEStability; emits ``UserWarning`` naming the worst rho and its joint angles when rho >= 1.
    """
    from excavsim.model.dynamics import mass_matrix  # late: the dynamics need only a Machine

    q = np.atleast_2d(np.asarray(path_joint_angles, dtype=float))
    d = mass_matrix(machine, q)  # (N, 3, 3)
    rho = tde_spectral_radius(d, inertia_estimate)
    worst = int(np.argmax(rho))
    ok = bool(np.all(rho < 1.0))
    if not ok:
        deg = ", ".join(f"{math.degrees(a):.2f}" for a in q[worst])
        warnings.warn(
            "time-delay estimation is unstable on this path: "
            f"rho(I - D^-1 D~) = {rho[worst]:.3f} >= 1 at sample {worst}, theta = ({deg}) deg; "
            "reduce D~ (e.g. 0.3 diag(D(theta0)))",
            UserWarning,
            stacklevel=2,
        )
    return TDEStability(float(rho[worst]), worst, q[worst].copy(), rho, ok)
