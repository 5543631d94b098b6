"""The force the controller is given: a tip force sensor (with noise and a filter) or an estimate.

The paper's controller reads the contact force F_e of the tip on the environment (Eqs. 20-21); on
a machine that force comes from an instrument. The scenario's ``[force_sensor]`` says which:

``tip-sensor`` (the default)
    A force sensor at the tip: the true contact force, plus white noise of a given standard
    deviation per axis (drawn once per tick from the scenario's seed, so a run is reproducible),
    through a first-order low-pass filter of cut-off omega_c (none when omega_c = 0). With no noise and
    no filter it is the ideal sensor, the controller of every run before this option.
``pressure-estimate``
    No force sensor: the force is estimated from the chamber pressures and the model of the arm,
    J_xy^T F_e = r F_cyl - D(theta) theta_dd - h(theta, theta_d) - G(theta) (Eq. 3 solved for the
    external torque, docs/parts/controllers.md), with the cylinder force F_cyl = p1 A1 - p2 A2
    less the friction model of Eq. 9 when ``friction_model`` (an estimator that does not know the
    friction leaves it in), theta_dd the backward difference of the measured joint rates, and the
    two force components the least-squares solution of the three joint equations. The same noise
    and filter then apply.

Every tick k the sensor reads the plant state at t_k once (:func:`sense_force`, a kernel that
the compiled loop and the per-tick simulator both call); its memory is the filter's output and
the previous joint rates. The recorded signals are ``force_x/y`` (the true force) and
``sensed_force_x/y`` (what the controller got).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from excavsim.model import compiled_plant as cp
from excavsim.model.hydraulic_laws import cylinder_force_law
from excavsim.model.kernel import kernel
from excavsim.model.kinematics import link_sines, tip_jacobian_law
from excavsim.model.layout import Field, Layout


class ForceSensorKind(enum.Enum):
    """Where the controller's contact force comes from (``[force_sensor] kind``)."""

    TIP_SENSOR = "tip-sensor"  # a force sensor at the tip (ideal without noise and filter)
    PRESSURE_ESTIMATE = "pressure-estimate"  # estimated from the chamber pressures and the model


@dataclass(frozen=True, eq=False)
class ForceSensorParams:
    """A force sensor (SI): ``noise`` (2,) standard deviation per axis [N], ``cutoff`` the
    low-pass filter's cut-off omega_c [rad/s] (0: no filter), ``seed`` of the noise,
    ``friction_model`` whether the pressure estimate subtracts the friction model of Eq. 9."""

    kind: ForceSensorKind = ForceSensorKind.TIP_SENSOR
    noise: tuple[float, float] = (0.0, 0.0)
    cutoff: float = 0.0
    seed: int = 0
    friction_model: bool = True

    @property
    def is_ideal(self) -> bool:
        """True for the ideal tip sensor: the controller gets the true contact force."""
        return (
            self.kind is ForceSensorKind.TIP_SENSOR and self.cutoff == 0.0 and not any(self.noise)
        )

    def noise_samples(self, ticks: int) -> np.ndarray:
        """The sensor noise of every tick, (ticks, 2) [N]: normal, from ``seed``."""
        if not any(self.noise):
            return np.zeros((ticks, 2))
        rng = np.random.default_rng(self.seed)
        return rng.standard_normal((ticks, 2)) * np.asarray(self.noise, dtype=float)


FORCE_SENSOR = Layout(
    "force sensor parameters",
    (
        Field("estimate", 1, "-", "1.0: estimated from the chamber pressures, 0.0: a tip sensor"),
        Field("filter_gain", 1, "-", "alpha = 1 - exp(-omega_c delta) of the low-pass; 1: none"),
        Field("friction_model", 1, "-", "1.0: the estimate subtracts the friction model (Eq. 9)"),
        Field("period", 1, "s", "control period delta (the joint-acceleration difference)"),
    ),
)

FORCE_SENSOR_MEMORY = Layout(
    "force sensor memory",
    (
        Field("reading", 2, "N", "the filter's output of the previous tick"),
        Field("primed", 1, "-", "1.0 once the sensor has read a tick"),
        Field("previous_joint_rate", 3, "rad/s", "theta_dot of the previous tick (estimate)"),
    ),
)


def filter_gain(cutoff: float, period: float) -> float:
    """alpha of the first-order low-pass y_k = y_{k-1} + alpha (u_k - y_{k-1}), exact for a
    held input (zero-order hold) at cut-off ``cutoff`` omega_c [rad/s]; 1.0 (no filter) for 0."""
    if cutoff == 0.0:
        return 1.0
    return 1.0 - math.exp(-cutoff * period)


def pack_sensor(params: ForceSensorParams, period: float) -> np.ndarray:
    """The sensor's parameter block (:data:`FORCE_SENSOR`)."""
    return FORCE_SENSOR.pack(
        {
            "estimate": 1.0 if params.kind is ForceSensorKind.PRESSURE_ESTIMATE else 0.0,
            "filter_gain": filter_gain(params.cutoff, period),
            "friction_model": 1.0 if params.friction_model else 0.0,
            "period": period,
        },
        complete=True,
    )


def initial_sensor_memory() -> np.ndarray:
    """The sensor's memory before its first reading (:data:`FORCE_SENSOR_MEMORY`)."""
    return FORCE_SENSOR_MEMORY.pack(
        {"reading": (0.0, 0.0), "primed": 0.0, "previous_joint_rate": (0.0, 0.0, 0.0)},
        complete=True,
    )


_ESTIMATE = FORCE_SENSOR.offset("estimate")
_FILTER_GAIN = FORCE_SENSOR.offset("filter_gain")
_FRICTION = FORCE_SENSOR.offset("friction_model")
_PERIOD = FORCE_SENSOR.offset("period")
_READING = FORCE_SENSOR_MEMORY.offset("reading")
_PRIMED = FORCE_SENSOR_MEMORY.offset("primed")
_PREV_RATE = FORCE_SENSOR_MEMORY.offset("previous_joint_rate")


@kernel
def pressure_estimate(P, F, M, x, scratch):
    """The contact force (F_x, F_y) [N] estimated from the plant state's pressures and joint
    motion (the ``pressure-estimate`` of the module docstring): Eq. 3 solved for the external
    torque, tau_e = J_xy^T F_e = r F_cyl - D theta_dd - h - G, in least squares over the three
    joints. theta_dd is the backward difference of the joint rates over one period (0 on the
    first tick). ``scratch`` (2, 3)."""
    q = x[cp.X_THETA : cp.X_THETA + 3]
    length = scratch[0]
    arm = scratch[1]
    cp.cylinder_geometry(P, q, length, arm)
    s1, co1, s2, co2, s3, co3 = link_sines(q)
    w1, w2, w3 = x[cp.X_THETA_DOT], x[cp.X_THETA_DOT + 1], x[cp.X_THETA_DOT + 2]
    d11, d12, d13, d22, d23, d33, h1, h2, h3, g1, g2, g3 = cp.rigid_body_terms(
        P, s1, co1, s2, co2, s3, co3, w1, w2, w3
    )
    primed = M[_PRIMED] != 0.0
    a1 = (w1 - M[_PREV_RATE]) / F[_PERIOD] if primed else 0.0
    a2 = (w2 - M[_PREV_RATE + 1]) / F[_PERIOD] if primed else 0.0
    a3 = (w3 - M[_PREV_RATE + 2]) / F[_PERIOD] if primed else 0.0
    M[_PREV_RATE] = w1
    M[_PREV_RATE + 1] = w2
    M[_PREV_RATE + 2] = w3
    known = F[_FRICTION]  # 1.0: the estimator subtracts the friction model, 0.0: it does not
    tau_e = scratch[0]  # (the lengths are not needed any more)
    for i in range(3):
        xp_dot = arm[i] * x[cp.X_THETA_DOT + i]
        force = cylinder_force_law(
            x[cp.X_P_HEAD + i], x[cp.X_P_ROD + i], P[cp.AREA_HEAD + i], P[cp.AREA_ROD + i],
            known * P[cp.VISCOUS + i], known * P[cp.COULOMB + i],
            P[cp.INV_FRICTION_VELOCITY + i], xp_dot,
        )  # fmt: skip
        tau_e[i] = arm[i] * force
    tau_e[0] -= d11 * a1 + d12 * a2 + d13 * a3 + h1 + g1
    tau_e[1] -= d12 * a1 + d22 * a2 + d23 * a3 + h2 + g2
    tau_e[2] -= d13 * a1 + d23 * a2 + d33 * a3 + h3 + g3
    j11, j12, j13, j21, j22, j23 = tip_jacobian_law(
        P[cp.LINK_LENGTH], P[cp.LINK_LENGTH + 1], P[cp.LINK_LENGTH + 2], s1, co1, s2, co2, s3, co3
    )
    # least squares of J_xy^T F = tau_e: (J_xy J_xy^T) F = J_xy tau_e
    a11 = j11 * j11 + j12 * j12 + j13 * j13
    a12 = j11 * j21 + j12 * j22 + j13 * j23
    a22 = j21 * j21 + j22 * j22 + j23 * j23
    r1 = j11 * tau_e[0] + j12 * tau_e[1] + j13 * tau_e[2]
    r2 = j21 * tau_e[0] + j22 * tau_e[1] + j23 * tau_e[2]
    det = a11 * a22 - a12 * a12
    return (a22 * r1 - a12 * r2) / det, (a11 * r2 - a12 * r1) / det


@kernel
def sense_force(P, F, M, x, force, noise, scratch, out):
    """The sensor's reading of one tick into ``out`` (2,) [N]; updates its memory ``M``.

    ``P`` the plant's parameters, ``F`` the sensor's (:data:`FORCE_SENSOR`), ``x`` the plant
    state at this tick, ``force`` (2,) the true contact force (what a tip sensor measures),
    ``noise`` (2,) this tick's noise [N], ``scratch`` (2, 3).
    """
    if F[_ESTIMATE] != 0.0:
        fx, fy = pressure_estimate(P, F, M, x, scratch)
    else:
        fx, fy = force[0], force[1]
    alpha = F[_FILTER_GAIN]
    first = M[_PRIMED] == 0.0
    for a in range(2):
        raw = (fx if a == 0 else fy) + noise[a]
        if first or alpha == 1.0:
            reading = raw
        else:
            reading = M[_READING + a] + alpha * (raw - M[_READING + a])
        M[_READING + a] = reading
        out[a] = reading
    M[_PRIMED] = 1.0
