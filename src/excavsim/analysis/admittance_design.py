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

**The design.** M, B and eta set the ideal-tracking loop
``L_0 = (K_e + B_e s)(s + r) / (s^2 (M s + B))`` for the design ground K_e: the geometric mean of
the least and the largest stiffness of the run (the ground itself when it is constant), so that
the loop gain is off by the same factor at either end. Two families of loops are tried:

* **the triple root** (the earlier design, kept as a candidate): the ideal-tracking polynomial's
  three roots at -omega_f, a critically damped loop,
  ``r = omega_f^3 M / K_e,  M = K_e / (3 omega_f^2 - omega_f^3 B_e / K_e),  B = 3 M omega_f - B_e``
  (from ``M (s + omega_f)^3`` term by term); its loop has at most 53 deg of phase margin even with
  ideal tracking (about 51 deg at a ground 1.7 times off), so the servo's lag and the delay leave
  little for the 45 deg asked;
* **shaped loops**: |L_0(j omega_c)| = 1 at a crossover omega_c with the adaptive law's zero a
  factor ``a`` below it (r = omega_c / a) and the target impedance's pole a factor ``b`` above it
  (B / M = b omega_c), for ``a``, ``b`` on :data:`SHAPES` (:func:`shapes_for`: fewer with a
  pressure-based force estimate); the phase the zero and the pole leave at
  the crossover, up to 70 deg with ideal tracking, buys a faster crossover under the servo's lag:
  ``M = K_e |1 + j omega_c B_e / K_e| |j omega_c + r| / (omega_c^3 |j + b|)``, ``B = b omega_c M``.

For each member of each family the speed (omega_f or omega_c) is the largest on a grid for which
the loop ``L`` with the servo and the delay keeps :data:`GAIN_MARGIN_DB` and
:data:`PHASE_MARGIN_DEG` (the servos' 6 dB and 45 deg) with each of the boom's and the arm's
servo, at the three poses and at both stiffness extremes of a time-varying ground. Of these the
design takes the loop with the largest **acceleration constant** K_a = K_e r / B (L -> K_a / s^2
as s -> 0): the force error left by a slow change of the ground (its stiffness sine, a slope, an
offset being taken up) is about s^2 / K_a of it, so the largest K_a at the asked margins leaves
the least. The adaptation gain is one number for both axes (the scenario's key is a scalar): the
smaller of the two axes' r delta; the other axis is then designed again with that r (a slower
adaptation is the safe side); M and B are per axis.

On a run whose ground is not the design's, :func:`excavsim.analysis.force_loop.impedance_for_ground`
scales M and B by its mean stiffness over ``reference_stiffness``, which :func:`designed_scenario`
writes: L_0 is then the designed loop on a ground of any stiffness with the same B_e / K_e.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from excavsim.analysis import force_loop
from excavsim.analysis import servo_margins as sm

#: The margins the designed loop keeps: the servos' (a triple pole's loop has at most 53 deg of
#: phase margin even with ideal tracking, so the outer loop's 60 deg cannot be had).
GAIN_MARGIN_DB = 6.0
PHASE_MARGIN_DEG = 45.0

#: omega_f and omega_c candidates [rad/s]: 50 per decade (4.7 % apart) from 0.05 rad/s
_OMEGAS = np.logspace(math.log10(0.05), math.log10(50.0), 151)

#: The shaped loops tried (module docstring): (a, b), the adaptive zero a below the crossover, the
#: impedance's pole b above it. b stops at 12: the pole B / M = 12 omega_c stays below ~0.1 / delta
#: for the crossovers the servos allow, where the admittance's discrete update is still close to
#: the continuous one.
SHAPES = tuple((a, b) for a in (1.0, 1.5, 2.0, 3.0, 4.0) for b in (2.0, 4.0, 8.0, 12.0))

#: The largest b with a pressure-based force estimate (``[force_sensor] kind =
#: "pressure-estimate"``). Its error has an inertial part that grows with the machine's
#: acceleration; a light admittance (b = 8, 12: M 34 / 90 and 21 / 55 kg on hydraulic-levelling)
#: turns it into a loop of its own (the machine's force RMS 450-680 % of |F_d|, measured), b <= 4
#: (M 71 / 237 kg) keeps it at 12 / 18 % (docs/parts/controllers.md).
ESTIMATE_POLE_LIMIT = 4.0


def shapes_for(scenario) -> tuple[tuple[float, float], ...]:
    """The shaped loops a scenario's design tries: :data:`SHAPES`, with a pressure-based force
    estimate those whose pole is at most :data:`ESTIMATE_POLE_LIMIT` times the crossover."""
    from excavsim.control.force_sensing import ForceSensorKind

    if scenario.force_sensor.kind is ForceSensorKind.PRESSURE_ESTIMATE:
        return tuple((a, b) for a, b in SHAPES if b <= ESTIMATE_POLE_LIMIT)
    return SHAPES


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


def shaped(
    crossover: float, zero: float, pole: float, stiffness: float, env_damping: float, period: float
):
    """``(M [kg], B [N s/m], eta [-])`` of the shaped loop (module docstring) crossing over at
    ``crossover`` [rad/s] with ideal tracking, the adaptive law's zero at r = ``zero`` [rad/s]
    and the impedance's pole at B / M = ``pole`` crossover."""
    w = crossover
    r = zero
    mass = stiffness * abs(1.0 + 1j * w * env_damping / stiffness) * abs(1j * w + r)
    mass /= w**3 * abs(1j + pole)
    return mass, pole * w * mass, r * period


def _shaped_at(w: float, zero_ratio: float, pole: float, k: float, b: float, period: float):
    """:func:`shaped` with its zero ``zero_ratio`` below the crossover ``w``."""
    return shaped(w, w / zero_ratio, pole, k, b, period)


def acceleration_constant(stiffness: float, damping: float, adaptation_gain: float, period: float):
    """K_a [1/s^2] of the ideal-tracking loop: L_0 -> K_a / s^2 as s -> 0, K_a = K_e r / B."""
    return stiffness * adaptation_gain / period / damping


@dataclass(frozen=True)
class AdmittanceDesign:
    """The designed impedance: ``mass``, ``damping`` (2,) [kg], [N s/m]; ``adaptation_gain`` eta;
    per axis ``omega`` the loop's speed [rad/s] (omega_f of a triple root, omega_c of a shaped
    loop), ``shape`` which loop (words), ``acceleration`` its K_a [1/s^2] on the design ground;
    ``worst`` the least margins per axis over the loops; ``reference_stiffness`` (2,) the mean
    ground stiffness the design is for [N/m]."""

    mass: np.ndarray
    damping: np.ndarray
    adaptation_gain: float
    omega: np.ndarray
    worst: tuple[force_loop.LoopMargins, ...]
    shape: tuple[str, ...] = ("", "")
    acceleration: np.ndarray = field(default_factory=lambda: np.zeros(2))
    reference_stiffness: np.ndarray | None = None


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


def _design_ground(scenario, axis: int) -> tuple[float, float]:
    """(K_e [N/m], B_e [N s/m]) of the design ground: the geometric mean of the extremes' stiffness,
    so that the loop gain is off by the same factor at either end (B_e / K_e of the stiffest)."""
    ends = force_loop.ground_extremes(scenario, axis)
    if not ends:
        raise ValueError(f"axis {'xy'[axis]}: the ground has no stiffness: no force loop")
    k_max, b_max = max(ends)
    k_design = math.sqrt(min(ends)[0] * k_max)
    return k_design, b_max * k_design / k_max


#: Grid points skipped by the first pass of :func:`_fastest`
_STRIDE = 10


def _fastest(member: Callable[[float], tuple | None], holds: Callable[[tuple], bool]):
    """``(speed, member(speed))`` for the largest speed on :data:`_OMEGAS` such that it and every
    slower one from the first holding it are placed and hold the margins, or None. A first pass
    steps :data:`_STRIDE` grid points, a second refines the last step (the margins fall as the
    loop gets faster, so this is the scan of every point at a tenth of the cost)."""

    def ok(i: int):
        placed = member(float(_OMEGAS[i]))
        return placed if placed is not None and holds(placed) else None

    first = next((i for i in range(len(_OMEGAS)) if ok(i) is not None), None)
    if first is None:
        return None
    last = first
    i = first + _STRIDE
    while i < len(_OMEGAS) and ok(i) is not None:
        last, i = i, i + _STRIDE
    for j in range(last + 1, min(i, len(_OMEGAS))):
        if ok(j) is None:
            break
        last = j
    return float(_OMEGAS[last]), member(float(_OMEGAS[last]))


def design_admittance(
    scenario,
    gain_margin_db: float = GAIN_MARGIN_DB,
    phase_margin_deg: float = PHASE_MARGIN_DEG,
) -> AdmittanceDesign:
    """M, B (per axis) and eta of a scenario's Mode A admittance (module docstring); raises
    ``ValueError`` when the ground has no stiffness or no loop holds the margins."""
    period = scenario.timing.control_period
    servos = _servos(scenario)

    def holds(axis):
        def check(placed) -> bool:
            mass, damping, eta = placed
            return all(
                margins(lp).holds(gain_margin_db, phase_margin_deg)
                for lp in loops(scenario, axis, mass, damping, eta, servos)
            )

        return check

    def best(axis: int, zero: float | None = None):
        """(K_a, speed, (M, B, eta), shape) of the fastest-settling loop of one axis; with
        ``zero`` [rad/s] given, the shaped loops with that adaptive zero only."""
        k, b = _design_ground(scenario, axis)
        members: list[tuple[str, Callable[[float], tuple | None]]] = []
        if zero is None:
            members.append(
                ("triple root at -{w:.3g} rad/s", lambda w: triple_pole(w, k, b, period))
            )
            for a, p in shapes_for(scenario):
                members.append(
                    (
                        f"crossover {{w:.3g}} rad/s, zero at 1/{a:g}, pole at {p:g}x",
                        functools.partial(
                            _shaped_at, zero_ratio=a, pole=p, k=k, b=b, period=period
                        ),
                    )
                )
        else:
            for p in sorted({p for _, p in shapes_for(scenario)}):
                members.append(
                    (
                        f"crossover {{w:.3g}} rad/s, zero at {zero:.3g} rad/s, pole at {p:g}x",
                        functools.partial(
                            shaped, zero=zero, pole=p, stiffness=k, env_damping=b, period=period
                        ),
                    )
                )
        found = []
        for words, member in members:
            got = _fastest(member, holds(axis))
            if got is not None:
                w, placed = got
                ka = acceleration_constant(k, placed[1], placed[2], period)
                found.append((ka, w, placed, words.format(w=w)))
        if not found:
            raise ValueError(
                f"axis {'xy'[axis]}: no admittance keeps GM >= {gain_margin_db:g} dB and "
                f"PM >= {phase_margin_deg:g} deg with these servos (too slow for the ground)"
            )
        return max(found, key=lambda f: f[0])

    chosen = [best(0), best(1)]
    # one eta for both axes: the slower adaptation; the other axis designed again with it
    slow = min((0, 1), key=lambda axis: chosen[axis][2][2])
    eta = float(f"{chosen[slow][2][2]:.3g}")
    other = 1 - slow
    if chosen[other][2][2] > eta:
        chosen[other] = best(other, zero=eta / period)
    mass, damping, worst, ka = np.empty(2), np.empty(2), [], np.empty(2)
    for axis, (_, _, (m, d, _), _) in enumerate(chosen):
        mass[axis], damping[axis] = float(f"{m:.3g}"), float(f"{d:.3g}")
        found = [
            margins(lp) for lp in loops(scenario, axis, mass[axis], damping[axis], eta, servos)
        ]
        worst.append(force_loop.worst_of(found))
        ka[axis] = acceleration_constant(
            _design_ground(scenario, axis)[0], damping[axis], eta, period
        )
    return AdmittanceDesign(
        mass,
        damping,
        eta,
        np.array([c[1] for c in chosen]),
        tuple(worst),
        shape=(chosen[0][3], chosen[1][3]),
        acceleration=ka,
        reference_stiffness=np.array(
            [force_loop.mean_stiffness(scenario, axis) for axis in (0, 1)]
        ),
    )


def source_text(design: AdmittanceDesign, axis: int) -> str:
    """The ``source`` of a designed impedance value: by ``excavsim tune``, with its margins."""
    m = design.worst[axis]
    return (
        f"designed by excavsim tune: ideal-tracking loop {design.shape[axis]}, K_a "
        f"{design.acceleration[axis]:.3g} 1/s^2; worst GM {m.gain_margin_db:.1f} dB, PM "
        f"{m.phase_margin_deg:.0f} deg with the sampled servos (limits {GAIN_MARGIN_DB:g} dB, "
        f"{PHASE_MARGIN_DEG:g} deg)"
    )


def designed_scenario(scenario, design: AdmittanceDesign | None = None):
    """``scenario`` with the designed ``[controller.impedance]`` M, B and eta, and the ground
    they are for as ``reference_stiffness`` and ``reference_damping`` (:func:`design_admittance`
    when no design is given); each value's ``source`` says so."""
    if design is None:
        design = design_admittance(scenario)
    out = scenario.replace(
        controller__impedance__mass=design.mass,
        controller__impedance__damping=design.damping,
        controller__impedance__adaptation_gain=design.adaptation_gain,
        controller__impedance__reference_stiffness=design.reference_stiffness,
        controller__impedance__reference_damping=np.array(
            [force_loop.mean_damping(scenario, axis) for axis in (0, 1)]
        ),
    )
    text = f"x {source_text(design, 0)}; y {source_text(design, 1)}"
    for key in ("mass", "damping", "adaptation_gain"):
        out = out.with_source(f"controller.impedance.{key}", text)
    for key, what in (("reference_stiffness", "stiffness"), ("reference_damping", "damping")):
        out = out.with_source(
            f"controller.impedance.{key}",
            f"designed by excavsim tune: the mean ground {what} the admittance is designed for; "
            "M and B scale with a run's ground over it",
        )
    return out


def run_margins(scenario) -> tuple[force_loop.LoopMargins | None, ...] | None:
    """The least margins per axis (x, y) of a ``hydraulic``-architecture scenario's admittance
    as a run uses it: M and B scaled to the run's ground
    (:func:`excavsim.analysis.force_loop.impedance_for_ground`), every servo, pose and ground
    extreme of :func:`loops`; an axis without ground stiffness has None. None for a scenario
    without an admittance force loop (another architecture, no ground, a stroke step)."""
    from excavsim.control.cascade import Architecture

    if (
        scenario.controller.architecture is not Architecture.HYDRAULIC
        or not scenario.environment.enabled
        or scenario.stroke_step is not None
    ):
        return None
    mass, damping, eta = force_loop.impedance_for_ground(scenario)
    servos = _servos(scenario)
    out: list[force_loop.LoopMargins | None] = []
    for axis in (0, 1):
        found = [
            margins(lp)
            for lp in loops(scenario, axis, mass[axis], damping[axis], float(eta[axis]), servos)
        ]
        out.append(force_loop.worst_of(found) if found else None)
    return tuple(out)
