"""The Mode A admittance (``hydraulic`` architecture) designed from the model, with margins.

In Mode A the force-tracking impedance of Eqs. (20)-(21) runs as an admittance around the stroke
servos and closes its force loop through the machine (docs/basis.md §4). Per axis, linearised
about contact (z = X - X_e, the sensed force F = K_e z + B_e z'):

* the admittance with its adaptive law, from the force error to the commanded offset:
  ``A(s) = (s + r) / (s^2 (M s + B))``, ``r = eta / delta`` (:mod:`excavsim.control.impedance`);
* the machine following the command: the closed stroke-servo loop ``T = C G / (1 + C G)`` of
  the boom or the arm (the two cylinders that move the tip in the plane), the sampled PI on the
  zero-order-hold plant of :mod:`excavsim.analysis.servo_margins` (its pressure feedback
  included), at the path's start, middle and end poses; the K_ff feed-forward, which makes the
  tracking better, is left out;
* the environment ``K_e + B_e s``, the force sensor's low-pass (when it has one) and one control
  period of delay;

so ``L(s) = (K_e + B_e s) A(s) T(s) F(s) e^{-s delta}``. With ideal tracking
(T = 1, no delay) ``1 + L = 0`` is the polynomial of
:func:`excavsim.control.impedance.ideal_tracking_polynomial`.

**The design.** M, B and eta place the ideal-tracking polynomial's three roots at -omega_f (a
critically damped loop, no overshoot of the force) for the design ground K_e: the geometric mean
of the least and the largest stiffness of the run (the ground itself when it is constant), so
that the loop gain is off by the same factor at either end:

    r = omega_f^3 M / K_e,   M = K_e / (3 omega_f^2 - omega_f^3 B_e / K_e),   B = 3 M omega_f - B_e

(from ``M (s + omega_f)^3`` term by term). omega_f is the largest, on a grid, for which the loop
``L`` with the servo and the delay keeps :data:`GAIN_MARGIN_DB` and :data:`PHASE_MARGIN_DEG`
(the servos' 6 dB and 45 deg) with each of the boom's and the arm's servo, at the three poses and
at both stiffness extremes of a time-varying ground. The
adaptation gain is one number for both axes: the smaller of the two axes' r delta (a slower
adaptation is the safe side); M and B are per axis. With ideal tracking the triple-pole loop has
53 deg of phase margin at its own ground and about 51 deg at a ground 1.7 times softer or
stiffer; the servo's lag and the delay take the rest, which is what bounds omega_f.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from excavsim.analysis import force_loop
from excavsim.analysis import servo_margins as sm

#: The margins the designed loop keeps: the servos' (a triple pole's loop has at most 53 deg of
#: phase margin even with ideal tracking, so the outer loop's 60 deg cannot be had).
GAIN_MARGIN_DB = 6.0
PHASE_MARGIN_DEG = 45.0

#: omega_f candidates [rad/s]: 50 per decade (4.7 % apart) from 0.05 rad/s
_OMEGAS = np.logspace(math.log10(0.05), math.log10(50.0), 151)


@dataclass(frozen=True, eq=False)
class AdmittanceLoop:
    """One axis' Mode A force loop (SI): target impedance M [kg], B [N s/m], eta [-]; ground
    K_e [N/m], B_e [N s/m]; period delta [s]; the servo: a cylinder's plant and its PI K_p [V/m],
    K_i [V/(m s)]; the sensor's low-pass omega_c [rad/s] (0: none)."""

    mass: float
    damping: float
    adaptation_gain: float
    stiffness: float
    env_damping: float
    period: float
    servo: sm.StrokePlant
    proportional_gain: float
    integral_gain: float
    sensor_cutoff: float = 0.0

    def servo_response(self, w: np.ndarray) -> np.ndarray:
        """T(e^{j w delta}) = C G / (1 + C G): stroke over stroke command."""
        return _servo_response(
            self.servo, self.proportional_gain, self.integral_gain, self.period, tuple(w)
        )

    def open_loop(self, w: np.ndarray) -> np.ndarray:
        """L(j w) at the angular frequencies ``w`` [rad/s] (module docstring)."""
        s = 1j * np.asarray(w, dtype=float)
        r = self.adaptation_gain / self.period
        admittance = (s + r) / (s**2 * (self.mass * s + self.damping))
        loop = (self.stiffness + self.env_damping * s) * admittance * self.servo_response(w)
        if self.sensor_cutoff > 0.0:
            loop = loop * self.sensor_cutoff / (s + self.sensor_cutoff)
        return loop * np.exp(-s * self.period)


@functools.lru_cache(maxsize=64)
def _servo_response(plant, kp: float, ki: float, period: float, w: tuple) -> np.ndarray:
    """:meth:`AdmittanceLoop.servo_response`, kept: the design evaluates each servo on the same
    frequencies for every omega_f it tries."""
    omega = np.asarray(w)
    loop = sm.pi_response(kp, ki, period, omega) * sm.plant_response(plant, period, omega)
    return loop / (1.0 + loop)


def margins(loop: AdmittanceLoop) -> force_loop.LoopMargins:
    """The loop's gain margin [dB], phase margin [deg] and crossover [rad/s]."""
    return force_loop.response_margins(loop.open_loop, loop.period)


def triple_pole(omega: float, stiffness: float, env_damping: float, period: float):
    """``(M [kg], B [N s/m], eta [-])`` putting the ideal-tracking roots at -omega three times
    (module docstring); None when no positive M, B do (omega B_e / K_e >= 3 or B < 0)."""
    denominator = 3.0 * omega**2 - omega**3 * env_damping / stiffness
    if denominator <= 0.0:
        return None
    mass = stiffness / denominator
    damping = 3.0 * mass * omega - env_damping
    if damping <= 0.0:
        return None
    return mass, damping, omega**3 * mass / stiffness * period


@dataclass(frozen=True)
class AdmittanceDesign:
    """The designed impedance: ``mass``, ``damping`` (2,) [kg], [N s/m]; ``adaptation_gain`` eta;
    ``omega`` omega_f per axis [rad/s]; ``worst`` the least margins per axis over the loops."""

    mass: np.ndarray
    damping: np.ndarray
    adaptation_gain: float
    omega: np.ndarray
    worst: tuple[force_loop.LoopMargins, ...]


def _servos(scenario) -> list[tuple[sm.StrokePlant, float, float]]:
    """(plant, K_p, K_i) of the boom's and the arm's servo at the path's start, middle and end
    poses, each direction of travel (the task's poses of :func:`servo_margins.task_poses`)."""
    poses = sm.task_poses(scenario, 3)
    sv = scenario.controller.servo
    out = []
    for q in poses.q:
        plants = sm.pose_plants(
            scenario.machine,
            q,
            np.full(3, "both", dtype=object),
            sv.pressure_feedback_gain,
            sv.pressure_feedback_cutoff,
        )
        for joint in (0, 1):
            for plant in plants[joint]:
                kp, ki = float(sv.proportional_gain[joint]), float(sv.integral_gain[joint])
                out.append((plant, kp, ki))
    return out


def loops(scenario, axis: int, mass: float, damping: float, adaptation_gain: float, servos=None):
    """The loops of one axis that a design must hold: every servo (:func:`_servos`, or those
    given) x ground extreme."""
    period = scenario.timing.control_period
    cutoff = float(scenario.force_sensor.cutoff)
    return [
        AdmittanceLoop(mass, damping, adaptation_gain, ke, be, period, plant, kp, ki, cutoff)
        for plant, kp, ki in (_servos(scenario) if servos is None else servos)
        for ke, be in force_loop.ground_extremes(scenario, axis)
    ]


def design_admittance(
    scenario,
    gain_margin_db: float = GAIN_MARGIN_DB,
    phase_margin_deg: float = PHASE_MARGIN_DEG,
) -> AdmittanceDesign:
    """M, B (per axis) and eta of a scenario's Mode A admittance (module docstring); raises
    ``ValueError`` when the ground has no stiffness or no omega_f holds the margins."""
    period = scenario.timing.control_period
    servos = _servos(scenario)
    chosen = []
    for axis in (0, 1):
        ends = force_loop.ground_extremes(scenario, axis)
        if not ends:
            raise ValueError(f"axis {'xy'[axis]}: the ground has no stiffness: no force loop")
        # the design ground: the geometric mean of the extremes, so that the loop gain is off
        # by the same factor at either end (B_e / K_e taken from the stiffest end)
        k_max, b_max = max(ends)
        k_design = math.sqrt(min(ends)[0] * k_max)
        b_design = b_max * k_design / k_max
        best = None
        for omega in _OMEGAS:
            placed = triple_pole(float(omega), k_design, b_design, period)
            if placed is None:
                break
            mass, damping, eta = placed
            found = [margins(lp) for lp in loops(scenario, axis, mass, damping, eta, servos)]
            if not all(f.holds(gain_margin_db, phase_margin_deg) for f in found):
                break
            best = (float(omega), placed)
        if best is None:
            raise ValueError(
                f"axis {'xy'[axis]}: no admittance keeps GM >= {gain_margin_db:g} dB and "
                f"PM >= {phase_margin_deg:g} deg with these servos (too slow for the ground)"
            )
        chosen.append(best)
    # one eta for both axes: the slower adaptation; M and B of each axis at its own omega_f
    eta = float(f"{min(placed[2] for _, placed in chosen):.3g}")
    mass, damping, worst = np.empty(2), np.empty(2), []
    for axis, (_, (m, d, _)) in enumerate(chosen):
        mass[axis], damping[axis] = float(f"{m:.3g}"), float(f"{d:.3g}")
        found = [
            margins(lp) for lp in loops(scenario, axis, mass[axis], damping[axis], eta, servos)
        ]
        worst.append(force_loop.worst_of(found))
    return AdmittanceDesign(mass, damping, eta, np.array([c[0] for c in chosen]), tuple(worst))


def source_text(design: AdmittanceDesign, axis: int) -> str:
    """The ``source`` of a designed impedance value: by ``excavsim tune``, with its margins."""
    m = design.worst[axis]
    return (
        f"designed by excavsim tune: triple root at -{design.omega[axis]:.3g} rad/s of the "
        f"ideal-tracking loop; worst GM {m.gain_margin_db:.1f} dB, PM {m.phase_margin_deg:.0f} deg "
        f"with the sampled servos (limits {GAIN_MARGIN_DB:g} dB, {PHASE_MARGIN_DEG:g} deg)"
    )


def designed_scenario(scenario, design: AdmittanceDesign | None = None):
    """``scenario`` with the designed ``[controller.impedance]`` M, B and eta
    (:func:`design_admittance` when no design is given); each value's ``source`` says so."""
    if design is None:
        design = design_admittance(scenario)
    out = scenario.replace(
        controller__impedance__mass=design.mass,
        controller__impedance__damping=design.damping,
        controller__impedance__adaptation_gain=design.adaptation_gain,
    )
    text = f"x {source_text(design, 0)}; y {source_text(design, 1)}"
    for key in ("mass", "damping", "adaptation_gain"):
        out = out.with_source(f"controller.impedance.{key}", text)
    return out
