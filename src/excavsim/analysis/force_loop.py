"""The outer force loop of the paper architecture, linearised: its margins and the gain k_F.

The loop of :mod:`excavsim.control.force_feedback`, per axis, from the correction Delta to the
machine's measured force, linearised about contact (docs/parts/controllers.md, "The machine's
force in the loop"):

* the reference model under the impedance law with its adaptive offset (Eqs. 20-21 with the
  spring-damper of Eq. 24, TDE taken as exact), from the force it is asked for to its contact
  force: ``T_m(s) = (K_e + B_e s)(s + eta/delta) / (M s^3 + (B + B_e) s^2 + (K_e + (eta/delta)
  B_e) s + (eta/delta) K_e)``, unit gain at s = 0;
* the machine following the model's motion: a first-order lag at the stroke servos' closed-loop
  bandwidth omega_s, so the machine's force is ``S(s) T_m(s)`` of the request;
* the force sensor's low-pass (when it has one) and one control period of delay (the reading of
  tick k acts on the model from tick k + 1);
* the integral ``k_F / s``.

The open loop is ``L(s) = k_F / s * S(s) T_m(s) F(s) e^{-s delta}``; :func:`margins` gives its gain
and phase margins from its frequency response (the crossings the servo margins use;
``tests/test_force_loop.py`` holds them to
python-control's on a Pade form of the delay), :func:`design_gain` the largest k_F that keeps both margins at
least :data:`GAIN_MARGIN_DB` and :data:`PHASE_MARGIN_DEG`. They are larger than the 6 dB / 45 deg
asked of the servos because S is the crudest part of the model: it stands for the three servos,
the contour compensation and the Jacobian between them.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from excavsim.analysis.servo_margins import scaled_margins

GAIN_MARGIN_DB = 10.0  # [dB] the designed loop's least gain margin
PHASE_MARGIN_DEG = 60.0  # [deg] the designed loop's least phase margin
MAX_GAIN = 50.0  # [1/s] the search's upper end


@dataclass(frozen=True)
class ForceLoopPlant:
    """The parameters of one axis' loop (SI).

    ``mass``, ``damping`` the target impedance M [kg], B [N s/m]; ``stiffness``,
    ``env_damping`` the environment K_e [N/m], B_e [N s/m]; ``adaptation_gain`` eta [-];
    ``period`` delta [s]; ``servo_bandwidth`` omega_s [rad/s]; ``sensor_cutoff`` the force
    sensor's low-pass omega_c [rad/s] (0: none).
    """

    mass: float
    damping: float
    stiffness: float
    env_damping: float
    adaptation_gain: float
    period: float
    servo_bandwidth: float
    sensor_cutoff: float = 0.0

    def request_to_force(self, s):
        """From the force the model is asked for to the machine's sensed force (no delay), at
        the complex frequencies ``s`` (an array [rad/s], or python-control's ``tf("s")``)."""
        a = self.adaptation_gain / self.period
        m, b, k, be = self.mass, self.damping, self.stiffness, self.env_damping
        model = (k + be * s) * (s + a) / (m * s**3 + (b + be) * s**2 + (k + a * be) * s + a * k)
        ws = self.servo_bandwidth
        path = model * ws / (s + ws)
        if self.sensor_cutoff > 0.0:
            wc = self.sensor_cutoff
            path = path * wc / (s + wc)
        return path

    def open_loop(self, gain: float, w: np.ndarray) -> np.ndarray:
        """L(j w) of the outer loop with integral gain k_F = ``gain`` [1/s], the one-period delay
        exact, at the angular frequencies ``w`` [rad/s]."""
        s = 1j * np.asarray(w, dtype=float)
        return gain / s * self.request_to_force(s) * np.exp(-s * self.period)


@dataclass(frozen=True)
class LoopMargins:
    """Gain margin [dB] (inf: none), phase margin [deg] and crossover [rad/s] of a loop."""

    gain_margin_db: float
    phase_margin_deg: float
    crossover: float

    def holds(self, gain_margin_db: float, phase_margin_deg: float) -> bool:
        return self.gain_margin_db >= gain_margin_db and self.phase_margin_deg >= phase_margin_deg


def _grid(period: float) -> np.ndarray:
    """Angular frequencies up to the Nyquist frequency pi/delta, 400 per decade [rad/s]."""
    top = math.pi / period
    return np.logspace(math.log10(top) - 6.0, math.log10(top), 2401)


def response_margins(open_loop, period: float) -> LoopMargins:
    """The margins of a loop ``open_loop(w)`` -> L(j w) from its frequency response up to the
    Nyquist frequency pi/period (the crossings of :func:`servo_margins.scaled_margins`). The
    loop's phase falls through one -180 deg crossing: the gain margin is -|L| there in dB,
    negative when |L| > 1 (an unstable loop: by how much the gain must shrink)."""
    w = _grid(period)
    upper, lower, pm, wc, _ = scaled_margins(open_loop(w), w, [1.0])
    gm = upper[0] if math.isfinite(upper[0]) else -lower[0]
    return LoopMargins(float(gm), float(pm[0]), float(wc[0]))


def margins(plant: ForceLoopPlant, gain: float) -> LoopMargins:
    """The outer loop's margins at integral gain ``gain`` [1/s] (:func:`response_margins`; its
    phase falls from -90 deg)."""
    return response_margins(lambda w: plant.open_loop(gain, w), plant.period)


@functools.lru_cache(maxsize=256)
def design_gain(
    plant: ForceLoopPlant,
    gain_margin_db: float = GAIN_MARGIN_DB,
    phase_margin_deg: float = PHASE_MARGIN_DEG,
) -> float:
    """The largest k_F [1/s] (to 1 %) whose loop keeps both margins; raises ``ValueError`` when
    none does (the inner loops are too slow or unstable for an outer force loop)."""
    lo, hi = 0.0, MAX_GAIN
    if not margins(plant, 1e-3).holds(gain_margin_db, phase_margin_deg):
        raise ValueError(
            "no outer force-loop gain holds the margins: the model's force loop or the servo is "
            "too slow or not stable"
        )
    if margins(plant, hi).holds(gain_margin_db, phase_margin_deg):
        return hi
    lo = 1e-3
    while hi - lo > 0.01 * lo:
        mid = math.sqrt(lo * hi)
        if margins(plant, mid).holds(gain_margin_db, phase_margin_deg):
            lo = mid
        else:
            hi = mid
    return lo


def servo_bandwidth(machine, servo_gain, pose) -> float:
    """omega_s [rad/s]: the slowest stroke servo's loop gain K_p K_vel at ``pose`` (3,) [rad]
    (the crossover of a proportional loop on an integrating valve-cylinder), over boom and arm,
    the two cylinders that move the tip in the levelling plane."""
    from excavsim.model import hydraulics  # late: python-control's models, only for a design

    gains = []
    for joint in (0, 1):
        lin = hydraulics.linearise(machine, joint, pose)
        gains.append(float(servo_gain[joint]) * min(lin.K_vel_extend, lin.K_vel_retract))
    return min(gains)


def ground_extremes(scenario, axis: int) -> list[tuple[float, float]]:
    """(K_e [N/m], B_e [N s/m]) of axis ``axis`` (0 x, 1 y) at the extremes of a scenario's
    ground: a fixed ground's normal law, or both ends of a time-varying sine (the least and the
    largest stiffness, each with the damping at the same end); a stiffness of 0 is left out (a
    ground softened to nothing carries no force: no force loop to hold)."""
    env = scenario.environment
    if env.ground is not None:  # a fixed ground: its normal law on both axes
        ends = [(env.ground.normal_stiffness, env.ground.normal_damping)]
    else:
        k, b = env.stiffness[axis], env.damping[axis]
        ends = [
            (k.offset - abs(k.amplitude), b.offset - abs(b.amplitude)),
            (k.offset + abs(k.amplitude), b.offset + abs(b.amplitude)),
        ]
    return [(float(ke), float(be)) for ke, be in ends if ke > 0.0]


def mean_stiffness(scenario, axis: int) -> float:
    """A ground's mean stiffness on axis ``axis`` (0 x, 1 y) [N/m]: the offset of its sine, or a
    fixed ground's normal stiffness."""
    env = scenario.environment
    if env.ground is not None:
        return float(env.ground.normal_stiffness)
    return float(env.stiffness[axis].offset)


def mean_damping(scenario, axis: int) -> float:
    """A ground's mean damping on axis ``axis`` (0 x, 1 y) [N s/m]: the offset of its sine, or a
    fixed ground's normal damping."""
    env = scenario.environment
    if env.ground is not None:
        return float(env.ground.normal_damping)
    return float(env.damping[axis].offset)


def least_stiffness(scenario, axis: int) -> float:
    """A ground's least stiffness on axis ``axis`` (0 x, 1 y) [N/m]: its sine's offset less the
    amplitude, or a fixed ground's normal stiffness; 0 or less where the ground vanishes."""
    env = scenario.environment
    if env.ground is not None:
        return float(env.ground.normal_stiffness)
    k = env.stiffness[axis]
    return float(k.offset - abs(k.amplitude))


def impedance_for_ground(scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The target M (2,) [kg], B (2,) [N s/m] and adaptation gain eta (2,) [-] a run uses: the
    file's, or, when it gives a ``reference_stiffness``, fitted to the run's ground per axis.

    * With a ``reference_damping`` too, on an axis whose ground keeps some stiffness: M, B and
      eta for which the adaptive loop on the run's mean ground has the roots it has on the
      reference ground (:func:`excavsim.control.impedance.matched_to_ground`). On a ground with
      the reference's B_e / K_e that is M and B scaled by the stiffness's ratio, eta kept
      (computed so, bit for bit: :func:`excavsim.control.impedance.ground_scaled`). On a
      ground stiffened with its damping kept eta falls: fixed, the loop loses the damping
      eta B_e / delta gave it (measured: paper-levelling-wellposed with K_e x 3, M and B x 3,
      y RMS 394 % of F_d).
    * Where no M, B, eta keep the roots (a ground softened with its damping kept), or without
      ``reference_damping``: M and B scaled by the larger of the mean stiffness's and the mean
      damping's ratios to the reference, eta kept. By the stiffness alone such a ground would
      raise the loop's high-frequency gain B_e / M (measured: K_e / 3 with B_e kept on
      realistic-levelling, x RMS 1330 %; paper-levelling-wellposed leaves the valid range).
    * On an axis whose ground vanishes at some time (its least stiffness 0 or less: the paper's
      own k_ey = 1000 (1 + sin) N/m) the ratio rule, only up: there nothing holds the tip while
      the ground is gone but M, and a lighter one runs away faster (measured on
      paper-levelling: scaled down on a ground 2-3x softer it reaches the bucket's end stop at
      9.2-9.5 s, fixed it completes).

    Measured elsewhere (docs/parts/controllers.md): with fixed M, B a ground 3x stiffer stops
    the paper architecture's run (relief pressure) and a ground 30x softer leaves its force far
    from F_d (x RMS 52 %); fitted, both track."""
    from excavsim.control.impedance import ground_scaled, matched_to_ground

    imp = scenario.controller.impedance
    mass, damping = np.asarray(imp.mass, dtype=float), np.asarray(imp.damping, dtype=float)
    eta = np.full(2, float(imp.adaptation_gain))
    if imp.reference_stiffness is None or not scenario.environment.enabled:
        return mass, damping, eta
    ref = np.asarray(imp.reference_stiffness, dtype=float)
    stiffness = np.array([mean_stiffness(scenario, axis) for axis in (0, 1)])
    factor = stiffness / ref
    vanishing = np.array([least_stiffness(scenario, axis) <= 0.0 for axis in (0, 1)])
    matched: list[tuple[float, float, float] | None] = [None, None]
    if imp.reference_damping is not None:
        ref_damping = np.asarray(imp.reference_damping, dtype=float)
        ground_damping = np.array([mean_damping(scenario, axis) for axis in (0, 1)])
        factor = np.maximum(factor, ground_damping / ref_damping)
        for axis in (0, 1):
            same_ratio = ground_damping[axis] * ref[axis] == ref_damping[axis] * stiffness[axis]
            if not (vanishing[axis] or same_ratio):
                matched[axis] = matched_to_ground(
                    mass[axis],
                    damping[axis],
                    eta[axis],
                    scenario.timing.control_period,
                    ref[axis],
                    ref_damping[axis],
                    stiffness[axis],
                    ground_damping[axis],
                )
    factor = np.where(vanishing, np.maximum(factor, 1.0), factor)
    mass_out, damping_out = ground_scaled(mass, damping, ref, ref * factor)
    for axis, found in enumerate(matched):
        if found is not None:
            mass_out[axis], damping_out[axis], eta[axis] = found
    return mass_out, damping_out, eta


def plants_for(scenario, axis: int) -> list[ForceLoopPlant]:
    """The loop of axis ``axis`` (0 x, 1 y) of a scenario's paper architecture at the extremes of
    its environment (the least and the largest stiffness of a time-varying one) and at the path's
    start, middle and end poses; the design must hold on every one."""
    from excavsim.model import kinematics

    ctrl = scenario.controller
    m = scenario.machine
    path = scenario.path_object()
    times = np.linspace(path.t0, path.t1, 3)
    points = np.asarray(path.position(times), dtype=float).reshape(-1, 2)
    poses = kinematics.inverse_batch(m, points, scenario.path.orientation)
    mass, damping, eta = impedance_for_ground(scenario)
    plants = []
    for pose in poses:
        ws = servo_bandwidth(m, ctrl.servo.proportional_gain, pose)
        for ke, be in ground_extremes(scenario, axis):
            plants.append(
                ForceLoopPlant(
                    mass=float(mass[axis]),
                    damping=float(damping[axis]),
                    stiffness=float(ke),
                    env_damping=float(be),
                    adaptation_gain=float(eta[axis]),
                    period=scenario.timing.control_period,
                    servo_bandwidth=ws,
                    sensor_cutoff=float(scenario.force_sensor.cutoff),
                )
            )
    return plants


def worst_of(found: list[LoopMargins]) -> LoopMargins:
    """The least gain and phase margins and the lowest crossover of several loops."""
    return LoopMargins(
        min(f.gain_margin_db for f in found),
        min(f.phase_margin_deg for f in found),
        float(np.nanmin([f.crossover for f in found])),
    )


def design_for(scenario) -> tuple[np.ndarray, list[LoopMargins]]:
    """k_F (2,) [1/s] for a scenario (the least of :func:`design_gain` over
    :func:`plants_for` of each axis) and the worst margins it gives per axis."""
    gains, worst = [], []
    for axis in (0, 1):
        plants = plants_for(scenario, axis)
        if not plants:
            raise ValueError("the environment has no stiffness: there is no force loop to design")
        gain = min(design_gain(p) for p in plants)
        gains.append(gain)
        worst.append(worst_of([margins(p, gain) for p in plants]))
    return np.asarray(gains), worst


def check_for(scenario, gain) -> list[str]:
    """Words for every axis whose loop with gains ``gain`` (2,) [1/s] misses 6 dB / 45 deg."""
    problems = []
    for axis, name in ((0, "x"), (1, "y")):
        if gain[axis] <= 0.0:
            continue
        for p in plants_for(scenario, axis):
            found = margins(p, float(gain[axis]))
            if not found.holds(6.0, 45.0):
                problems.append(
                    f"force loop {name}: k_F = {gain[axis]:g} 1/s leaves a gain margin of "
                    f"{found.gain_margin_db:.1f} dB and a phase margin of "
                    f"{found.phase_margin_deg:.0f} deg (K_e = {p.stiffness:g} N/m); "
                    "6 dB and 45 deg are wanted"
                )
                break
    return problems
