"""The stroke servos designed at set-up for the run's own path (``[controller.servo] design``).

A servo designed for one line holds its margins there, and on another line may be slow where it
could be fast or unstable where the loop changed (docs/parts/controllers.md, "Servos designed
for the run's path"). With ``design = "pi"`` (or ``"pi-and-pressure-feedback"``) every run is set
up with the gains :func:`excavsim.analysis.servo_design.design_servo` gives for *its* path,
machine and control period, as ``excavsim tune`` (``--pressure-feedback``) would write them, at
:data:`DESIGN_POSES` poses. The design does not depend on the ground, F_d or the run's length,
so runs that differ only in those share it (a study's variants run the file's gains unless it
asks: study.variation.make_plan).

Designs are kept (files.design_cache: memory, and one JSON file per design on disk) under a key
over every input the design reads: the machine, the path, the control period, the servo section
(its gains are a failing cylinder's fallback and K_pf the design's start), the valve
feed-forward switch, the poses and the margins, and the package's sources. A design found again
is the same numbers (JSON keeps a float exactly), so a run is bitwise the same whether its design
was computed or read. Where the design equals the file's own values, the scenario is returned as
it is: a built-in scenario on its own path runs its file.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np

from excavsim.analysis import servo_design
from excavsim.analysis.servo_margins import GAIN_MARGIN_DB, PHASE_MARGIN_DEG
from excavsim.files import design_cache

#: Poses along the path the set-up design holds the margins at (ends included; `tune`: 51).
DESIGN_POSES = 21
#: The margins it holds there (those of `excavsim tune`, docs/parts/controllers.md).
DESIGN_GAIN_MARGIN_DB = GAIN_MARGIN_DB
DESIGN_PHASE_MARGIN_DEG = PHASE_MARGIN_DEG
_KIND = "servo"


#: The sweep KEYs (prefixes) that change what :func:`design_key` reads beside the servo section:
#: a study over one of them would need a design per variant (cli's note says so).
DESIGN_INPUT_KEYS = ("path.", "machine.", "stroke_step.", "timing.control_period")


def design_key(scenario) -> str:
    """The cache key of the design of ``scenario``'s servos (see the module docstring)."""
    ctrl = scenario.controller
    return design_cache.digest(
        _KIND,
        scenario.machine,
        scenario.path,
        scenario.stroke_step,
        scenario.timing.control_period,
        ctrl.servo,
        ctrl.tde_feedforward.enabled,
        DESIGN_POSES,
        DESIGN_GAIN_MARGIN_DB,
        DESIGN_PHASE_MARGIN_DEG,
    )


def _design(scenario, pressure_feedback: bool) -> dict:
    design = servo_design.design_servo(
        scenario,
        n_poses=DESIGN_POSES,
        gain_margin_db=DESIGN_GAIN_MARGIN_DB,
        phase_margin_deg=DESIGN_PHASE_MARGIN_DEG,
        pressure_feedback=pressure_feedback,
    )
    values = servo_design.tuned_values(scenario, design)  # (value, source): the value is run
    return {
        "values": {key: v for key, (v, _) in values.items()},
        "failed": [c.reason for c in design.cylinders if not c.feasible],  # "boom: why ..."
    }


def designed(scenario):
    """``scenario`` with its servos designed for its own path when ``[controller.servo] design``
    asks for it (one warning naming the cylinders whose design fails: they keep the file's
    gains); ``scenario`` itself when it does not, or when the design is the file's values."""
    from excavsim.config.scenario import ServoDesignMode

    mode = scenario.controller.servo.design
    if mode is ServoDesignMode.NONE:
        return scenario
    key = design_key(scenario)
    found = design_cache.load(_KIND, key)
    if found is None:
        found = _design(scenario, mode is ServoDesignMode.PI_AND_PRESSURE_FEEDBACK)
        design_cache.store(_KIND, key, found)
    if found["failed"]:  # one warning line for the run, however many cylinders failed
        warnings.warn(
            f"scenario {scenario.name!r}: servo design for the run's path: "
            + _failures(found["failed"]),
            stacklevel=3,
        )
    values = found["values"]
    sv = scenario.controller.servo
    if all(np.array_equal(np.asarray(getattr(sv, k), dtype=float), v) for k, v in values.items()):
        return scenario
    # the run's scenario object with the designed gains, as it is otherwise (its ``source`` stays
    # the file's text: the design is a step of the set-up, redone from the same inputs)
    servo = dataclasses.replace(
        sv, **{k: np.array(v, dtype=float) if isinstance(v, list) else v for k, v in values.items()}
    )
    controller = dataclasses.replace(scenario.controller, servo=servo)
    return dataclasses.replace(scenario, controller=controller)


def _failures(reasons: list[str]) -> str:
    """The cylinders' reasons in one clause: ``"boom, arm: <the reason>"`` where they agree."""
    names = [r.split(":", 1)[0] for r in reasons]
    tails = {r.split(":", 1)[1].strip() for r in reasons}
    if len(tails) == 1:
        return f"{', '.join(names)}: {tails.pop()}"
    return "; ".join(reasons)
