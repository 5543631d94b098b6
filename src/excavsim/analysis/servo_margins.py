"""Stability margins of the stroke servos: each cylinder's sampled loop, linearised along a path.

The loop of one cylinder at one pose (docs/parts/controllers.md, "Servo margins and design"):

* the controller is the linear PI of Eq. (15) about a still error (the NPI factor
  ``a / (a + edot^2)`` is 1 there), as the compiled tick computes it: the stroke is sampled at
  tick k, ``I_k = I_{k-1} + delta e_k`` and ``u_k = K_p e_k + K_i I_k`` at once (no computation
  delay), and u_k is held over [t_k, t_k + delta) while the plant's RK4 substeps run (a zero-order
  hold). So ``C(z) = K_p + K_i delta z / (z - 1)``;
* the plant is the linearised valve, cylinder and load of :func:`excavsim.model.hydraulics.linearise`
  at that pose: ``G(s) = K_vel / (s (s^2/omega_h^2 + 2 zeta_h s/omega_h + 1)
  (s^2/omega_v^2 + 2 zeta_v s/omega_v + 1))`` (paper Eq. 14, ``s G -> K_vel``), with K_vel of the
  direction the cylinder moves in on the path there (or the larger of both);
* ``L(z) = C(z) G_zoh(z)``, with ``G_zoh`` the exact zero-order-hold equivalent of G at the control
  period, so the sampling's phase loss is in the margins.

Neglected: the valve's square-root nonlinearity away from the operating point, saturation, the
NPI leak while the error moves, the coupling between cylinders through the arm's dynamics, and
every outer loop (the admittance and contour compensation move the stroke reference with the
measured force and tip). The K_ff feed-forward is outside the feedback loop.

The discretisation is done here with numpy (a matrix exponential of the plant's state space) so
that ``excavsim run`` can check a scenario without importing python-control and scipy;
``tests/test_servo_margins.py`` holds it equal to python-control's ``c2d`` and
``stability_margins``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from excavsim.model import hydraulics, kinematics, linkage
from excavsim.model.hydraulics import Direction
from excavsim.model.joints import JOINTS

if TYPE_CHECKING:  # types only: the scenario lives in a layer above
    from excavsim.config.scenario import Scenario
    from excavsim.model.machine import Machine

#: The margins the servos must keep at every pose (issue 9).
GAIN_MARGIN_DB = 6.0
PHASE_MARGIN_DEG = 45.0

#: Frequency points of the loop's response between ``OMEGA_MIN`` and the Nyquist frequency.
N_FREQUENCIES = 3000
OMEGA_MIN = 1e-3  # [rad/s]


# ------------------------------------------------------------------------------ the plant
@dataclass(frozen=True)
class StrokePlant:
    """The linearised command-to-stroke plant of one cylinder at one pose (SI)."""

    joint: int  # 0 boom, 1 arm, 2 bucket
    direction: Direction  # the metering edge K_vel belongs to
    K_vel: float  # steady stroke speed per volt [m/(s V)]
    omega_h: float  # hydraulic natural frequency [rad/s]
    zeta_h: float  # hydraulic damping [-]
    omega_v: float  # spool natural frequency [rad/s]
    zeta_v: float  # spool damping [-]
    M_eq: float  # joint inertia at the rod [kg] (for the report)
    area_head: float = math.nan  # A1 [m^2]: A1 p_L is the rod force (the pressure feedback)
    pf_gain: float = 0.0  # K_pf of the dynamic pressure feedback [V/Pa]; 0: off
    pf_cutoff: float = 0.0  # omega_pf, its high-pass corner [rad/s]

    def with_pressure_feedback(self, gain: float, cutoff: float) -> StrokePlant:
        """This plant with the dynamic pressure feedback ``(K_pf [V/Pa], omega_pf [rad/s])``
        closed around it (:func:`zero_order_hold`)."""
        return dataclasses.replace(self, pf_gain=float(gain), pf_cutoff=float(cutoff))

    def pressure_output(self) -> np.ndarray:
        """``c_p`` of the load pressure ``p_L = c_p x = (M_eq / A1) d(stroke rate)/dt`` [Pa]
        (Newton on the rod, friction and load changes neglected)."""
        c = np.zeros(5)
        c[3] = self.M_eq / self.area_head
        return c

    def equivalent_damping(self) -> float:
        """The analytic zeta_h with the pressure feedback above omega_pf, continuous time and the
        spool ideal: ``zeta_h + omega_h K_vel K_pf M_eq / (2 A1)``, i.e. K_ce -> K_ce + K_pf K_u K_q
        (K_vel A1 = K_u K_q extending) in the stroke-rate form of :meth:`state_space`."""
        if self.pf_gain == 0.0:
            return self.zeta_h
        return self.zeta_h + self.omega_h * self.K_vel * self.pf_gain * self.M_eq / (
            2.0 * self.area_head
        )

    def state_space(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(A, B, C)`` of G(s): states spool, spool rate, stroke rate, its rate, stroke."""
        wv, zv, wh, zh = self.omega_v, self.zeta_v, self.omega_h, self.zeta_h
        a = np.zeros((5, 5))
        a[0, 1] = 1.0
        a[1, 0], a[1, 1] = -(wv**2), -2.0 * zv * wv  # unit-gain spool (K_u folded into K_vel)
        a[2, 3] = 1.0
        a[3, 0], a[3, 2], a[3, 3] = wh**2 * self.K_vel, -(wh**2), -2.0 * zh * wh
        a[4, 2] = 1.0  # the stroke integrates its rate
        b = np.zeros(5)
        b[1] = wv**2
        c = np.zeros(5)
        c[4] = 1.0
        return a, b, c


def stroke_plant(
    machine: Machine, joint: int, q, direction: Direction | str = Direction.EXTEND
) -> StrokePlant:
    """:class:`StrokePlant` of cylinder ``joint`` at pose ``q`` [rad] (``hydraulics.linearise``)."""
    lin = hydraulics.linearise(machine, joint, q, direction)
    return StrokePlant(
        joint=lin.joint,
        direction=lin.direction,
        K_vel=lin.K_vel,
        omega_h=lin.omega_h,
        zeta_h=lin.zeta_h,
        omega_v=lin.omega_v,
        zeta_v=lin.zeta_v,
        M_eq=lin.M_eq,
        area_head=lin.area_head,
    )


def _expm(m: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring of a Taylor series (small dense matrices)."""
    norm = float(np.max(np.sum(np.abs(m), axis=1)))
    squarings = max(0, math.ceil(math.log2(norm / 0.25))) if norm > 0.25 else 0
    x = m / 2.0**squarings
    result = np.eye(m.shape[0])
    term = np.eye(m.shape[0])
    for k in range(1, 30):  # ||x|| <= 1/4: 0.25^30 / 30! is far below an ulp
        term = term @ x / k
        result = result + term
    for _ in range(squarings):
        result = result @ result
    return result


def zero_order_hold(plant: StrokePlant, period: float):
    """``(Ad, Bd, C)``: the plant sampled every ``period`` [s] with its input held (exact).

    With the dynamic pressure feedback on (``plant.pf_gain`` != 0) the sampled plant is the one
    from the PI's output to the stroke with the feedback closed, exactly as the tick computes it
    (control.pressure_feedback): p_L,k = c_p x_k, l_k = l_{k-1} + alpha (p_L,k - l_{k-1}),
    alpha = 1 - exp(-omega_pf delta), u_k = v_k - K_pf (1 - alpha)(c_p x_k - l_{k-1}); the state
    is ``(x_k, l_{k-1})``.
    """
    a, b, c = plant.state_space()
    n = a.shape[0]
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n] = a * period
    aug[:n, n] = b * period
    e = _expm(aug)
    ad, bd = e[:n, :n], e[:n, n]
    if plant.pf_gain == 0.0:
        return ad, bd, c
    cp = plant.pressure_output()
    alpha = 1.0 - math.exp(-plant.pf_cutoff * period)
    g = plant.pf_gain * (1.0 - alpha)
    ad2 = np.zeros((n + 1, n + 1))
    ad2[:n, :n] = ad - g * np.outer(bd, cp)
    ad2[:n, n] = g * bd
    ad2[n, :n] = alpha * cp
    ad2[n, n] = 1.0 - alpha
    return ad2, np.append(bd, 0.0), np.append(c, 0.0)


def hydraulic_damping(plant: StrokePlant, period: float) -> float:
    """The damping ratio of the least damped mode of the sampled plant (with its pressure
    feedback, the PI open): the smallest ``-Re s / |s|`` over its oscillatory poles
    ``s = ln(z) / delta``. The feedback couples the hydraulic mode with the spool's, so the two
    are not told apart; the smaller damping is the one that limits the loop."""
    ad, _, _ = zero_order_hold(plant, period)
    s = np.log(np.linalg.eigvals(ad).astype(complex)) / period
    s = s[np.imag(s) > 1e-9]
    if not len(s):
        return 1.0  # no oscillatory pole left: over-damped
    return float(np.min(-s.real / np.abs(s)))


def frequencies(period: float, n: int = N_FREQUENCIES) -> np.ndarray:
    """The frequency grid [rad/s]: log-spaced from OMEGA_MIN to the Nyquist frequency pi/period."""
    return np.logspace(math.log10(OMEGA_MIN), math.log10(math.pi / period), n)


def discrete_transfer_function(plant: StrokePlant, period: float) -> tuple[np.ndarray, np.ndarray]:
    """``(num, den)`` of ``G_zoh(z)``, coefficients in descending powers of z.

    SISO identity: ``det(zI - Ad + Bd C) = det(zI - Ad) (1 + C (zI - Ad)^-1 Bd)``, so the numerator
    is the difference of the two characteristic polynomials.
    """
    ad, bd, c = zero_order_hold(plant, period)
    den = np.poly(ad).real
    num = np.poly(ad - np.outer(bd, c)).real - den
    return num, den


def plant_response(plant: StrokePlant, period: float, omega: np.ndarray) -> np.ndarray:
    """``G_zoh(e^{j omega period})`` [m/V] at the frequencies ``omega`` [rad/s]."""
    num, den = discrete_transfer_function(plant, period)
    z = np.exp(1j * np.asarray(omega, dtype=float) * period)
    return np.polyval(num, z) / np.polyval(den, z)


def pi_response(kp, ki, period: float, omega: np.ndarray) -> np.ndarray:
    """``C(e^{j omega period}) = K_p + K_i delta z / (z - 1)`` [V/m]; broadcasts kp, ki."""
    z = np.exp(1j * np.asarray(omega, dtype=float) * period)
    return np.asarray(kp, dtype=float)[..., None] + np.asarray(ki, dtype=float)[
        ..., None
    ] * period * z / (z - 1.0)


def closed_loop_matrix(plant: StrokePlant, kp: float, ki: float, period: float) -> np.ndarray:
    """The sampled closed loop's state matrix, state ``(x_k, I_{k-1})`` (reference zero; without
    the integral when K_i = 0)."""
    ad, bd, c = zero_order_hold(plant, period)
    n = ad.shape[0]
    m = np.zeros((n + 1, n + 1))
    m[:n, :n] = ad - (kp + ki * period) * np.outer(bd, c)
    m[:n, n] = ki * bd
    m[n, :n] = -period * c
    m[n, n] = 1.0
    return m if ki != 0.0 else m[:n, :n]  # K_i = 0: the integral is not in the loop


def is_stable(plant: StrokePlant, kp: float, ki: float, period: float) -> bool:
    """True when every pole of the sampled closed loop lies inside the unit circle."""
    poles = np.linalg.eigvals(closed_loop_matrix(plant, kp, ki, period))
    return bool(np.max(np.abs(poles)) < 1.0)


# ------------------------------------------------------------------------------ the margins
@dataclass(frozen=True)
class LoopMargins:
    """Margins of one sampled loop (one cylinder at one pose).

    ``gain_margin_db``: by how much K_p and K_i together may grow before the loop goes unstable
    [dB] (+inf when never); when the nominal loop is unstable, negative: by how much they must
    shrink. ``gain_reduction_margin_db``: by how much they may shrink (+inf when never: a
    conditionally stable loop has a finite one). ``phase_margin_deg``: over all gain crossovers, the
    one of smallest magnitude (the least phase lag or lead that brings L to -1, python-control's
    choice) [deg]. ``crossover``: the first gain crossover, ``phase_crossover`` the frequency of
    the gain margin, ``bandwidth`` the first -3 dB frequency of ``L / (1 + L)`` [rad/s] (nan when
    none below the Nyquist frequency).
    """

    stable: bool
    gain_margin_db: float
    gain_reduction_margin_db: float
    phase_margin_deg: float
    crossover: float
    phase_crossover: float
    bandwidth: float

    def holds(
        self, gain_margin_db: float = GAIN_MARGIN_DB, phase_margin_deg: float = PHASE_MARGIN_DEG
    ) -> bool:
        """True when the loop is stable and keeps both margins (both ways for the gain)."""
        return (
            self.stable
            and self.gain_margin_db >= gain_margin_db
            and self.gain_reduction_margin_db >= gain_margin_db
            and self.phase_margin_deg >= phase_margin_deg
        )


def _crossings(f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Indices i and fractions w of the sign changes of ``f`` between points i and i + 1."""
    s = np.signbit(f)
    i = np.flatnonzero(s[:-1] != s[1:])
    w = f[i] / (f[i] - f[i + 1])
    return i, w


def _interp_log(omega: np.ndarray, i: np.ndarray, w: np.ndarray) -> np.ndarray:
    lw = np.log(omega)
    return np.exp(lw[i] + w * (lw[i + 1] - lw[i]))


def scaled_margins(loop: np.ndarray, omega: np.ndarray, scale) -> tuple[np.ndarray, ...]:
    """Margins of ``k L(omega)`` for every factor k of ``scale``, from one response ``L``.

    The phase crossovers do not move with k, so they are found once; the gain crossovers are
    found per k. Returns arrays shaped like ``scale``: upper GM [dB], gain-reduction margin [dB],
    PM [deg] (the crossover of smallest magnitude), first gain crossover [rad/s] (nan: none) and
    the frequency of the upper GM [rad/s] (nan: none). They are margins only where the loop
    k L closes stable (:func:`is_stable`).
    """
    k_db = 20.0 * np.log10(np.atleast_1d(np.asarray(scale, dtype=float)))
    mag_db = 20.0 * np.log10(np.abs(loop))
    phase = np.degrees(np.unwrap(np.angle(loop)))
    phase -= 360.0 * math.floor((phase[0] + 360.0) / 360.0)  # start in [-360, 0): about -180
    # phase crossovers: the phase passes -180 - 360 k
    turns = np.floor((phase + 180.0) / 360.0)
    i = np.flatnonzero(turns[:-1] != turns[1:])
    line = 360.0 * np.maximum(turns[i], turns[i + 1]) - 180.0
    w = (line - phase[i]) / (phase[i + 1] - phase[i])
    pc_db = mag_db[i] + w * (mag_db[i + 1] - mag_db[i])
    pc_w = _interp_log(omega, i, w)
    end = loop[-1]  # z = -1: the response is real there
    if end.real < 0.0 and abs(end.imag) <= 1e-9 * abs(end):
        pc_db = np.append(pc_db, mag_db[-1])
        pc_w = np.append(pc_w, omega[-1])
    at = pc_db[None, :] + k_db[:, None]  # (n_k, n_pc) |k L| at the phase crossovers [dB]
    below = at < 0.0
    nearest = np.where(below, at, -np.inf)
    j = np.argmax(nearest, axis=1) if at.shape[1] else np.zeros(len(k_db), dtype=int)
    any_below = below.any(axis=1)
    upper = np.where(any_below, -nearest.max(axis=1, initial=-np.inf), np.inf)
    phase_crossover = np.where(any_below, pc_w[j] if len(pc_w) else np.nan, np.nan)
    lower = np.where(~below, at, np.inf).min(axis=1, initial=np.inf)
    # gain crossovers: |k L| passes 1
    m = mag_db[None, :] + k_db[:, None]
    s = np.signbit(m)
    cross = s[:, :-1] != s[:, 1:]  # (n_k, n_w - 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = m[:, :-1] / (m[:, :-1] - m[:, 1:])
    ph = phase[None, :-1] + frac * (phase[1:] - phase[:-1])[None, :]
    pms = (ph + 360.0) % 360.0 - 180.0  # each crossover's 180 + phase, in [-180, 180)
    size = np.where(cross, np.abs(pms), np.inf)
    best = np.argmin(size, axis=1)
    has = cross.any(axis=1)
    rows = np.arange(len(k_db))
    pm = np.where(has, pms[rows, best], np.inf)
    first = np.argmax(cross, axis=1)
    lw = np.log(omega)
    f0 = frac[rows, first]
    crossover = np.where(has, np.exp(lw[first] + f0 * (lw[first + 1] - lw[first])), np.nan)
    return upper, lower, pm, crossover, phase_crossover


def _bandwidth(loop: np.ndarray, omega: np.ndarray) -> float:
    """The first frequency where ``|L / (1 + L)|`` is 3 dB down [rad/s], nan when none."""
    t_db = 20.0 * np.log10(np.abs(loop / (1.0 + loop))) + 10.0 * math.log10(2.0)
    i, w = _crossings(t_db)
    return float(_interp_log(omega, i[:1], w[:1])[0]) if len(i) else math.nan


def _stable_scale(plant: StrokePlant, kp: float, ki: float, period: float) -> float:
    """The largest factor k < 1 on K_p and K_i with a stable loop (bisection in log k), or 0."""
    lo, hi = math.log(1e-6), 0.0
    if not is_stable(plant, kp * math.exp(lo), ki * math.exp(lo), period):
        return 0.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if is_stable(plant, kp * math.exp(mid), ki * math.exp(mid), period):
            lo = mid
        else:
            hi = mid
    return math.exp(lo)


def loop_margins(
    plant: StrokePlant,
    kp: float,
    ki: float,
    period: float,
    response: np.ndarray | None = None,
    omega: np.ndarray | None = None,
) -> LoopMargins:
    """:class:`LoopMargins` of the PI ``(kp [V/m], ki [V/(m s)])`` at ``period`` [s] on ``plant``.

    ``response`` (the plant's :func:`plant_response` on ``omega``) may be given to save its
    computation when many gains are tried on one plant.
    """
    if omega is None:
        omega = frequencies(period)
    if response is None:
        response = plant_response(plant, period, omega)
    loop = pi_response(kp, ki, period, omega) * response
    upper_a, lower_a, pm_a, crossover_a, phase_crossover_a = scaled_margins(loop, omega, 1.0)
    upper, lower, pm = float(upper_a[0]), float(lower_a[0]), float(pm_a[0])
    crossover, phase_crossover = float(crossover_a[0]), float(phase_crossover_a[0])
    bandwidth = _bandwidth(loop, omega)
    stable = is_stable(plant, kp, ki, period)
    if not stable:
        k = _stable_scale(plant, kp, ki, period)
        upper = 20.0 * math.log10(k) if k > 0.0 else -math.inf
    return LoopMargins(stable, upper, lower, pm, crossover, phase_crossover, bandwidth)


# ------------------------------------------------------------------------------ poses of a task
@dataclass(frozen=True, eq=False)
class TaskPoses:
    """Poses a scenario's servos work at, with the direction each cylinder moves in there.

    ``fraction`` (N,) of the path's length [-] (0 for a stroke step), ``tip`` (N, 2) [m] (NaN for
    a stroke step), ``q`` (N, 3) [rad], ``directions`` (N, 3) of ``"extend"``, ``"retract"`` or
    ``"both"`` (a cylinder that does not move there: the worse of the two is taken).
    """

    fraction: np.ndarray
    tip: np.ndarray
    q: np.ndarray
    directions: np.ndarray


def _directions(strokes: np.ndarray) -> np.ndarray:
    """Per pose and cylinder the direction of travel: central differences along the samples."""
    d = np.gradient(strokes, axis=0) if len(strokes) > 1 else np.zeros_like(strokes)
    out = np.full(strokes.shape, "both", dtype=object)
    out[d > 1e-9] = Direction.EXTEND.value
    out[d < -1e-9] = Direction.RETRACT.value
    return out


def task_poses(scenario: Scenario, n_poses: int = 51) -> TaskPoses:
    """``n_poses`` poses equally spaced along the scenario's tip path, both ends included (the
    inverse kinematics of the path points); a stroke step: its pose, the stepped cylinder moving
    the step's way and the others holding."""
    machine = scenario.machine
    step = scenario.stroke_step
    if step is not None:
        q = np.asarray(step.pose, dtype=float).reshape(1, 3)
        directions = np.full((1, 3), "both", dtype=object)
        directions[0, step.joint] = (
            Direction.EXTEND.value if step.size > 0.0 else Direction.RETRACT.value
        )
        return TaskPoses(np.zeros(1), np.full((1, 2), np.nan), q, directions)
    if n_poses < 2:
        raise ValueError(f"task_poses: n_poses must be >= 2, got {n_poses}")
    path = scenario.path_object()
    assert path is not None  # a Cartesian task has a path
    t = np.linspace(path.t0, path.t1, 4001)
    dense = np.asarray(path.position(t), dtype=float).reshape(-1, 2)
    length = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(dense, axis=0).T))])
    fraction = np.linspace(0.0, 1.0, n_poses)
    tip = np.column_stack([np.interp(fraction * length[-1], length, dense[:, k]) for k in range(2)])
    q = kinematics.inverse_batch(machine, tip, scenario.path.orientation)
    strokes = np.array([linkage.stroke(machine, qi) for qi in q])
    return TaskPoses(fraction, tip, q, _directions(strokes))


# ------------------------------------------------------------------------------ along a task
@dataclass(frozen=True, eq=False)
class ServoMargins:
    """The margins of the three stroke servos at every pose of a task.

    ``margins[i][j]``: :class:`LoopMargins` of cylinder j at pose i; ``plants[i][j]`` the
    :class:`StrokePlant` that gave them (for ``"both"``, the direction with the smaller margins).
    """

    poses: TaskPoses
    proportional_gain: np.ndarray  # (3,) [V/m]
    integral_gain: np.ndarray  # (3,) [V/(m s)]
    period: float
    margins: tuple[tuple[LoopMargins, ...], ...]
    plants: tuple[tuple[StrokePlant, ...], ...]

    def column(self, joint: int, name: str) -> np.ndarray:
        """One field of :class:`LoopMargins` along the poses, for cylinder ``joint``."""
        return np.array([float(getattr(row[joint], name)) for row in self.margins])

    def worst(self, joint: int) -> tuple[int, LoopMargins]:
        """(pose index, margins) of the pose where cylinder ``joint`` is closest to failing."""
        score = [_shortfall(row[joint]) for row in self.margins]
        i = int(np.argmax(score))
        return i, self.margins[i][joint]

    def holds(
        self, gain_margin_db: float = GAIN_MARGIN_DB, phase_margin_deg: float = PHASE_MARGIN_DEG
    ) -> bool:
        """True when every cylinder keeps both margins at every pose."""
        return all(m.holds(gain_margin_db, phase_margin_deg) for row in self.margins for m in row)

    def violations(
        self, gain_margin_db: float = GAIN_MARGIN_DB, phase_margin_deg: float = PHASE_MARGIN_DEG
    ) -> list[str]:
        """One text per cylinder that misses a margin somewhere: where and by how much."""
        out = []
        for j in range(3):
            i, m = self.worst(j)
            if m.holds(gain_margin_db, phase_margin_deg):
                continue
            out.append(f"{JOINTS[j]} {describe(m)} at {self.where(i)}")
        return out

    def where(self, i: int) -> str:
        """The pose i as a text: the tip point of a path, the joint angles of a stroke step."""
        tip = self.poses.tip[i]
        if np.all(np.isfinite(tip)):
            return f"tip ({tip[0]:.2f}, {tip[1]:.2f}) m"
        return "pose (" + ", ".join(f"{math.degrees(v):.1f}" for v in self.poses.q[i]) + ") deg"

    def rows(self) -> list[dict[str, object]]:
        """One row per pose and cylinder (for a table)."""
        out: list[dict[str, object]] = []
        for i, row in enumerate(self.margins):
            for j, m in enumerate(row):
                p = self.plants[i][j]
                out.append(
                    {
                        "pose": i,
                        "path_fraction": float(self.poses.fraction[i]),
                        "tip_x_m": float(self.poses.tip[i, 0]),
                        "tip_y_m": float(self.poses.tip[i, 1]),
                        "cylinder": JOINTS[j],
                        "direction": p.direction.value,
                        "K_p_V_per_m": float(self.proportional_gain[j]),
                        "K_i_V_per_m_s": float(self.integral_gain[j]),
                        "K_vel_m_per_s_V": p.K_vel,
                        "M_eq_kg": p.M_eq,
                        "omega_h_rad_s": p.omega_h,
                        "zeta_h": p.zeta_h,
                        "K_pf_V_per_Pa": p.pf_gain,
                        "zeta_with_pressure_feedback": hydraulic_damping(p, self.period),
                        "stable": m.stable,
                        "gain_margin_dB": m.gain_margin_db,
                        "gain_reduction_margin_dB": m.gain_reduction_margin_db,
                        "phase_margin_deg": m.phase_margin_deg,
                        "crossover_rad_s": m.crossover,
                        "phase_crossover_rad_s": m.phase_crossover,
                        "bandwidth_rad_s": m.bandwidth,
                    }
                )
        return out


def _shortfall(m: LoopMargins) -> float:
    """How far a loop is from failing, larger is worse (unstable loops worst of all)."""
    if not m.stable:
        return 1e6 - m.gain_margin_db
    gm = min(m.gain_margin_db, m.gain_reduction_margin_db)
    return max(
        (GAIN_MARGIN_DB - gm) / GAIN_MARGIN_DB,
        (PHASE_MARGIN_DEG - m.phase_margin_deg) / PHASE_MARGIN_DEG,
    )


def describe(m: LoopMargins) -> str:
    """``GM 0.8 dB, PM 8 deg`` (or ``unstable (gains 2.1 dB too high)``)."""
    if not m.stable:
        return f"unstable (K_p, K_i {-m.gain_margin_db:.1f} dB too high)"
    gm = min(m.gain_margin_db, m.gain_reduction_margin_db)
    return f"GM {gm:.1f} dB, PM {m.phase_margin_deg:.0f} deg"


def _worse(a: LoopMargins, b: LoopMargins) -> bool:
    """True when margins ``a`` are worse than ``b``."""
    return _shortfall(a) > _shortfall(b)


def pose_plants(
    machine: Machine, q, direction, pressure_feedback_gain=0.0, pressure_feedback_cutoff=0.0
) -> list[list[StrokePlant]]:
    """The plants of the three cylinders at pose q: one per cylinder, two for ``"both"``
    (``direction`` may also be a (3,) array of directions); with the dynamic pressure feedback
    ``(K_pf (3,) [V/Pa], omega_pf [rad/s])`` closed around them when K_pf != 0."""
    dirs = np.broadcast_to(np.asarray(direction, dtype=object), (3,))
    kpf = np.broadcast_to(np.asarray(pressure_feedback_gain, dtype=float), (3,))
    out = []
    for j in range(3):
        if dirs[j] == "both":
            row = [stroke_plant(machine, j, q, d) for d in Direction]
        else:
            row = [stroke_plant(machine, j, q, dirs[j])]
        if kpf[j] != 0.0:
            row = [p.with_pressure_feedback(kpf[j], pressure_feedback_cutoff) for p in row]
        out.append(row)
    return out


def margins_at(
    machine: Machine,
    poses: TaskPoses,
    proportional_gain,
    integral_gain,
    period: float,
    direction: str = "path",
    pressure_feedback_gain=0.0,
    pressure_feedback_cutoff: float = 0.0,
) -> ServoMargins:
    """The margins of the three servos at every pose (``direction="both"``: K_vel of either edge,
    the worse margins; ``"path"``: the direction of travel of :class:`TaskPoses`), with the
    dynamic pressure feedback ``(K_pf (3,) [V/Pa], omega_pf [rad/s])`` closed (0: off)."""
    kp = np.broadcast_to(np.asarray(proportional_gain, dtype=float), (3,)).copy()
    ki = np.broadcast_to(np.asarray(integral_gain, dtype=float), (3,)).copy()
    kpf = np.broadcast_to(np.asarray(pressure_feedback_gain, dtype=float), (3,)).copy()
    omega = frequencies(period)
    margins, plants = [], []
    for i, q in enumerate(poses.q):
        dirs = poses.directions[i] if direction == "path" else np.full(3, "both", dtype=object)
        row_m, row_p = [], []
        for j, candidates in enumerate(
            pose_plants(machine, q, dirs, kpf, pressure_feedback_cutoff)
        ):
            best: tuple[LoopMargins, StrokePlant] | None = None
            for p in candidates:
                m = loop_margins(p, float(kp[j]), float(ki[j]), period, omega=omega)
                if best is None or _worse(m, best[0]):
                    best = (m, p)
            assert best is not None
            row_m.append(best[0])
            row_p.append(best[1])
        margins.append(tuple(row_m))
        plants.append(tuple(row_p))
    return ServoMargins(poses, kp, ki, period, tuple(margins), tuple(plants))


def servo_margins(
    scenario: Scenario,
    n_poses: int = 51,
    proportional_gain=None,
    integral_gain=None,
    direction: str = "path",
) -> ServoMargins:
    """The margins of a scenario's stroke servos along its path (its gains unless given).

    Parameters
    ----------
    scenario : the scenario (its machine, control period, task and [controller.servo])
    n_poses : poses equally spaced along the tip path, both ends included (a stroke step has one)
    proportional_gain, integral_gain : (3,) K_p [V/m], K_i [V/(m s)] instead of the scenario's
    direction : ``"path"`` (K_vel of the direction of travel at each pose, the worse of both
        where a cylinder is still) or ``"both"`` (the worse of both everywhere)
    """
    if direction not in ("path", "both"):
        raise ValueError(f"servo_margins: direction must be 'path' or 'both', got {direction!r}")
    sv = scenario.controller.servo
    kp = sv.proportional_gain if proportional_gain is None else proportional_gain
    ki = sv.integral_gain if integral_gain is None else integral_gain
    return margins_at(
        scenario.machine,
        task_poses(scenario, n_poses),
        kp,
        ki,
        scenario.timing.control_period,
        direction,
        sv.pressure_feedback_gain,
        sv.pressure_feedback_cutoff,
    )
