"""Stroke-servo gains designed from the linearised loops along a task, for given margins.

Per cylinder, one set (K_p, K_i) for the whole path (docs/parts/controllers.md, "Servo margins
and design"):

* **constraints**, at every pose of :func:`~excavsim.analysis.servo_margins.task_poses` (with
  K_vel of the direction of travel there, both where the cylinder is still): the sampled loop of
  :mod:`~excavsim.analysis.servo_margins` closes stable, its gain margin (both ways) is at least
  ``gain_margin_db`` and its phase margin at least ``phase_margin_deg``; and the PI corner
  ``omega_i = K_i / K_p`` lies within ``corner_ratio`` (4: two octaves) below the worst pose's
  crossover, so that the integral removes load errors on the loop's own time scale;
* **objective**: the largest gain crossover at the worst pose (the smallest crossover along the
  path), i.e. the fastest loop the margins allow everywhere;
* **search**: a grid over omega_i (log-spaced, 0.1-100 1/s) and K_p (log-spaced), refined around
  the best point. At one omega_i, scaling K_p moves only the gain crossovers, so a whole column
  of K_p costs one frequency response per pose (:func:`~excavsim.analysis.servo_margins.scaled_margins`).
* ``K_ff = 1 / (K_i K_vel)`` (docs/basis.md §5; 0 with the valve feed-forward, which is the
  velocity feed-forward then) with K_vel at the path's first pose, of the
  direction the cylinder moves in over the task (a unit velocity feed-forward); a cylinder that
  does not move keeps the scenario's ``K_i K_ff``.

With ``pressure_feedback=True`` the dynamic pressure feedback (control.pressure_feedback [A]) is
designed first, per cylinder, and the PI on the plants with it closed
(docs/parts/controllers.md, "Dynamic pressure feedback"):

* ``omega_pf``: each of ``PF_CUTOFF_FRACTIONS`` (0.2, 0.5, 1, 2) times the lowest omega_h of the
  three cylinders along the path is tried (one cutoff serves all three), with the K_pf below and
  the PI designed on it; the cutoff whose slowest cylinder has the highest worst crossover wins
  (a low corner removes a steady load pressure sooner, a high one adds less phase lag near an
  omega_h close to the spool's: the arm's damping needs about omega_h, the boom's less);
* ``K_pf``: the smallest value of a log grid for which the least damped mode of the sampled
  plant with the feedback (:func:`~excavsim.analysis.servo_margins.hydraulic_damping`, the PI
  open) has ``zeta >= PF_TARGET_DAMPING`` (0.3) at every pose; when no value reaches it, the one
  with the largest worst damping, if that is at least ``PF_MIN_GAIN`` (1.5) times the damping
  without feedback; otherwise 0 (the spool, omega_v, is too slow against that cylinder's omega_h
  for the feedback to damp it).

When no grid point satisfies the constraints at every pose, the cylinder's design fails: it is
reported (:attr:`CylinderDesign.reason`) and its gains are left as they were. Gain scheduling on
the pose would need a controller with gains that vary along the path, which the servo does not
have.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from decimal import ROUND_DOWN, Decimal
from typing import TYPE_CHECKING

import numpy as np

from excavsim.analysis import servo_margins as sm
from excavsim.model import hydraulics, linkage
from excavsim.model.hydraulics import Direction
from excavsim.model.joints import JOINTS

if TYPE_CHECKING:  # types only: the scenario lives in a layer above
    from excavsim.config.scenario import Scenario

#: The PI corner omega_i = K_i/K_p lies at least the worst crossover / CORNER_RATIO.
CORNER_RATIO = 4.0
_CORNERS = np.logspace(-1.0, 2.0, 16)  # omega_i grid [1/s]
_GAINS = np.logspace(-1.0, 4.0, 101)  # K_p grid [V/m]
_DESIGN_FREQUENCIES = 800  # frequency points per response while searching
_SUBSET = 5  # the search starts on every 5th pose and adds the poses that then fail
#: The dynamic pressure feedback's design (pressure_feedback=True): target damping of the least
#: damped mode, the cutoff as a fraction of the lowest omega_h, the smallest worthwhile gain in
#: damping, and the grid of K_pf [V/Pa].
PF_TARGET_DAMPING = 0.3
PF_CUTOFF_FRACTIONS = (0.2, 0.5, 1.0, 2.0)
PF_MIN_GAIN = 1.5
_PF_GAINS = np.logspace(-9.0, -6.0, 31)


@dataclass(frozen=True)
class CylinderDesign:
    """The design of one cylinder's servo.

    ``feasible``: a single (K_p, K_i) keeps the margins at every pose; otherwise ``reason`` says
    why and the gains are the scenario's own. ``crossover``: the worst pose's gain crossover of
    the design [rad/s].
    """

    joint: int
    feasible: bool
    proportional_gain: float  # [V/m]
    integral_gain: float  # [V/(m s)]
    feedforward_gain: float  # [s^2]
    velocity_gain: float  # K_vel the feed-forward is scaled with [m/(s V)], nan: kept
    crossover: float  # [rad/s]
    reason: str


@dataclass(frozen=True, eq=False)
class ServoDesign:
    """The designed servos of a scenario: per cylinder, and the margins along the path."""

    cylinders: tuple[CylinderDesign, ...]
    margins: sm.ServoMargins  # of the designed gains
    before: sm.ServoMargins  # of the scenario's gains
    gain_margin_db: float
    phase_margin_deg: float
    #: (3,) K_pf [V/Pa] and omega_pf [rad/s] of the design (the scenario's when not designed)
    pressure_feedback_gain: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    pressure_feedback_cutoff: float = 0.0
    #: (3,) worst damping of the least damped mode along the path without / with the feedback
    damping_before: np.ndarray = dataclasses.field(default_factory=lambda: np.full(3, np.nan))
    damping_after: np.ndarray = dataclasses.field(default_factory=lambda: np.full(3, np.nan))

    @property
    def proportional_gain(self) -> np.ndarray:
        return np.array([c.proportional_gain for c in self.cylinders])

    @property
    def integral_gain(self) -> np.ndarray:
        return np.array([c.integral_gain for c in self.cylinders])

    @property
    def feedforward_gain(self) -> np.ndarray:
        return np.array([c.feedforward_gain for c in self.cylinders])

    @property
    def feasible(self) -> bool:
        """True when one set of gains holds the margins along the path for every cylinder."""
        return all(c.feasible for c in self.cylinders)


def _round_down(x: float, digits: int = 3) -> float:
    """``x`` to ``digits`` significant figures, rounded towards zero, as the float nearest that
    decimal (84.1, not 84.10000000000001: the value a file of it reads back)."""
    if x == 0.0 or not math.isfinite(x):
        return x
    exponent = Decimal(repr(x)).adjusted() - digits + 1
    return float(Decimal(repr(x)).quantize(Decimal(f"1e{exponent}"), rounding=ROUND_DOWN))


def _column(responses, omega, corner, gains, period, gm_db, pm_deg):
    """For one corner omega_i and every K_p of ``gains``: margins hold at every pose (bool) and
    the worst pose's crossover [rad/s]."""
    ok = np.ones(len(gains), dtype=bool)
    worst = np.full(len(gains), np.inf)  # meaningful where ok only
    pi = sm.pi_response(1.0, corner, period, omega)
    for r in responses:
        live = np.flatnonzero(ok)  # a gain that failed at one pose is out: not evaluated again
        upper, lower, pm, crossover, _ = sm.scaled_margins(pi * r, omega, gains[live])
        ok[live] = (upper >= gm_db) & (lower >= gm_db) & (pm >= pm_deg) & np.isfinite(crossover)
        worst[live] = np.minimum(worst[live], np.where(np.isfinite(crossover), crossover, 0.0))
        if not ok.any():
            break
    return ok, worst


def _best_in_column(ok, worst, corner, corner_ratio):
    """Index of the largest feasible K_p in the first feasible run from below (the loop is
    stable from small gains up to there), with the corner constraint; None when none."""
    allowed = ok & (corner * corner_ratio >= worst)
    run = np.flatnonzero(ok)
    if not len(run):
        return None
    end = run[0]
    while end + 1 < len(ok) and ok[end + 1]:
        end += 1
    candidates = [k for k in range(run[0], end + 1) if allowed[k]]
    return candidates[-1] if candidates else None


def _stable_everywhere(plants, kp, ki, period) -> bool:
    return all(sm.is_stable(p, kp, ki, period) for p in plants)


def _search(plants, period, gm_db, pm_deg, corner_ratio):
    """The grid search of :func:`design_cylinder` on ``plants``: ``(K_p, K_i, crossover)``."""
    omega = sm.frequencies(period, _DESIGN_FREQUENCIES)
    responses = [sm.plant_response(p, period, omega) for p in plants]

    def search(corners, gains):
        best = None
        for c in corners:
            ok, worst = _column(responses, omega, c, gains, period, gm_db, pm_deg)
            k = _best_in_column(ok, worst, c, corner_ratio)
            if k is None or (best is not None and worst[k] <= best[2]):
                continue
            if _stable_everywhere(plants, gains[k], gains[k] * c, period):
                best = (float(gains[k]), float(c), float(worst[k]))
        return best

    coarse = search(_CORNERS, _GAINS)
    if coarse is None:
        return None
    kp0, c0, _ = coarse
    step_c = math.log10(_CORNERS[1] / _CORNERS[0])
    step_k = math.log10(_GAINS[1] / _GAINS[0])
    fine = search(c0 * np.logspace(-step_c, step_c, 11), kp0 * np.logspace(-step_k, step_k, 21))
    kp, c, crossover = fine if fine is not None and fine[2] >= coarse[2] else coarse
    return kp, kp * c, crossover


def design_cylinder(
    plants: list[sm.StrokePlant],
    period: float,
    gain_margin_db: float = sm.GAIN_MARGIN_DB,
    phase_margin_deg: float = sm.PHASE_MARGIN_DEG,
    corner_ratio: float = CORNER_RATIO,
) -> tuple[float, float, float] | None:
    """``(K_p, K_i, worst crossover)`` keeping the margins on every plant (one cylinder's loops at
    the poses of a task), the largest worst crossover; None when no grid point does.

    The search runs on every ``_SUBSET``-th plant first; the plants where the result then misses
    a margin (on the full frequency grid) join, and it runs again. A design that misses a margin
    only by the search grid's resolution is scaled down (K_p and K_i by 1 % steps, at most 10 %).
    """
    active = sorted(set(range(0, len(plants), _SUBSET)) | {len(plants) - 1})
    while True:
        found = _search(
            [plants[i] for i in active], period, gain_margin_db, phase_margin_deg, corner_ratio
        )
        if found is None:
            return None
        kp, ki, crossover = found
        for _ in range(11):
            margins = [sm.loop_margins(p, kp, ki, period) for p in plants]
            failing = [
                i for i, m in enumerate(margins) if not m.holds(gain_margin_db, phase_margin_deg)
            ]
            if not failing or any(i not in active for i in failing):
                break
            kp, ki = 0.99 * kp, 0.99 * ki
        if not failing:
            return kp, ki, min(m.crossover for m in margins)
        new = [i for i in failing if i not in active]
        if not new:
            return None
        active = sorted(set(active) | set(new))


def design_pressure_feedback(
    plants: list[sm.StrokePlant],
    period: float,
    cutoff: float,
    target: float = PF_TARGET_DAMPING,
) -> tuple[float, float, float]:
    """``(K_pf [V/Pa], worst damping without, worst damping with)`` for one cylinder's plants
    along a path (the rule of the module docstring)."""

    def worst(gain: float) -> float:
        return min(
            sm.hydraulic_damping(p.with_pressure_feedback(gain, cutoff) if gain else p, period)
            for p in plants
        )

    base = worst(0.0)
    best_gain, best_zeta = 0.0, base
    for gain in _PF_GAINS:
        z = worst(float(gain))
        if z >= target:
            return float(f"{gain:.3g}"), base, z
        if z > best_zeta:
            best_gain, best_zeta = float(gain), z
    if best_gain and best_zeta >= PF_MIN_GAIN * max(base, 1e-12):
        return float(f"{best_gain:.3g}"), base, best_zeta
    return 0.0, base, base


def _task_directions(scenario: Scenario, poses: sm.TaskPoses) -> list[Direction | None]:
    """The direction each cylinder moves in over the task (None: it does not move)."""
    step = scenario.stroke_step
    if step is not None:
        out: list[Direction | None] = [None, None, None]
        out[step.joint] = Direction.EXTEND if step.size > 0.0 else Direction.RETRACT
        return out
    machine = scenario.machine
    first, last = linkage.stroke(machine, poses.q[0]), linkage.stroke(machine, poses.q[-1])
    change = np.asarray(last) - np.asarray(first)
    return [
        None if abs(d) < 1e-6 else (Direction.EXTEND if d > 0.0 else Direction.RETRACT)
        for d in change
    ]


def design_servo(
    scenario: Scenario,
    n_poses: int = 51,
    gain_margin_db: float = sm.GAIN_MARGIN_DB,
    phase_margin_deg: float = sm.PHASE_MARGIN_DEG,
    direction: str = "path",
    corner_ratio: float = CORNER_RATIO,
    pressure_feedback: bool = False,
) -> ServoDesign:
    """Design K_p, K_i, K_ff of each stroke servo of ``scenario`` for the margins along its path.

    ``pressure_feedback``: design the dynamic pressure feedback's K_pf and omega_pf first and the
    PI with it (False: the scenario's own K_pf, omega_pf are kept and designed around).
    See the module docstring for the constraints, the objective and K_ff; ``direction`` as
    :func:`~excavsim.analysis.servo_margins.servo_margins`. The gains are rounded down to three
    significant figures (kept unrounded when rounding would lose a margin).
    """
    if direction not in ("path", "both"):
        raise ValueError(f"design_servo: direction must be 'path' or 'both', got {direction!r}")
    machine = scenario.machine
    period = scenario.timing.control_period
    poses = sm.task_poses(scenario, n_poses)
    sv = scenario.controller.servo
    before = sm.margins_at(
        machine,
        poses,
        sv.proportional_gain,
        sv.integral_gain,
        period,
        direction,
        sv.pressure_feedback_gain,
        sv.pressure_feedback_cutoff,
    )
    bare = []
    for i, q in enumerate(poses.q):
        dirs = poses.directions[i] if direction == "path" else np.full(3, "both", dtype=object)
        bare.append(sm.pose_plants(machine, q, dirs))
    per_cylinder = [[p for row in bare for p in row[j]] for j in range(3)]  # without feedback
    kpf = np.array(sv.pressure_feedback_gain, dtype=float)
    cutoff = float(sv.pressure_feedback_cutoff)
    damping_before, damping_after = np.full(3, np.nan), np.full(3, np.nan)

    def designs(kpf, cutoff):
        """The PI design of each cylinder on the plants with the feedback (K_pf, omega_pf)."""
        plants = [
            [p.with_pressure_feedback(kpf[j], cutoff) if kpf[j] else p for p in per_cylinder[j]]
            for j in range(3)
        ]
        found = [
            design_cylinder(plants[j], period, gain_margin_db, phase_margin_deg, corner_ratio)
            for j in range(3)
        ]
        return plants, found

    if pressure_feedback:
        lowest = min(p.omega_h for plants_j in per_cylinder for p in plants_j)
        best = None
        for fraction in PF_CUTOFF_FRACTIONS:
            cut = float(f"{fraction * lowest:.3g}")
            gains, before_j, after_j = np.zeros(3), np.full(3, np.nan), np.full(3, np.nan)
            for j in range(3):
                gains[j], before_j[j], after_j[j] = design_pressure_feedback(
                    per_cylinder[j], period, cut
                )
            plants_found = designs(gains, cut)
            score = min(f[2] if f is not None else 0.0 for f in plants_found[1])
            if best is None or score > best[0]:
                best = (score, cut, gains, before_j, after_j, plants_found)
        assert best is not None
        _, cutoff, kpf, damping_before, damping_after, (cylinder_plants, found_all) = best
        if not np.any(kpf):
            cutoff = 0.0
    else:
        cylinder_plants, found_all = designs(kpf, cutoff)
    task = _task_directions(scenario, poses)
    cylinders = []
    for j in range(3):
        plants = cylinder_plants[j]
        found = found_all[j]
        kp_old, ki_old = float(sv.proportional_gain[j]), float(sv.integral_gain[j])
        kff_old = float(sv.feedforward_gain[j])
        if found is None:
            cylinders.append(
                CylinderDesign(
                    j,
                    False,
                    kp_old,
                    ki_old,
                    kff_old,
                    math.nan,
                    math.nan,
                    f"{JOINTS[j]}: no single K_p, K_i keeps GM >= {gain_margin_db:g} dB and "
                    f"PM >= {phase_margin_deg:g} deg at all {len(poses.q)} poses (the loop "
                    "changes too much along the path; gains kept)",
                )
            )
            continue
        kp, ki, crossover = found
        kp_r, ki_r = _round_down(kp), _round_down(ki)
        rounded = [sm.loop_margins(p, kp_r, ki_r, period) for p in plants]
        if all(m.holds(gain_margin_db, phase_margin_deg) for m in rounded):
            kp, ki = kp_r, ki_r
        moving = task[j]
        if moving is None:
            velocity_gain = math.nan
            kff = kff_old * ki_old / ki  # the same velocity feed-forward K_i K_ff
        else:
            velocity_gain = hydraulics.linearise(machine, j, poses.q[0], moving).K_vel
            kff = 1.0 / (ki * velocity_gain)
        if scenario.controller.tde_feedforward.enabled:
            kff = 0.0  # the valve feed-forward is the velocity feed-forward (docs/basis.md §4.6)
        cylinders.append(
            CylinderDesign(j, True, kp, ki, float(f"{kff:.4g}"), velocity_gain, crossover, "")
        )
    design = tuple(cylinders)
    after = sm.margins_at(
        machine,
        poses,
        [c.proportional_gain for c in design],
        [c.integral_gain for c in design],
        period,
        direction,
        kpf,
        cutoff,
    )
    return ServoDesign(
        design,
        after,
        before,
        gain_margin_db,
        phase_margin_deg,
        kpf,
        cutoff,
        damping_before,
        damping_after,
    )


def source_text(design: ServoDesign, joint: int) -> str:
    """The ``source`` of a designed value: by ``excavsim tune``, with the margins achieved."""
    c = design.cylinders[joint]
    if not c.feasible:
        return f"kept: excavsim tune found no single gain for the margins ({c.reason})"
    i, m = design.margins.worst(joint)
    return (
        f"designed by excavsim tune: worst GM {min(m.gain_margin_db, m.gain_reduction_margin_db):.1f} dB, "
        f"PM {m.phase_margin_deg:.0f} deg at {design.margins.where(i)} "
        f"(limits {design.gain_margin_db:g} dB, {design.phase_margin_deg:g} deg, "
        f"{len(design.margins.poses.q)} poses), worst crossover {m.crossover:.1f} rad/s"
    )


def tuned_values(scenario: Scenario, design: ServoDesign) -> dict[str, tuple[object, str]]:
    """The ``[controller.servo]`` values of ``design`` that :func:`tuned_scenario` writes, by key
    (``"proportional_gain"``, ...): each its value (a float or a list of three, SI) and the
    ``source`` text saying how it was designed. K_pf and omega_pf only where they changed."""
    sources = "; ".join(f"{JOINTS[j]} {source_text(design, j)}" for j in range(3))
    out: dict[str, tuple[object, str]] = {
        "proportional_gain": (design.proportional_gain.tolist(), sources),
        "integral_gain": (design.integral_gain.tolist(), sources),
        "feedforward_gain": (
            design.feedforward_gain.tolist(),
            sources + "; K_ff = 1/(K_i K_vel) with K_vel of the task direction (docs/basis.md §5)",
        ),
    }
    sv = scenario.controller.servo
    if not (
        np.array_equal(design.pressure_feedback_gain, sv.pressure_feedback_gain)
        and design.pressure_feedback_cutoff == sv.pressure_feedback_cutoff
    ):
        text = (
            f"designed by excavsim tune: least damped mode zeta >= {PF_TARGET_DAMPING:g} "
            f"where reachable (worst before {np.round(design.damping_before, 3).tolist()}, "
            f"after {np.round(design.damping_after, 3).tolist()}), omega_pf of "
            f"{', '.join(f'{f:g}' for f in PF_CUTOFF_FRACTIONS)} min omega_h the one that lets "
            "the slowest PI be fastest"
        )
        out["pressure_feedback_gain"] = (design.pressure_feedback_gain.tolist(), text)
        out["pressure_feedback_cutoff"] = (float(design.pressure_feedback_cutoff), text)
    return out


def tuned_scenario(scenario: Scenario, design: ServoDesign | None = None) -> Scenario:
    """``scenario`` with the designed ``[controller.servo]`` gains (:func:`design_servo` when no
    design is given), every other value unchanged; each designed value's ``source`` says so."""
    if design is None:
        design = design_servo(scenario)
    values = tuned_values(scenario, design)
    out = scenario.replace(
        **{
            f"controller__servo__{key}": np.asarray(v, dtype=float) if isinstance(v, list) else v
            for key, (v, _) in values.items()
        },
        # given with them, so the scenario's set-up design stays as it is (not turned off)
        controller__servo__design=scenario.controller.servo.design,
    )
    for key, (_, text) in values.items():
        out = out.with_source(f"controller.servo.{key}", text)
    return out
