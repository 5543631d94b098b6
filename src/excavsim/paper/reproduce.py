"""Reproduce the paper's Section 4: run every scenario it needs, judge its claims, write the figures.

``reproduce(out_dir)`` runs (docs/basis.md §8):

* ``paper-levelling`` with contour compensation (W1 = 0.2, W2 = 0.3) and without it;
* the W sweep of claim 2: the same run with W scaled by 0, 1, 2 and 5 (scale 0 *is* the run
  without compensation and scale 1 the run with it: the simulator maps disabled compensation to
  zero weights, so those two are not run twice);
* ``paper-levelling-wellposed``, ``realistic-levelling`` and ``hydraulic-levelling`` (Mode A) as
  additional force-tracking measurements;
* ``step-arm`` and ``step-boom``, each with the nonlinear PI and with the linear PI.

It then writes ``fig05.png`` ... ``fig12.png`` (or ``.svg``, ``.pdf``), ``claims.md``,
``metrics.json`` and ``animation.mp4`` (the side view of the compensated levelling run; ``.gif``
where no MP4 encoder is found) into ``out_dir``, every file through a temporary name and only once
every run has finished, so a failure leaves no partial output. A run that leaves the valid range is not a failure of ``reproduce``: its record is
measured as far as it goes, marked incomplete, and any claim that needs the missing part does not
hold.

The verdicts follow from the measurements and the thresholds below, fixed before any result was
seen; nothing is tuned to make a claim pass. ``quick=True`` shortens every run for CI (levelling
3 s on a path cut to a quarter of its length so the tip speed stays the paper's, steps 1.5 s) and
uses correspondingly shortened windows; its verdicts are labelled quick.
"""

from __future__ import annotations

import contextlib
import dataclasses
import enum
import json
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from excavsim.analysis.scoring import (
    FORCE_MEAN_FRACTION,
    FORCE_RMS_FRACTION,
    FULL_WINDOWS,
    Windows,
    force_axis_verdicts,
    run_metrics,
)
from excavsim.files.atomic import Writer, write_all_atomic
from excavsim.files.jsonable import jsonable
from excavsim.model.joints import JOINTS
from excavsim.sim.backend import Backend, default_backend
from excavsim.sim.result import Result

Progress = Callable[[str, float], None]

# --- Thresholds and windows (docs/basis.md §8), fixed before looking at any result ---------------

#: The paper's contour compensation factors (Section 4) [-].
PAPER_WEIGHTS = (0.2, 0.3)
#: Scale factors of the W sweep (docs/basis.md §8.3, claim 2) [-].
WEIGHT_SCALES = (0.0, 1.0, 2.0, 5.0)
#: The run whose side view ``reproduce`` writes (animation.mp4): the paper's levelling task.
ANIMATED_RUN = "levelling-compensated"
#: Servo-stiffness study of claim 2 (docs/basis.md §8.3: "The effect can only show where the stroke
#: servos lag the reference"): K_p and K_i of every cylinder scaled by these factors, with and
#: without compensation.
SERVO_GAIN_SCALES = (1.0, 0.5, 0.25)
#: The study scales paper-levelling's own K_p and K_i (its file's, in V/m and V/(m s)).


# Quick mode (CI): the path motion runs over [0.5, 2.5] s on the first quarter of the line, so the
# reference's peak speed stays the paper's (a quarter of the length in a quarter of the time).
QUICK_LEVELLING_DURATION = 3.0  # [s]
QUICK_PATH_END_TIME = 2.5  # [s]
QUICK_PATH_FRACTION = 0.25  # [-] of the line kept
QUICK_STEP_DURATION = 1.5  # [s]
QUICK_WINDOWS = Windows(tracking=(1.0, 2.5), force=(2.0, 3.0), after_motion=(2.5, 3.0))

CLAIM_IDS = ("force-tracking", "contour-compensation", "npi-vs-pi", "machine-force-tracking")
STATEMENTS = {
    "force-tracking": (
        "Force tracking converges to the desired force F_d in x and y despite the time-varying "
        "environment (Figs. 5-6)."
    ),
    "contour-compensation": (
        "Contour compensation (W1 = 0.2, W2 = 0.3) lowers the RMS contour error and the RMS "
        "tracking error against the same run without it (Figs. 7-10)."
    ),
    "npi-vs-pi": (
        "The nonlinear PI settles faster (2 % band) than a linear PI with the same K_p, K_i, K_ff "
        "on both the arm and the boom cylinder stroke steps (Figs. 11-12)."
    ),
    "machine-force-tracking": (
        "Not a claim of the paper, which judges its reference model's force: the machine's own "
        "contact force converges to F_d in x and y on the same task, judged by the same rule, "
        "with the outer loop on the machine's measured force (docs/parts/controllers.md)."
    ),
}


# --- The runs -----------------------------------------------------------------------------------


class RunKind(enum.Enum):
    LEVELLING = "levelling"
    STEP = "step"


@dataclass(frozen=True)
class RunSpec:
    """One simulation: a built-in scenario and the values changed in it (file units)."""

    key: str
    scenario: str
    kind: RunKind
    changes: tuple[tuple[str, object], ...] = ()


def plan(quick: bool = False) -> list[RunSpec]:
    """The runs of :func:`reproduce`, in order (the W sweep's scales 0 and 1 reuse two of them)."""
    lev = RunKind.LEVELLING
    comp = (("controller.contour.enabled", True), ("controller.contour.weights", PAPER_WEIGHTS))
    runs = [
        RunSpec("levelling-compensated", "paper-levelling", lev, comp),
        RunSpec(
            "levelling-uncompensated",
            "paper-levelling",
            lev,
            (("controller.contour.enabled", False),),
        ),
    ]
    for scale in WEIGHT_SCALES:
        if scale in (0.0, 1.0):
            continue
        weights = tuple(round(scale * w, 12) for w in PAPER_WEIGHTS)
        runs.append(
            RunSpec(
                f"levelling-w-scale-{scale:g}",
                "paper-levelling",
                lev,
                (("controller.contour.enabled", True), ("controller.contour.weights", weights)),
            )
        )
    from excavsim.config.scenario import load_scenario

    servo = load_scenario("paper-levelling").controller.servo
    for scale in SERVO_GAIN_SCALES:
        if scale == 1.0:
            continue  # the claim's own pair
        gains = (  # SI values, so the units are set with them
            ("controller.servo.proportional_gain.unit", "V/m"),
            (
                "controller.servo.proportional_gain",
                tuple(round(scale * float(g), 12) for g in servo.proportional_gain),
            ),
            ("controller.servo.integral_gain.unit", "V/(m*s)"),
            (
                "controller.servo.integral_gain",
                tuple(round(scale * float(g), 12) for g in servo.integral_gain),
            ),
        )
        for on in (True, False):
            runs.append(
                RunSpec(
                    servo_study_key(scale, on),
                    "paper-levelling",
                    lev,
                    gains + (comp if on else (("controller.contour.enabled", False),)),
                )
            )
    runs += [
        RunSpec(
            "levelling-machine-force",
            "paper-levelling",
            lev,
            comp + (("controller.force_feedback.enabled", True),),
        ),
        RunSpec("wellposed", "paper-levelling-wellposed", lev),
        RunSpec("realistic", "realistic-levelling", lev),
        RunSpec("hydraulic", "hydraulic-levelling", lev),
    ]
    for joint in ("arm", "boom"):
        for kind in ("npi", "pi"):
            runs.append(
                RunSpec(
                    f"step-{joint}-{kind}",
                    f"step-{joint}",
                    RunKind.STEP,
                    (("controller.servo.kind", kind),),
                )
            )
    return runs


def servo_study_key(scale: float, compensated: bool) -> str:
    """The run of the servo-stiffness study with servo gains x ``scale``."""
    if scale == 1.0:
        return "levelling-compensated" if compensated else "levelling-uncompensated"
    return f"levelling-servo-{scale:g}-{'on' if compensated else 'off'}"


def sweep_key(scale: float) -> str:
    """The run whose weights are ``scale`` x (W1, W2)."""
    if scale == 0.0:
        return "levelling-uncompensated"
    if scale == 1.0:
        return "levelling-compensated"
    return f"levelling-w-scale-{scale:g}"


def _quick_changes(scenario, kind: RunKind) -> list[tuple[str, object]]:
    """Shortened timing (and path) for CI, applied through ``Scenario.with_value``."""
    if kind is RunKind.STEP:
        return [("timing.duration", QUICK_STEP_DURATION)]
    points = np.asarray(scenario.path.points, dtype=float)
    start, end = points[0], points[-1]
    new_end = start + QUICK_PATH_FRACTION * (end - start)
    return [  # the path first: its end may not lie after the run's end
        # the full run's servos (the file's, designed for its whole path), not ones for the stub
        ("controller.servo.design", "none"),
        ("path.points", [start.tolist(), new_end.tolist()]),
        ("path.end_time", QUICK_PATH_END_TIME),
        ("timing.duration", QUICK_LEVELLING_DURATION),
    ]


def build_scenario(spec: RunSpec, quick: bool):
    """The scenario object of one run (built-in, the run's changes, then the quick shortening)."""
    from excavsim.config.scenario import load_scenario

    scenario = load_scenario(spec.scenario)
    for key, value in spec.changes:
        scenario = scenario.with_value(key, list(value) if isinstance(value, tuple) else value)
    if quick:
        for key, value in _quick_changes(scenario, spec.kind):
            scenario = scenario.with_value(key, value)
    return scenario


# --- Measurements -------------------------------------------------------------------------------

# --- Verdicts (pure functions of the measured numbers) ----------------------------------------


def judge_force_tracking(mean_error, rms_error, desired_force) -> bool:
    """Claim 1 holds when the force has converged on every axis (:func:`force_axis_verdicts`)."""
    return all(force_axis_verdicts(mean_error, rms_error, desired_force))


def judge_contour_compensation(
    contour_with: float, contour_without: float, tracking_with: float, tracking_without: float
) -> bool:
    """Claim 2 holds when both RMS errors are strictly lower with compensation than without."""
    values = (contour_with, contour_without, tracking_with, tracking_without)
    if not all(math.isfinite(v) for v in values):
        return False
    return contour_with < contour_without and tracking_with < tracking_without


def settles_faster(npi_settling: float, pi_settling: float) -> bool:
    """NPI settles, and sooner than the linear PI (which may not settle at all: inf)."""
    return math.isfinite(npi_settling) and npi_settling < pi_settling


def judge_npi_vs_pi(npi_arm: float, pi_arm: float, npi_boom: float, pi_boom: float) -> bool:
    """Claim 3 holds when the NPI's 2 % settling time is shorter on both the arm and the boom."""
    return settles_faster(npi_arm, pi_arm) and settles_faster(npi_boom, pi_boom)


# --- Claims -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Claim:
    """One claim of the paper, its verdict and the numbers it rests on.

    ``reason`` is filled when the claim does not hold: the likely physical reason, computed from
    the data where possible (to be reviewed by an engineer before it is quoted).
    """

    id: str
    statement: str
    holds: bool
    measured: Mapping[str, Any]
    reason: str | None = None

    def to_json(self) -> dict:
        return {
            "id": self.id,
            "statement": self.statement,
            "holds": self.holds,
            "measured": jsonable(self.measured),
            "reason": self.reason,
        }


def _axis_text(values, unit: str, digits: int = 3) -> str:
    return ", ".join(f"{a} {v:.{digits}g} {unit}" for a, v in zip("xy", values, strict=True))


def _force_claim(claim_id: str, run: dict, judged: str, label: str, windows: Windows, additional):
    """A force claim on ``run``'s ``judged`` force ("model" or "machine"): converged on every
    axis by :func:`judge_force_tracking`, the measured numbers, and the likely reason when not."""
    block = run["force"][judged]["scoring"]
    desired = run["desired_force_N"]
    measured: dict = {
        "run": label,
        "architecture": run["architecture"],
        "judged_on": "reference model force" if judged == "model" else "machine force",
        "window_s": list(windows.force),
        "desired_force_N": desired,
        "limits": {
            "abs_mean_error_below_N": [FORCE_MEAN_FRACTION * abs(d) for d in desired],
            "rms_error_below_N": [FORCE_RMS_FRACTION * abs(d) for d in desired],
        },
    }
    if block is None or not run["covers_force_window"]:
        measured["stop"] = run["stop"]
        return Claim(
            claim_id,
            STATEMENTS[claim_id],
            False,
            measured,
            "The run did not cover the scoring window"
            + (f" ({run['stop']})" if run["stop"] else "")
            + ", so convergence could not be shown.",
        )
    mean_err, rms_err = block["mean_error_N"], block["rms_error_N"]
    measured["mean_error_N"] = mean_err
    measured["rms_error_N"] = rms_err
    measured["holds_per_axis"] = block["converged_per_axis"]
    measured["additional"] = additional
    holds = judge_force_tracking(mean_err, rms_err, desired)
    reason = None if holds else _force_reason(mean_err, rms_err, desired)
    return Claim(claim_id, STATEMENTS[claim_id], holds, measured, reason)


_OTHER_LEVELLING = (
    ("wellposed", "paper-levelling-wellposed"),
    ("realistic", "realistic-levelling"),
    ("hydraulic", "hydraulic-levelling (Mode A)"),
)


def _entry(run: dict, blocks: dict, judged: bool | None = None) -> dict:
    entry = dict(blocks)
    entry["desired_force_N"] = run["desired_force_N"]
    entry["stop"] = run["stop"]
    if judged is not None:
        entry["judged"] = judged
    return entry


def force_tracking_claim(runs: Mapping[str, dict], windows: Windows) -> Claim:
    """Claim 1 on paper-levelling (with compensation), judged on the force its loop closes on."""
    main = runs["levelling-compensated"]
    judged = main["judged_force"]
    additional: dict = {}
    if judged == "model":
        additional["paper-levelling, machine force"] = main["force"]["machine"]
    for key, label in _OTHER_LEVELLING:
        run = runs[key]
        for name, blocks in run["force"].items():
            additional[f"{label}, {name} force"] = _entry(run, blocks, name == run["judged_force"])
    return _force_claim(
        "force-tracking", main, judged, "paper-levelling (W1 = 0.2, W2 = 0.3)", windows, additional
    )


def _force_reason(mean_err, rms_err, desired) -> str:
    """Why a force did not converge, per failing axis: a steady offset or an oscillation."""
    parts = []
    for i, axis in enumerate("xy"):
        lim_m = FORCE_MEAN_FRACTION * abs(desired[i])
        lim_r = FORCE_RMS_FRACTION * abs(desired[i])
        if abs(mean_err[i]) >= lim_m or rms_err[i] >= lim_r:
            bias = abs(mean_err[i]) / max(rms_err[i], 1e-300)
            kind = (
                "mostly a steady offset the loop has not removed"
                if bias > 0.7
                else "mostly an oscillation or transient (RMS "
                f"{rms_err[i]:.3g} N against a mean of {mean_err[i]:.3g} N)"
            )
            parts.append(
                f"{axis}: |mean| {abs(mean_err[i]):.3g} N (limit {lim_m:.3g} N), "
                f"RMS {rms_err[i]:.3g} N (limit {lim_r:.3g} N); {kind}"
            )
    return "; ".join(parts) + "."


def machine_force_tracking_claim(runs: Mapping[str, dict], windows: Windows) -> Claim:
    """The machine's own force on paper-levelling with the outer force loop, judged like claim 1;
    the machine's force under the paper's controller alone is reported beside it."""
    run = runs["levelling-machine-force"]
    base = runs["levelling-compensated"]
    additional: dict = {
        "this run, machine force": dict(run["force"]["machine"]),
        "paper's controller alone (no outer loop), machine force": dict(base["force"]["machine"]),
    }
    for key, label in _OTHER_LEVELLING:
        additional[f"{label}, machine force"] = _entry(runs[key], runs[key]["force"]["machine"])
    claim = _force_claim(
        "machine-force-tracking",
        run,
        "machine",
        "paper-levelling (W1 = 0.2, W2 = 0.3), outer loop on the machine's force",
        windows,
        additional,
    )
    if claim.holds or claim.reason is None or "did not cover" in claim.reason:
        return claim
    return dataclasses.replace(claim, reason=claim.reason + " " + _servo_cause(run))


def _servo_cause(run: dict) -> str:
    """The servos' part in what remains: the force error's dominant frequency and the stroke
    servos' worst margins on the path (``analysis.servo_margins``, the linearised loops)."""
    from excavsim.analysis.servo_margins import servo_margins
    from excavsim.config.scenario import load_scenario

    block = run["force"]["machine"]["scoring"] or {}
    freqs = block.get("dominant_frequency_Hz") or [None, None]
    margins = servo_margins(load_scenario("paper-levelling"), n_poses=11)
    worst = []
    for j, joint in enumerate(JOINTS):
        _, m = margins.worst(j)
        worst.append(f"{joint} GM {m.gain_margin_db:.1f} dB / PM {m.phase_margin_deg:.0f} deg")
    shown = ", ".join(f"{a} {f:.2f} Hz" for a, f in zip("xy", freqs, strict=True) if f is not None)
    return (
        f"The error's dominant frequency: {shown}; the stroke servos' worst margins on the path "
        f"(`excavsim margins paper-levelling`): {'; '.join(worst)}. An oscillation at a few Hz "
        "with a servo loop below 6 dB / 45 deg is that servo's limit cycle, which an outer force "
        "loop cannot remove (docs/parts/controllers.md, servo margins and design)."
    )


def contour_compensation_claim(
    runs: Mapping[str, dict], windows: Windows, servo: str | None = None
) -> Claim:
    """Claim 2 on paper-levelling with vs without compensation, and the W sweep beside it."""
    with_c, without = runs["levelling-compensated"], runs["levelling-uncompensated"]
    measured: dict = {
        "run": "paper-levelling",
        "weights": list(PAPER_WEIGHTS),
        "servo": servo,
        "window_s": list(windows.tracking),
    }
    sweep = []
    for scale in WEIGHT_SCALES:
        run = runs.get(sweep_key(scale))
        if run is None:
            continue
        sweep.append(
            {
                "scale": scale,
                "weights": [scale * w for w in PAPER_WEIGHTS],
                "contour_error_rms_mm": run.get("contour_error_rms_mm"),
                "tracking_error_rms_norm_mm": run.get("tracking_error_rms_mm", {}).get("norm"),
                "servo_contour_error_rms_mm": run.get("servo_contour_error_rms_mm"),
                "complete": run["complete"],
                "stop": run["stop"],
            }
        )
    measured["sweep"] = sweep
    study: list[dict[str, Any]] = []
    for scale in SERVO_GAIN_SCALES:
        on, off = runs.get(servo_study_key(scale, True)), runs.get(servo_study_key(scale, False))
        if on is None or off is None:
            continue
        study.append(
            {
                "servo_gain_scale": scale,
                "contour_error_rms_mm": {
                    "with": on.get("contour_error_rms_mm"),
                    "without": off.get("contour_error_rms_mm"),
                },
                "tracking_error_rms_norm_mm": {
                    "with": on.get("tracking_error_rms_mm", {}).get("norm"),
                    "without": off.get("tracking_error_rms_mm", {}).get("norm"),
                },
                "servo_contour_error_rms_mm": {
                    "with": on.get("servo_contour_error_rms_mm"),
                    "without": off.get("servo_contour_error_rms_mm"),
                },
                "complete": bool(on["complete"] and off["complete"]),
            }
        )
    measured["servo_gain_study"] = study
    valid = all(r["covers_tracking_window"] for r in (with_c, without))
    if not valid:
        stops = [r["stop"] for r in (with_c, without) if r["stop"]]
        measured["stop"] = stops
        return Claim(
            "contour-compensation",
            STATEMENTS["contour-compensation"],
            False,
            measured,
            "A run did not cover the scoring window (" + "; ".join(stops) + ").",
        )
    c_w, c_wo = with_c["contour_error_rms_mm"], without["contour_error_rms_mm"]
    e_w, e_wo = with_c["tracking_error_rms_mm"], without["tracking_error_rms_mm"]
    measured["contour_error_rms_mm"] = {"with": c_w, "without": c_wo}
    measured["tracking_error_rms_norm_mm"] = {"with": e_w["norm"], "without": e_wo["norm"]}
    measured["tracking_error_rms_mm"] = {"with": e_w, "without": e_wo}
    measured["servo_contour_error_rms_mm"] = {
        "with": with_c["servo_contour_error_rms_mm"],
        "without": without["servo_contour_error_rms_mm"],
    }
    measured["command_contour_error_rms_mm"] = {
        "with": with_c["command_contour_error_rms_mm"],
        "without": without["command_contour_error_rms_mm"],
    }
    holds = judge_contour_compensation(c_w, c_wo, e_w["norm"], e_wo["norm"])
    reason = None
    if not holds:
        reason = (
            f"Without compensation the tip is {c_wo:.3g} mm RMS off the path, and the "
            f"commanded tip itself is {without['command_contour_error_rms_mm']:.3g} mm "
            f"RMS off it (the force loop's penetration into the environment, F_d/K_e, and its transient; "
            f"largest |contour error| {without['contour_error_max_abs_mm']:.3g} mm at "
            f"t = {without['contour_error_max_abs_time_s']:.3g} s). The servo lags its command "
            f"by only {without['servo_contour_error_rms_mm']:.3g} mm RMS across the path: that is "
            f"all the compensation acts on (it is measured against the command, "
            f"docs/basis.md §4.4), and with compensation this servo error is "
            f"{with_c['servo_contour_error_rms_mm']:.3g} mm. Compensation changes the RMS contour "
            f"error by {c_w - c_wo:+.3g} mm ({c_wo:.3g} -> {c_w:.3g} mm) and the RMS "
            f"tracking-error norm by {e_w['norm'] - e_wo['norm']:+.3g} mm ({e_wo['norm']:.3g} -> "
            f"{e_w['norm']:.3g} mm); the tracking error is {e_wo['along_path']:.3g} mm RMS along "
            f"the path (a time lag, which the compensation does not act on) and "
            f"{e_wo['across_path']:.3g} mm across it."
        )
        if with_c["servo_contour_error_rms_mm"] >= without["servo_contour_error_rms_mm"]:
            reason += (
                " The compensation does not even lower the servo's own contour error here: "
                "it closes a second, proportional loop around the lagging stroke servos."
            )
        helped = [
            row
            for row in study
            if row["complete"]
            and row["contour_error_rms_mm"]["with"] < row["contour_error_rms_mm"]["without"]
            and row["tracking_error_rms_norm_mm"]["with"]
            < row["tracking_error_rms_norm_mm"]["without"]
        ]
        if helped:
            row = helped[0]
            reason += (
                f" With a slower servo (K_p, K_i x {row['servo_gain_scale']:g}: servo contour error "
                f"{row['servo_contour_error_rms_mm']['without']:.3g} mm RMS) compensation does lower "
                f"both: contour {row['contour_error_rms_mm']['without']:.3g} -> "
                f"{row['contour_error_rms_mm']['with']:.3g} mm, tracking "
                f"{row['tracking_error_rms_norm_mm']['without']:.3g} -> "
                f"{row['tracking_error_rms_norm_mm']['with']:.3g} mm; the paper's claim describes a "
                "servo that lags its reference."
            )
    return Claim(
        "contour-compensation", STATEMENTS["contour-compensation"], holds, measured, reason
    )


def npi_vs_pi_claim(runs: Mapping[str, dict]) -> Claim:
    """Claim 3 on the arm and boom stroke steps."""
    keys = ("settling_time_2pct_s", "settling_time_5pct_s", "overshoot_pct", "rise_time_90pct_s")
    measured: dict = {}
    for joint in ("arm", "boom"):
        measured[joint] = {
            kind: {k: runs[f"step-{joint}-{kind}"][k] for k in keys + ("complete", "stop")}
            for kind in ("npi", "pi")
        }
        measured[joint]["step_mm"] = runs[f"step-{joint}-npi"]["step_mm"]
    incomplete = [
        runs[f"step-{j}-{k}"]["stop"]
        for j in ("arm", "boom")
        for k in ("npi", "pi")
        if not runs[f"step-{j}-{k}"]["complete"]
    ]
    if incomplete:
        return Claim(
            "npi-vs-pi",
            STATEMENTS["npi-vs-pi"],
            False,
            measured,
            "A step run stopped early (" + "; ".join(incomplete) + ").",
        )
    ts = {j: {k: measured[j][k]["settling_time_2pct_s"] for k in ("npi", "pi")} for j in measured}
    holds = judge_npi_vs_pi(ts["arm"]["npi"], ts["arm"]["pi"], ts["boom"]["npi"], ts["boom"]["pi"])
    reason = None
    if not holds:
        parts = []
        for joint in ("arm", "boom"):
            npi, pi = measured[joint]["npi"], measured[joint]["pi"]
            if settles_faster(npi["settling_time_2pct_s"], pi["settling_time_2pct_s"]):
                continue
            side = runs[f"step-{joint}-npi"]["last_band_exit"]
            why = {
                "above": "its last exit from the 2 % band is from above (overshoot)",
                "below": "its last exit from the 2 % band is from below (a slow final creep: "
                "the leaking integral arrives short of the load)",
                None: "it never left the band",
            }[side]
            parts.append(
                f"{joint}: NPI 2 % settling {_num(npi['settling_time_2pct_s'], unit='s')} vs PI "
                f"{_num(pi['settling_time_2pct_s'], unit='s')}; NPI rise (90 %) "
                f"{_num(npi['rise_time_90pct_s'], unit='s')} vs "
                f"{_num(pi['rise_time_90pct_s'], unit='s')}, overshoot "
                f"{_num(npi['overshoot_pct'], 1, '%')} vs {_num(pi['overshoot_pct'], 1, '%')};"
                f" {why}"
            )
        reason = (
            "; ".join(parts)
            + ". With the same K_p, K_i, K_ff the NPI differs only by its leak a/(a + e_dot^2), "
            "which removes integral action while the error changes fast; it can only settle "
            "sooner if the linear PI's integral overshoots."
        )
    return Claim("npi-vs-pi", STATEMENTS["npi-vs-pi"], holds, measured, reason)


def judge_claims(
    runs: Mapping[str, dict], windows: Windows, servo: str | None = None
) -> list[Claim]:
    """The three claims of Section 4 from the per-run metrics of :func:`reproduce`."""
    return [
        force_tracking_claim(runs, windows),
        contour_compensation_claim(runs, windows, servo),
        npi_vs_pi_claim(runs),
        machine_force_tracking_claim(runs, windows),
    ]


# --- Report and its files -----------------------------------------------------------------------


@dataclass(frozen=True)
class Report:
    """What :func:`reproduce` measured and wrote."""

    claims: tuple[Claim, ...]
    runs: Mapping[str, dict]
    quick: bool
    backend: str
    windows: Windows
    out_dir: Path
    files: tuple[Path, ...] = ()
    elapsed_s: float = 0.0
    run_times_s: Mapping[str, float] = field(default_factory=dict)

    def claim(self, claim_id: str) -> Claim:
        for c in self.claims:
            if c.id == claim_id:
                return c
        raise KeyError(f"no claim {claim_id!r}; claims: {', '.join(c.id for c in self.claims)}")

    def to_json(self) -> dict:
        return {
            "quick": self.quick,
            "mode": "quick (shortened runs, for CI)" if self.quick else "full",
            "backend": self.backend,
            "windows_s": {
                "tracking": list(self.windows.tracking),
                "force": list(self.windows.force),
                "after_motion": list(self.windows.after_motion),
            },
            "thresholds": {
                "force_abs_mean_error_fraction_of_Fd": FORCE_MEAN_FRACTION,
                "force_rms_error_fraction_of_Fd": FORCE_RMS_FRACTION,
                "contour_compensation": "strictly lower RMS contour error and RMS tracking-error "
                "norm with compensation",
                "npi_vs_pi": "NPI 2 % settling time finite and shorter than the linear PI's, on "
                "arm and boom",
            },
            "claims": [c.to_json() for c in self.claims],
            "runs": jsonable(self.runs),
            "run_times_s": dict(self.run_times_s),
            "elapsed_s": self.elapsed_s,
        }


def _num(value, digits: int = 3, unit: str = "") -> str:
    """A number for the reports; None or non-finite (a settling time never reached) in words."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "not reached"
    text = f"{value:.{digits}g}" if digits != 1 else f"{value:.1f}"
    return f"{text} {unit}" if unit else text


def _yes(holds: bool) -> str:
    return "**holds**" if holds else "**does not hold**"


def claims_markdown(report: Report) -> str:
    """``claims.md``: each claim, its verdict, the numbers and (when it fails) the likely reason."""
    w = report.windows
    lines = ["# Claims of Section 4 (Reginald & Seo), as measured", ""]
    if report.quick:
        lines += [
            "> **QUICK RUN** (CI): every run shortened (levelling "
            f"{QUICK_LEVELLING_DURATION:g} s on the first {QUICK_PATH_FRACTION:.0%} of the line, "
            f"steps {QUICK_STEP_DURATION:g} s), windows shortened to match. These verdicts are "
            "*quick verdicts*, not the paper's conditions; run `excavsim reproduce` for the real "
            "ones.",
            "",
        ]
    lines += [
        f"Backend: {report.backend}. Windows: contour and tracking errors on "
        f"[{w.tracking[0]:g}, {w.tracking[1]:g}] s, force on [{w.force[0]:g}, {w.force[1]:g}] s. "
        f"Thresholds fixed in `excavsim.paper.reproduce` before any result was seen.",
        "",
        "| claim | verdict | key numbers |",
        "|---|---|---|",
    ]
    for c in report.claims:
        lines.append(
            f"| `{c.id}`{' (quick)' if report.quick else ''} | {_yes(c.holds)} | {key_numbers(c)} |"
        )
    lines.append("")
    for c in report.claims:
        lines += [f"## `{c.id}`: {_yes(c.holds)}", "", c.statement, ""]
        lines += _details(c)
        if not c.holds:
            lines += [
                "",
                "**Likely physical reason** (computed from the data; REVIEW before quoting):",
                "",
                f"> {c.reason or 'TODO: not determined from the data.'}",
            ]
        lines.append("")
    lines += ["## Runs", "", "| run | complete | stop |", "|---|---|---|"]
    for key, run in report.runs.items():
        lines.append(f"| {key} | {'yes' if run['complete'] else 'NO'} | {run['stop'] or ''} |")
    lines.append("")
    return "\n".join(lines)


def key_numbers(c: Claim) -> str:
    """The claim's deciding numbers on one line (claims table, CLI)."""
    m = c.measured
    if c.id in ("force-tracking", "machine-force-tracking") and "mean_error_N" in m:
        return (
            f"{m['judged_on']}: mean err {_axis_text(m['mean_error_N'], 'N')}; "
            f"RMS {_axis_text(m['rms_error_N'], 'N')}"
        )
    if c.id == "contour-compensation" and "contour_error_rms_mm" in m:
        ce, te = m["contour_error_rms_mm"], m["tracking_error_rms_norm_mm"]
        return (
            f"contour RMS {ce['with']:.3g} vs {ce['without']:.3g} mm; tracking RMS "
            f"{te['with']:.3g} vs {te['without']:.3g} mm (with vs without)"
        )
    if c.id == "npi-vs-pi" and "arm" in m:
        return "; ".join(
            f"{j} 2 % settling NPI {_num(m[j]['npi']['settling_time_2pct_s'], unit='s')} vs PI "
            f"{_num(m[j]['pi']['settling_time_2pct_s'], unit='s')}"
            for j in ("arm", "boom")
        )
    return "not measured (see below)"


def _details(c: Claim) -> list[str]:
    m = c.measured
    out: list[str] = []
    if c.id in ("force-tracking", "machine-force-tracking"):
        lim = m["limits"]
        out += [
            f"Measured on {m['run']} ({m['architecture']} architecture), judged on the "
            f"{m['judged_on']}, window [{m['window_s'][0]:g}, {m['window_s'][1]:g}] s. "
            f"Converged per axis means |mean(F_e - F_d)| < {FORCE_MEAN_FRACTION:.0%} |F_d| and "
            f"RMS < {FORCE_RMS_FRACTION:.0%} |F_d|: limits "
            f"{_axis_text(lim['abs_mean_error_below_N'], 'N')} (mean), "
            f"{_axis_text(lim['rms_error_below_N'], 'N')} (RMS).",
            "",
        ]
        if "mean_error_N" in m:
            out += [
                "| force | window | mean error x, y [N] | RMS error x, y [N] | converged |",
                "|---|---|---|---|---|",
                f"| **{m['judged_on']} (judged)** | [{m['window_s'][0]:g}, {m['window_s'][1]:g}] "
                f"| {_pair(m['mean_error_N'])} | {_pair(m['rms_error_N'])} | {_yes(c.holds)} |",
            ]
            for label, entry in m.get("additional", {}).items():
                for wname in ("scoring", "after_motion"):
                    b = entry.get(wname)
                    if not b:
                        continue
                    ws = b["window_s"]
                    out.append(
                        f"| {label} | [{ws[0]:g}, {ws[1]:g}] | {_pair(b['mean_error_N'])} | "
                        f"{_pair(b['rms_error_N'])} | {'yes' if b['converged'] else 'no'} |"
                    )
            out += [
                "",
                "Only the first row decides the claim; the others are additional measurements "
                "(desired forces differ per scenario: the realistic variant asks for kN).",
            ]
    elif c.id == "contour-compensation":
        out.append(
            f"Measured on {m['run']}, W = ({m['weights'][0]:g}, {m['weights'][1]:g}) against "
            f"the same run with compensation disabled, window [{m['window_s'][0]:g}, "
            f"{m['window_s'][1]:g}] s. Holds when both RMS values are strictly lower with "
            f"compensation. Servo: {m.get('servo') or 'as in the scenario'}."
        )
        if "contour_error_rms_mm" in m:
            te = m["tracking_error_rms_mm"]
            out += [
                "",
                "| RMS [mm] | with | without |",
                "|---|---|---|",
                f"| contour error | {m['contour_error_rms_mm']['with']:.4g} | "
                f"{m['contour_error_rms_mm']['without']:.4g} |",
                f"| tracking error norm | {te['with']['norm']:.4g} | {te['without']['norm']:.4g} |",
                f"| tracking error x | {te['with']['x']:.4g} | {te['without']['x']:.4g} |",
                f"| tracking error y | {te['with']['y']:.4g} | {te['without']['y']:.4g} |",
                f"| tracking error along the path | {te['with']['along_path']:.4g} | "
                f"{te['without']['along_path']:.4g} |",
                f"| tracking error across the path | {te['with']['across_path']:.4g} | "
                f"{te['without']['across_path']:.4g} |",
                f"| commanded tip's contour error n.(P0 - X_c) | "
                f"{m['command_contour_error_rms_mm']['with']:.4g} | "
                f"{m['command_contour_error_rms_mm']['without']:.4g} |",
                f"| servo contour error n.(X_c - X) | "
                f"{m['servo_contour_error_rms_mm']['with']:.4g} | "
                f"{m['servo_contour_error_rms_mm']['without']:.4g} |",
            ]
        if m.get("sweep"):
            out += [
                "",
                "W sweep (W scaled from the paper's values):",
                "",
                "| scale | W1, W2 | contour RMS [mm] | tracking RMS [mm] | servo contour RMS [mm] "
                "| complete |",
                "|---|---|---|---|---|---|",
            ]
            for s in m["sweep"]:
                out.append(
                    f"| {s['scale']:g} | {s['weights'][0]:g}, {s['weights'][1]:g} | "
                    f"{_num(s['contour_error_rms_mm'], 4)} | "
                    f"{_num(s['tracking_error_rms_norm_mm'], 4)} | "
                    f"{_num(s['servo_contour_error_rms_mm'], 4)} | "
                    f"{'yes' if s['complete'] else 'no: ' + str(s['stop'])} |"
                )
        if m.get("servo_gain_study"):
            out += [
                "",
                "Servo stiffness (K_p and K_i of every cylinder scaled; W = (0.2, 0.3) vs off; "
                "not part of the verdict):",
                "",
                "| servo gains x | contour RMS with / without [mm] | tracking RMS with / without [mm] "
                "| servo contour RMS with / without [mm] | complete |",
                "|---|---|---|---|---|",
            ]
            for s in m["servo_gain_study"]:
                pair = lambda d: f"{_num(d['with'], 4)} / {_num(d['without'], 4)}"  # noqa: E731
                out.append(
                    f"| {s['servo_gain_scale']:g} | {pair(s['contour_error_rms_mm'])} | "
                    f"{pair(s['tracking_error_rms_norm_mm'])} | {pair(s['servo_contour_error_rms_mm'])} | "
                    f"{'yes' if s['complete'] else 'no'} |"
                )
    elif c.id == "npi-vs-pi":
        out += [
            "Stroke steps in free space, the other cylinders holding. Holds when the NPI's 2 % "
            "settling time is finite and shorter than the linear PI's on both cylinders.",
            "",
            "| cylinder | controller | 2 % settling [s] | 5 % settling [s] | overshoot [%] | "
            "rise to 90 % [s] |",
            "|---|---|---|---|---|---|",
        ]
        for joint in ("arm", "boom"):
            for kind, name in (("npi", "nonlinear PI"), ("pi", "linear PI")):
                r = m[joint][kind]
                out.append(
                    f"| {joint} ({m[joint]['step_mm']:g} mm) | {name} | "
                    f"{_num(r['settling_time_2pct_s'])} | {_num(r['settling_time_5pct_s'])} | "
                    f"{_num(r['overshoot_pct'], 1)} | {_num(r['rise_time_90pct_s'])} |"
                )
    return out


def _pair(values) -> str:
    return ", ".join(f"{v:.3g}" for v in values)


def _write_all(out_dir: Path, writers: Mapping[str, Writer]) -> list[Path]:
    """Write every file to a temporary name, then rename them all: all files or none."""
    out_dir.mkdir(parents=True, exist_ok=True)
    return write_all_atomic({out_dir / name: write for name, write in writers.items()})


def _figure_writer(fig, fmt: str = "png"):
    return lambda path: fig.savefig(path, format=fmt, dpi=120)


def _text_writer(text: str):
    return lambda path: path.write_text(text, encoding="utf-8")


def make_figures(
    results: Mapping[str, Result], windows: Windows = FULL_WINDOWS, quick: bool = False
) -> dict:
    """fig05 ... fig12 from the runs of :func:`reproduce` (name -> Figure); quick ones say so."""
    from excavsim.viz import plots

    comp, uncomp = results["levelling-compensated"], results["levelling-uncompensated"]
    labels = (
        f"with contour compensation (W1 = {PAPER_WEIGHTS[0]:g}, W2 = {PAPER_WEIGHTS[1]:g})",
        "without contour compensation",
    )
    figures = {
        "fig05.png": plots.fig05(comp, windows.force),
        "fig06.png": plots.fig06(comp, windows.force),
        "fig07.png": plots.fig07(comp, uncomp, labels, windows.tracking),
        "fig08.png": plots.fig08(comp, uncomp, labels, windows.tracking),
        "fig09.png": plots.fig09(comp, uncomp, labels, windows.tracking),
        "fig10.png": plots.fig10(comp, uncomp, labels, windows.tracking),
        "fig11.png": plots.fig11(results["step-arm-npi"], results["step-arm-pi"]),
        "fig12.png": plots.fig12(results["step-boom-npi"], results["step-boom-pi"]),
    }
    if quick:
        for fig in figures.values():
            fig.suptitle(
                "QUICK run: shortened for CI, not the paper's conditions",
                color="tab:red",
                fontsize="small",
            )
    return figures


def reproduce(
    out_dir: str | Path,
    quick: bool = False,
    progress: Progress | None = None,
    backend: Backend | None = None,
    figure_format: str = "png",
    animation: bool = True,
    report: bool = False,
) -> Report:
    """Run Section 4's scenarios, judge its claims, write figures, ``claims.md``, ``metrics.json``
    (and, with ``report``, the interactive ``report.html``).

    Parameters
    ----------
    out_dir : directory for the outputs (created; existing files of the same names replaced)
    quick : shortened runs for CI (verdicts labelled quick)
    progress : called as ``progress(description, fraction)`` with fraction in [0, 1]
    backend : plant/controller backend; default :func:`default_backend`
    figure_format : the figures' format, ``"png"``, ``"svg"`` or ``"pdf"``
    animation : also write :data:`ANIMATED_RUN`'s side view (``animation.mp4``, or ``.gif``)
    report : also write :data:`REPORT_NAME` (:mod:`excavsim.paper.reproduce_report`; needs
        plotly, ``excavsim[report]``), with the other files: all of them or none

    Raises whatever a run raises (e.g. ``ScenarioError``); nothing is written then. Without
    plotly, ``report=True`` raises :class:`~excavsim.viz.html_page.ReportError` before any run.
    """
    from excavsim.sim.simulate import simulate
    from excavsim.viz import animation as video
    from excavsim.viz.pyplot_figures import check_figure_format, close

    fmt = check_figure_format(figure_format)

    if report:
        from excavsim.viz.html_page import require_plotly

        require_plotly()  # before minutes of runs

    start = time.perf_counter()
    out_dir = Path(out_dir)
    backend = backend or default_backend()
    windows = QUICK_WINDOWS if quick else FULL_WINDOWS
    specs = plan(quick)
    scenarios = {spec.key: build_scenario(spec, quick) for spec in specs}  # bad input fails early
    results: dict[str, Result] = {}
    run_times: dict[str, float] = {}
    n_steps = len(specs) + 1
    for i, spec in enumerate(specs):
        if progress is not None:
            progress(f"running {spec.key}", i / n_steps)
        t0 = time.perf_counter()
        results[spec.key] = simulate(scenarios[spec.key], backend=backend)
        run_times[spec.key] = time.perf_counter() - t0
    if progress is not None:
        progress("measuring and drawing", len(specs) / n_steps)
    runs = {key: run_metrics(r, windows) for key, r in results.items()}
    servo = _servo_kind(scenarios["levelling-compensated"])
    claims = judge_claims(runs, windows, servo)
    figures = make_figures(results, windows, quick)
    measured = Report(
        claims=tuple(claims),
        runs=runs,
        quick=quick,
        backend=backend.value,
        windows=windows,
        out_dir=out_dir,
        elapsed_s=time.perf_counter() - start,
        run_times_s=run_times,
    )
    summary = measured.to_json()
    try:
        writers: dict[str, Writer] = {
            f"{Path(name).stem}.{fmt}": _figure_writer(fig, fmt) for name, fig in figures.items()
        }
        writers["claims.md"] = _text_writer(claims_markdown(measured))
        writers["metrics.json"] = _text_writer(
            json.dumps(summary, indent=2, allow_nan=False) + "\n"
        )
        with contextlib.ExitStack() as stack:
            movie = None
            if animation:  # encoded first, so that the report can embed it
                target = video.default_path(out_dir)

                def drawing(done: int, total: int) -> None:
                    if progress is not None and (done == total or done % 10 == 0):
                        progress(
                            f"drawing {target.name} ({done}/{total} frames)",
                            (len(specs) + 0.5 + 0.5 * done / total) / n_steps,
                        )

                movie = stack.enter_context(
                    video.encoded(
                        video.writer(results[ANIMATED_RUN], target, progress=drawing),
                        target.suffix,
                    )
                )
                writers[target.name] = video.copier(movie)
            if report:
                writers[REPORT_NAME] = _text_writer(
                    _report_page(measured, results, specs, summary, movie)
                )
            files = _write_all(out_dir, writers)
    finally:
        close(*figures.values())  # saved only: pyplot need not keep them
    if progress is not None:
        progress("done", 1.0)
    return dataclasses.replace(measured, files=tuple(files))


#: The interactive report :func:`reproduce` writes with ``report=True``.
REPORT_NAME = "report.html"


def _report_page(
    measured: Report, results, specs: list[RunSpec], summary: dict, animation=None
) -> str:
    """The HTML report of a reproduction (:mod:`excavsim.paper.reproduce_report`), with the
    ``animation`` file embedded when one is given."""
    from excavsim.paper.reproduce_report import ClaimRow, reproduce_report

    return reproduce_report(
        claims=[
            ClaimRow(c.id, c.holds, c.statement, key_numbers(c), c.reason) for c in measured.claims
        ],
        runs=measured.runs,
        results=results,
        quick=measured.quick,
        backend=measured.backend,
        windows=summary["windows_s"],
        thresholds=summary["thresholds"],
        run_times_s=measured.run_times_s,
        scenarios={spec.key: spec.scenario for spec in specs},
        animation=animation,
    )


def _servo_kind(scenario) -> str | None:
    try:
        kind = scenario.controller.servo.kind
    except AttributeError:
        return None
    return getattr(kind, "value", str(kind))
