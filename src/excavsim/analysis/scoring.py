"""Scoring a run: its figures of merit on scoring windows (lengths in mm, forces in N).

``run_metrics(result, windows)`` is what ``Result.metrics()``, ``excavsim run``, sweeps and the
paper reproduction report (the first three on the scenario's own windows, :func:`windows_for`; the
reproduction on its fixed ones): for a Cartesian (levelling) run the RMS contour, tracking and stroke
errors on the tracking window and the force error's mean and RMS on the force window and after
the motion; for a stroke step the settling times, overshoot and rise time. A force has converged on
an axis when its mean error is below 10 % and its RMS error below 20 % of |F_d| (the paper's
Section 4 criterion as docs/basis.md §8.1 states it, docs/reproduction.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from excavsim.analysis import metrics
from excavsim.model.joints import JOINTS

Result = Any  # a Result of excavsim.sim (signals by name, t, stop, meta); the sim layer is above

#: Force tracking has converged on an axis when |mean(F_e - F_d)| < this fraction of |F_d| ...
FORCE_MEAN_FRACTION = 0.10
#: ... and RMS(F_e - F_d) < this fraction of |F_d|.
FORCE_RMS_FRACTION = 0.20


@dataclass(frozen=True)
class Windows:
    """Scoring windows [s]: contour/tracking, force, and the force after the motion has stopped."""

    tracking: tuple[float, float]
    force: tuple[float, float]
    after_motion: tuple[float, float]


FULL_WINDOWS = Windows(tracking=(1.0, 8.5), force=(2.0, 8.0), after_motion=(8.5, 10.0))


# The default rule (``default_windows``), for a scenario whose file gives no [scoring] window:
# the W = [1, 8.5] s of docs/basis.md §8.1 starts half a second after the motion starts and ends
# with it; the force is scored from 2 s to 8 s (or the run's end); "after the motion" runs from the
# path's end to the run's end.
_TRACKING_DELAY = 0.5  # [s] after the path's start time
_FORCE_START = 2.0  # [s]
_FORCE_END = 8.0  # [s]


def default_windows(path_start: float, path_end: float, duration: float) -> Windows:
    """The windows of a tip path over [path_start, path_end] in a run of ``duration`` [s] by the
    rule of docs/basis.md §8.1; FULL_WINDOWS for the paper's levelling task (tests hold them equal).
    """
    start, end, duration = float(path_start), float(path_end), float(duration)
    return Windows(
        tracking=(start + _TRACKING_DELAY, min(end, duration)),
        force=(_FORCE_START, min(_FORCE_END, duration)),
        after_motion=(min(end, duration), duration),
    )


def windows_for(scenario) -> Windows | None:
    """The scoring windows of a scenario: its ``[scoring]`` section, each window it leaves out by
    :func:`default_windows` (``scenario.scoring``); None for a stroke step, which is scored by
    its settling times and overshoot, not on windows."""
    return scenario.scoring


def windows_of(result: Result) -> Windows:
    """The windows a run is scored and drawn on: its scenario's (``meta["windows"]``, set by the
    closed loop), else the paper's FULL_WINDOWS (a Result built by hand, an open-loop run)."""
    windows = result.meta.get("windows")
    return Windows(**windows) if windows else FULL_WINDOWS


class StrokeStep(NamedTuple):
    """A stroke step read from a Result: when, from where to where [s, m, m]."""

    time: float
    initial: float
    final: float


def stroke_step_of(result: Result, joint: str) -> StrokeStep:
    """The step in ``stroke_ref_<joint>``: its time (first change), initial and final value."""
    ref = np.asarray(result[f"stroke_ref_{joint}"], dtype=float)
    changed = np.nonzero(np.abs(ref - ref[0]) > 1e-12)[0]
    if changed.size == 0:
        raise ValueError(f"{result.meta.get('scenario', 'run')}: stroke_ref_{joint} has no step")
    k = int(changed[0])
    return StrokeStep(float(result.t[k]), float(ref[0]), float(ref[-1]))


_MM = 1e3


def _clip(window, t: np.ndarray):
    """``window`` restricted to the record; None when no sample falls inside."""
    if t.size == 0:
        return None
    lo, hi = max(window[0], float(t[0])), min(window[1], float(t[-1]))
    if hi < lo or not np.any((t >= lo) & (t <= hi)):
        return None
    return (lo, hi)


def covers(result: Result, window) -> bool:
    """True when the record reaches the end of ``window`` (up to one and a half ticks)."""
    t = result.t
    if t.size < 2:
        return False
    return float(t[-1]) >= window[1] - 1.5 * float(t[1] - t[0])


def _force_block(t, force, desired, window, found: metrics.Window | None = None) -> dict | None:
    """The force block of ``window`` (None: none); ``found``, its samples found already."""
    if window is None:
        return None
    found = found or metrics.Window(t, window)
    if not np.all(np.isfinite(found.samples(force))):
        return None
    stats = metrics.force_error_stats(t, force, desired, found)
    mean_err = np.atleast_1d(stats.mean).astype(float)
    rms_err = np.atleast_1d(stats.rms).astype(float)
    per_axis = force_axis_verdicts(mean_err, rms_err, desired[0])
    inside = found.keep
    return {
        "window_s": list(window),
        "mean_error_N": mean_err.tolist(),
        "rms_error_N": rms_err.tolist(),
        "converged": bool(all(per_axis)),
        "converged_per_axis": {"x": per_axis[0], "y": per_axis[1]},
        "dominant_frequency_Hz": [
            _dominant_frequency(t[inside], force[inside, a] - desired[inside, a]) for a in (0, 1)
        ],
    }


def _dominant_frequency(t: np.ndarray, error: np.ndarray) -> float | None:
    """The frequency [Hz] of the largest peak of the error's spectrum about its mean (uniform
    ticks); None for fewer than 16 samples or a constant error."""
    if t.size < 16:
        return None
    e = error - np.mean(error)
    power = np.abs(np.fft.rfft(e)) ** 2
    if not np.any(power[1:] > 0.0):
        return None
    freqs = np.fft.rfftfreq(e.size, float(t[1] - t[0]))
    return float(freqs[1 + int(np.argmax(power[1:]))])


def machine_force_error_percent(result: Result, window) -> dict[str, tuple[float, float]]:
    """Per axis ``"x"``, ``"y"``: (mean, RMS) of the machine's force error F_e - F_d on
    ``window`` (:func:`metrics.force_error_stats`), in % of |F_d| (the 10 % / 20 % rule of
    :func:`force_axis_verdicts`, as a fraction of the desired force); NaN on an axis whose F_d is
    0 (no fraction of it exists; the errors in N are in :func:`levelling_metrics`)."""
    force = np.column_stack([result["force_x"], result["force_y"]])
    desired = np.column_stack([result["desired_force_x"], result["desired_force_y"]])
    stats = metrics.force_error_stats(result.t, force, desired, window)
    scale = np.abs(desired[0])

    def percent(value: float, of: float) -> float:
        return 100.0 * float(value) / float(of) if of > 0.0 else math.nan

    return {
        axis: (percent(stats.mean[a], scale[a]), percent(stats.rms[a], scale[a]))
        for a, axis in enumerate("xy")
    }


def levelling_metrics(result: Result, windows: Windows | None = None) -> dict:
    """Figures of merit of a Cartesian run (JSON-ready; lengths in mm, forces in N).

    Contour, tracking and stroke errors on ``windows.tracking``; force errors on ``windows.force``
    and on ``windows.after_motion``, for the machine's force and, in the paper architecture, for the
    reference model's force (the one its force loop closes on). ``windows`` None: the run's own
    (:func:`windows_of`).
    """
    if windows is None:
        windows = windows_of(result)
    t = result.t
    arch = str(result.meta.get("architecture", "hydraulic"))
    out: dict = {
        "scenario": result.meta.get("scenario"),
        "architecture": arch,
        "complete": result.ok,
        "stop": None if result.stop is None else result.stop.message,
        "end_time_s": float(t[-1]) if t.size else 0.0,
        "covers_tracking_window": covers(result, windows.tracking),
        "covers_force_window": covers(result, windows.force),
    }
    tw = _clip(windows.tracking, t)
    if tw is not None:
        ref = np.column_stack([result["ref_x"], result["ref_y"]])
        tip = np.column_stack([result["tip_x"], result["tip_y"]])
        tracking = metrics.Window(t, tw)  # its samples found once for every figure below
        track = metrics.tracking_error_rms(t, ref, tip, tracking)
        e = ref - tip
        chord = ref[-1] - ref[0]
        if np.hypot(*chord) > 0.0:
            tangent = chord / np.hypot(*chord)
        else:
            tangent = np.array([1.0, 0.0])
        normal = np.array([-tangent[1], tangent[0]])
        out["tracking_window_s"] = list(tw)
        out["contour_error_rms_mm"] = float(tracking.rms(result["contour_error"])) * _MM
        servo = result["servo_contour_error"]
        out["servo_contour_error_rms_mm"] = float(tracking.rms(servo)) * _MM
        # The command's own distance to the path, n.(P0 - X_c) = eps - n.(X_c - X) (exact on a
        # line): what the force loop asks for (its penetration F_d/K_e), not a servo error.
        command = result["contour_error"] - servo
        out["command_contour_error_rms_mm"] = float(tracking.rms(command)) * _MM
        eps = np.abs(tracking.samples(result["contour_error"]))
        k = int(np.argmax(eps))
        out["contour_error_max_abs_mm"] = float(eps[k]) * _MM
        out["contour_error_max_abs_time_s"] = float(tracking.t[k])
        out["tracking_error_rms_mm"] = {
            "x": float(track.per_axis[0]) * _MM,
            "y": float(track.per_axis[1]) * _MM,
            "norm": track.norm * _MM,
            "along_path": float(tracking.rms(e @ tangent)) * _MM,
            "across_path": float(tracking.rms(e @ normal)) * _MM,
        }
        strokes = np.column_stack([result[f"stroke_{j}"] for j in JOINTS])
        stroke_refs = np.column_stack([result[f"stroke_ref_{j}"] for j in JOINTS])
        stroke_rms = metrics.stroke_error_rms(t, stroke_refs, strokes, tracking)
        out["stroke_error_rms_mm"] = {
            j: float(v) * _MM for j, v in zip(JOINTS, stroke_rms, strict=True)
        }
    desired = np.column_stack([result["desired_force_x"], result["desired_force_y"]])
    out["desired_force_N"] = desired[0].tolist() if desired.size else None
    forces = {"machine": np.column_stack([result["force_x"], result["force_y"]])}
    if arch == "paper":
        forces["model"] = np.column_stack([result["model_force_x"], result["model_force_y"]])
    out["force"] = {}
    scored = {"scoring": _clip(windows.force, t), "after_motion": _clip(windows.after_motion, t)}
    found = {k: metrics.Window(t, w) for k, w in scored.items() if w is not None}
    for name, force in forces.items():
        out["force"][name] = {
            k: _force_block(t, force, desired, w, found.get(k)) for k, w in scored.items()
        }
    out["judged_force"] = "model" if arch == "paper" else "machine"
    fw = _clip(windows.force, t)
    if "sensed_force_x" in result.names() and fw is not None:
        # the force sensor's (or the pressure estimate's) own error against the true force
        sensed = np.column_stack([result["sensed_force_x"], result["sensed_force_y"]])
        machine = forces["machine"]
        window = found["scoring"]  # fw's samples
        if np.all(np.isfinite(window.samples(sensed))):
            stats = metrics.force_error_stats(t, sensed, machine, window)  # sensed - true
            out["force_sensing_error"] = {
                "window_s": list(fw),
                "mean_error_N": np.asarray(stats.mean, dtype=float).tolist(),
                "rms_error_N": np.asarray(stats.rms, dtype=float).tolist(),
            }
    return out


def stepped_joint(result: Result) -> str:
    """The cylinder whose stroke reference steps."""
    spans = {j: float(np.ptp(result[f"stroke_ref_{j}"])) for j in JOINTS}
    joint = max(spans, key=lambda j: spans[j])
    if spans[joint] == 0.0:
        raise ValueError("no stroke reference steps in this run")
    return joint


def step_metrics(result: Result, joint: str | None = None) -> dict:
    """2 % / 5 % settling times [s], overshoot [%] and rise time of a stroke step (JSON-ready)."""

    spec = result.meta.get("stroke_step")  # the scenario's step, when the record comes from one
    if joint is None and spec is not None:
        joint = str(spec["joint"])
    joint = joint or stepped_joint(result)
    t = result.t
    ref = np.asarray(result[f"stroke_ref_{joint}"], dtype=float)
    if spec is not None and spec["joint"] == joint and not np.any(np.abs(ref - ref[0]) > 1e-12):
        # the record shows no step: it is at t = 0 (already in the first reference) or after the
        # record ends (a run that stopped before it)
        size = float(spec["size"])
        before = spec["time"] <= float(t[0]) + 1e-12
        initial = float(ref[0]) - size if before else float(ref[0])
        step = StrokeStep(float(spec["time"]), initial, initial + size)
    else:
        step = stroke_step_of(result, joint)
    y = np.asarray(result[f"stroke_{joint}"], dtype=float)
    size = step.final - step.initial
    after = t >= step.time
    if not np.any(after):  # the run ended before the step: nothing to score
        m = metrics.StepResponseMetrics(math.inf, math.inf, math.nan)
    else:
        m = metrics.step_response_metrics(t, y, step.initial, step.final, step.time)
    progress = (y[after] - step.initial) / size
    t_after = t[after] - step.time
    reached = np.nonzero(progress >= 0.9)[0]
    rise = float(t_after[reached[0]]) if reached.size else math.inf
    # From which side did the response last leave the 2 % band (overshoot or slow creep)?
    outside = np.nonzero(np.abs(y[after] - step.final) > 0.02 * abs(size))[0]
    if outside.size:
        side = "above" if np.sign(size) * (y[after][outside[-1]] - step.final) > 0 else "below"
    else:
        side = None
    return {
        "scenario": result.meta.get("scenario"),
        "complete": result.ok,
        "stop": None if result.stop is None else result.stop.message,
        "joint": joint,
        "step_time_s": step.time,
        "step_mm": size * _MM,
        "settling_time_2pct_s": m.settling_time_2pct,
        "settling_time_5pct_s": m.settling_time_5pct,
        "overshoot_pct": m.overshoot_pct,
        "rise_time_90pct_s": rise,
        "last_band_exit": side,
        "end_time_s": float(t[-1]),
    }


def run_metrics(result: Result, windows: Windows | None = None) -> dict:
    """:func:`levelling_metrics` for a Cartesian run, :func:`step_metrics` for a stroke step (which
    has no windows); ``windows`` None: the run's own (:func:`windows_of`). Both with the time at
    the chamber-pressure floor (:func:`pressure_floor_metrics`) of a record that says its floor."""
    if "contour_error" in result.signals:
        out = levelling_metrics(result, windows)
    else:
        out = step_metrics(result)
    out.update(pressure_floor_metrics(result))
    return out


#: A chamber pressure within this of the floor p_min counts as at it [Pa] (0.1 bar): a floored
#: pressure sits at p_min or just below it (an RK4 stage can step below before the clip acts; the
#: paper machine's runs reach 0.5-1.0 bar at p_min = 1 bar), and one that leaves the floor rises at
#: beta/V Q ~ 1e9 Pa / 2 L x 0.1 L/s = 5e7 Pa/s, so it crosses 0.1 bar in ~0.2 ms, well within one
#: 4-ms record tick: a chamber passing through the band is counted on at most one sample.
FLOOR_TOLERANCE = 1e4
#: A chamber at the floor for more than this share of the run gets a warning [%] (issue 9).
FLOOR_WARNING_PCT = 5.0


def pressure_floor_metrics(result: Result) -> dict:
    """The share of the run [%] each chamber spends at the pressure floor p_min (within
    :data:`FLOOR_TOLERANCE`), as ``pressure_floor_pct`` {joint: {"head", "rod"}}, with
    ``pressure_floor_bar`` and ``pressure_floor_tolerance_bar``; {} for a record that does not say
    its floor (``meta["minimum_pressure"]``, set by the simulations) or is empty."""
    floor = result.meta.get("minimum_pressure")
    if floor is None or len(result.t) == 0:
        return {}
    t = result.t
    record = metrics.Window(t)

    def share(joint: str, chamber: str) -> float:
        pressure = result[f"p_{chamber}_{joint}"]
        return 100.0 * float(metrics.fraction_at_floor(t, pressure, floor, FLOOR_TOLERANCE, record))

    return {
        "pressure_floor_bar": floor / 1e5,
        "pressure_floor_tolerance_bar": FLOOR_TOLERANCE / 1e5,
        "pressure_floor_pct": {j: {c: share(j, c) for c in ("head", "rod")} for j in JOINTS},
    }


def floor_warnings(run: dict) -> list[str]:
    """One line per chamber at the pressure floor for more than :data:`FLOOR_WARNING_PCT` of the
    run, from the metrics of :func:`run_metrics` (none when they have no floor block)."""
    shares = run.get("pressure_floor_pct") or {}
    return [
        f"{joint} cylinder {chamber} chamber at the pressure floor "
        f"({run['pressure_floor_bar']:g} bar) for {pct:.1f} % of the run (more than "
        f"{FLOOR_WARNING_PCT:g} %): the model's cavitation floor is acting, oil volume appears "
        "there (docs/parts/hydraulics_environment.md)"
        for joint, chambers in shares.items()
        for chamber, pct in chambers.items()
        if pct > FLOOR_WARNING_PCT
    ]


def force_axis_verdicts(mean_error, rms_error, desired_force) -> list[bool]:
    """Per axis: |mean(F_e - F_d)| < 10 % |F_d| and RMS(F_e - F_d) < 20 % |F_d|."""
    return [
        bool(abs(m) < FORCE_MEAN_FRACTION * abs(d) and r < FORCE_RMS_FRACTION * abs(d))
        for m, r, d in zip(mean_error, rms_error, desired_force, strict=True)
    ]
