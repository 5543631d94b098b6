"""Scenarios: everything one closed-loop run needs, read from a TOML file and validated before it runs.

A scenario file (see ``data/scenarios/*.toml`` and ``docs/parts/scenarios.md``) names a machine,
the timing, the task (a tip path or a stroke step), the environment, the desired force, the
controller and, optionally, the scoring windows of a tip path (``[scoring]``; each window it leaves
out follows :func:`excavsim.analysis.scoring.default_windows`). Every quantity is written
``{ value = ..., unit = "..." }`` (``source = "..."`` is optional in user files; the built-ins give
one for every non-obvious value) and converted to SI once, by the same reader as the machine files
(:mod:`excavsim.files.toml_reader`). Switches are enums.

Everything that can be known before a run is checked when the file is read, with one line naming
the dotted key: types, units, signs, vector lengths, the timing rules, and that the task fits the
machine: every path vertex and a dense sampling of every segment (also shifted by the environment
offset and by the force loop's rest penetration F_d/K_e; for a fixed ground, the profile under the
path plus F_d/k_n instead) must be reachable by the inverse kinematics within the declared joint
ranges and cylinder strokes.

:meth:`Scenario.with_value` (one value by its dotted TOML key, in the file's units) and
:meth:`Scenario.replace` (fields of the dataclasses, in SI) both edit the parsed file and read it
again, so a changed scenario is validated exactly like a file and its ``source`` is the TOML text
that reproduces it.

The file's keys are declared once, in :data:`SCHEMA` (one :class:`KeySpec` per key: its dotted
TOML key, the :class:`Scenario` field it fills, its form, unit kind, shape, sign rule, whether it
is optional and its default, when it is used, and a one-line meaning). Derived from it: the
allowed keys of every table (``unknown key; allowed: ...``), the reading of every quantity,
vector and switch (:func:`_get`; ``[timing]`` and ``[controller]`` with its sections are read
whole by :func:`_read_part`), the field -> TOML table with which :meth:`Scenario.replace` writes
a change back, :data:`SCORING_WINDOWS`, and the key table of ``docs/parts/scenarios.md``
(``scripts/scenario_keys.py --write``; ``tests/test_docs.py`` fails when it is stale). Written by
hand in the readers: the cross-field rules (the timing multiple, the path's and the step's times
against the run, the reach of the task, the stroke step's pose and target, the ground profile's
order, which environment keys go with which ``kind``, the scoring windows' defaults and order),
the forms read by hand (points, sinusoids, the machine and its overrides, ``name`` and
``description``), and the special cases of the writer (free space, a stroke step's ``[path]``).

Adding a controller setting is one dataclass field (e.g. ``ServoSpec.deadband``) and one
:data:`SCHEMA` row (``_q("controller.servo.deadband", "controller.servo.deadband", "voltage",
NON_NEGATIVE, "the valve deadband")``, placed where it is read), plus its use in the controller
and the key in the scenario files; the reader, ``replace``/``with_value``, the messages and the
documented table follow (rerun ``scripts/scenario_keys.py --write``).
"""

from __future__ import annotations

import copy
import dataclasses
import enum
import functools
import json
import math
import re
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from excavsim.analysis.scoring import Windows, default_windows
from excavsim.control.cascade import Architecture, FeedforwardLoad, ReferenceTiming
from excavsim.control.force_sensing import ForceSensorKind, ForceSensorParams
from excavsim.control.trajectory import LinePath, PolylinePath
from excavsim.files.bounds import MAX_NAME, MAX_PLANT_STEPS, MAX_TICKS, Bound
from excavsim.files.toml_reader import (
    ANY,
    NON_NEGATIVE,
    POSITIVE,
    Reader,
    load_toml,
    parse_toml,
    structure_problem,
)
from excavsim.files.units import KINDS, si_unit
from excavsim.model import kinematics, linkage
from excavsim.model.environment import MAX_GROUND_VERTICES, FixedGround, Sinusoid, SpringDamper
from excavsim.model.machine import JOINTS, Machine, MachineError, builtin_machines

# The most vertices of a path (its reach is checked every _SAMPLE_SPACING along it).
MAX_PATH_POINTS = 256
# Tip-path samples for the reach check: each segment at this spacing or finer [m].
_SAMPLE_SPACING = 0.01
# Relative tolerance of "control_period is a whole multiple of plant_step".
_MULTIPLE_TOLERANCE = 1e-9


class ScenarioError(ValueError):
    """A scenario file or value that cannot describe a run; one line naming the dotted key."""


class ServoKind(enum.Enum):
    """Cylinder stroke servo law (docs/basis.md §5, Eq. 15)."""

    NPI = "npi"  # nonlinear PI: the integral leaks by a / (a + edot^2) per tick
    PI = "pi"  # linear PI baseline: the same law with a -> infinity


class ServoDesignMode(enum.Enum):
    """Whether the stroke servos are designed at set-up for the run's own path
    (``[controller.servo] design``; sim.servo_for_path, docs/parts/controllers.md)."""

    NONE = "none"  # the file's gains as they are
    PI = "pi"  # K_p, K_i, K_ff designed for the run's path, as `excavsim tune`
    PI_AND_PRESSURE_FEEDBACK = (
        "pi-and-pressure-feedback"  # and K_pf, omega_pf (tune --pressure-feedback)
    )


#: The ``[controller.servo]`` values ``design`` writes at set-up. Changing one (``with_value``,
#: ``replace``, ``--set``, a sweep's KEY) sets ``design = "none"`` with it, so that the value set
#: is the value run, unless ``design`` is given in the same change (:func:`sets_servo_values`).
DESIGNED_SERVO_KEYS = tuple(
    f"controller.servo.{k}"
    for k in (
        "proportional_gain",
        "integral_gain",
        "feedforward_gain",
        "pressure_feedback_gain",
        "pressure_feedback_cutoff",
    )
)


def sets_servo_values(keys) -> bool:
    """True when a change of the dotted ``keys`` (an element ``[i]``, a ``.unit`` or ``.value``
    included) sets a value of :data:`DESIGNED_SERVO_KEYS` and does not give
    ``controller.servo.design``: the change turns the set-up design off."""
    bases = {re.sub(r"\[\d+\]$", "", k).removesuffix(".unit").removesuffix(".value") for k in keys}
    return not bases.isdisjoint(DESIGNED_SERVO_KEYS) and "controller.servo.design" not in bases


class ContactKind(enum.Enum):
    """The environment's contact law (``[environment] kind``)."""

    SPRING_DAMPER = "spring-damper"  # the paper's Eq. (24), on the reference path plus an offset
    FIXED_GROUND = "fixed-ground"  # a terrain polyline fixed in the world (not in the paper)


class Integrator(enum.Enum):
    """How the plant is integrated over a control period (``[timing] integrator``;
    :mod:`excavsim.model.integration`)."""

    RK4 = "rk4"  # fixed-step classical RK4 at plant_step
    BS32 = "bs32"  # Bogacki-Shampine 3(2), error-controlled to rtol/atol
    DP54 = "dp54"  # Dormand-Prince 5(4), error-controlled to rtol/atol


class PathKind(enum.Enum):
    """What the run asks of the machine."""

    LINE = "line"  # straight tip path, quintic time law
    POLYLINE = "polyline"  # straight segments, stopping at each corner
    STROKE_STEP = "stroke-step"  # a step on one cylinder's stroke reference, free space


def _array(value: Any, shape: tuple[int, ...], name: str) -> np.ndarray:
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ScenarioError(f"{name}: must be an array of numbers, got {value!r}") from None
    if len(shape) == 2 and a.size == 0:
        a = a.reshape(0, shape[1])
    ok = a.ndim == len(shape) and all(s in (-1, n) for s, n in zip(shape, a.shape, strict=True))
    if not ok:
        want = "(N, 2)" if shape == (-1, 2) else str(shape)
        raise ScenarioError(f"{name}: must have shape {want}, got shape {a.shape}")
    a.setflags(write=False)
    return a


def _set_arrays(obj: Any, shapes: Mapping[str, tuple[int, ...]]) -> None:
    for name, shape in shapes.items():
        value = _array(getattr(obj, name), shape, f"{type(obj).__name__}.{name}")
        object.__setattr__(obj, name, value)


# ------------------------------------------------------------------------------------ the parts
@dataclass(frozen=True)
class Timing:
    """Run length and the two rates (docs/basis.md §7.1): the command is held over each period.

    Parameters
    ----------
    duration : T_end [s]
    control_period : delta [s], a whole multiple of ``plant_step``
    plant_step : h, the fixed RK4 step of the plant [s] (``integrator`` rk4)
    integrator : how the plant is advanced over a period (:class:`Integrator`)
    rtol, atol : the error-controlled integrators' relative and (scaled) absolute local-error
        tolerances [-] (:mod:`excavsim.model.integration`)
    """

    duration: float
    control_period: float
    plant_step: float
    integrator: Integrator = Integrator.DP54
    rtol: float = 1e-7
    atol: float = 1e-7

    @property
    def substeps(self) -> int:
        """Plant steps per control period, n = delta / h [-]."""
        return round(self.control_period / self.plant_step)


@dataclass(frozen=True, eq=False)
class PathSpec:
    """The tip task.

    Parameters
    ----------
    kind : line, polyline or stroke-step
    points : (N, 2) vertices (x, y) in the order of travel [m]; (0, 2) for a stroke step
    start_time, end_time : the motion's start and end [s] (stroke step: the step time and the
        run's end)
    orientation : constant bucket angle gamma_r [rad] (stroke step: the pose's gamma)
    """

    kind: PathKind
    points: np.ndarray
    start_time: float
    end_time: float
    orientation: float

    def __post_init__(self) -> None:
        _set_arrays(self, {"points": (-1, 2)})


@dataclass(frozen=True, eq=False)
class StrokeStepSpec:
    """A step on one cylinder's stroke reference, the others holding (docs/basis.md §8.2).

    Parameters
    ----------
    joint : 0 boom, 1 arm, 2 bucket
    size : step of the stroke reference [m] (positive extends)
    time : when the step is applied [s]
    pose : (3,) initial joint angles [rad]; the machine starts there at rest
    """

    joint: int
    size: float
    time: float
    pose: np.ndarray

    def __post_init__(self) -> None:
        _set_arrays(self, {"pose": (3,)})


@dataclass(frozen=True, eq=False)
class EnvironmentSpec:
    """The environment: the spring-damper of Eq. (24), located at the reference path plus
    ``offset`` (``kind`` spring-damper, the default), or a fixed ground (``kind`` fixed-ground).

    Parameters
    ----------
    enabled : False for free space (the sinusoids are zero when the file gives none)
    stiffness : (x, y) K_e(t) [N/m], :class:`excavsim.model.environment.Sinusoid`
    damping : (x, y) B_e(t) [N s/m]
    unilateral : True: the surface can only push, F_e,i = min(., 0)
    offset : (2,) Delta_e, environment = reference path + offset [m]
    kind : the contact law; for a fixed ground the five spring-damper fields above are unused
        (zero sinusoids, bilateral, zero offset)
    ground : the fixed ground (:class:`excavsim.model.environment.FixedGround`: profile [m],
        normal stiffness [N/m] and damping [N s/m], friction coefficient [-], slip velocity
        [m/s]) when ``kind`` is fixed-ground, else None
    """

    enabled: bool
    stiffness: tuple[Sinusoid, Sinusoid]
    damping: tuple[Sinusoid, Sinusoid]
    unilateral: bool
    offset: np.ndarray
    kind: ContactKind = ContactKind.SPRING_DAMPER
    ground: FixedGround | None = None

    def __post_init__(self) -> None:
        _set_arrays(self, {"offset": (2,)})
        for name in ("stiffness", "damping"):
            value = tuple(getattr(self, name))
            if len(value) != 2 or not all(isinstance(s, Sinusoid) for s in value):
                raise ScenarioError(f"EnvironmentSpec.{name}: must be two Sinusoid (x, y)")
            object.__setattr__(self, name, value)
        if not isinstance(self.kind, ContactKind):
            raise ScenarioError(f"EnvironmentSpec.kind: must be a ContactKind, got {self.kind!r}")
        fixed = self.kind is ContactKind.FIXED_GROUND
        if fixed and not isinstance(self.ground, FixedGround):
            raise ScenarioError(
                f"EnvironmentSpec.ground: kind fixed-ground needs a FixedGround, got {self.ground!r}"
            )
        if not fixed and self.ground is not None:
            raise ScenarioError(
                "EnvironmentSpec.ground: only used with kind fixed-ground; give None"
            )


@dataclass(frozen=True, eq=False)
class ImpedanceSpec:
    """Target impedance per axis and the adaptive law (Eqs. 20-21).

    ``mass`` (2,) M [kg], ``damping`` (2,) B [N s/m], ``adaptation_gain`` eta [-] (per tick),
    as the file gives them. ``reference_stiffness`` (2,) [N/m] or None: the mean ground stiffness
    M and B are given for; when set, a run on another ground scales them per axis by its mean
    stiffness over this; with ``reference_damping`` (2,) [N s/m] too, M, B and eta are fitted to
    keep the force loop's roots on the run's mean ground, or, where no fit exists, M and B scaled
    by the larger of both ratios (:func:`excavsim.analysis.force_loop.impedance_for_ground`).
    """

    mass: np.ndarray
    damping: np.ndarray
    adaptation_gain: float
    reference_stiffness: np.ndarray | None = None
    reference_damping: np.ndarray | None = None

    def __post_init__(self) -> None:
        _set_arrays(self, {"mass": (2,), "damping": (2,)})
        if self.reference_stiffness is not None:
            _set_arrays(self, {"reference_stiffness": (2,)})
        if self.reference_damping is not None:
            if self.reference_stiffness is None:
                raise ScenarioError(
                    "controller.impedance.reference_damping: given without "
                    "reference_stiffness; give both or neither"
                )
            _set_arrays(self, {"reference_damping": (2,)})


@dataclass(frozen=True)
class ReferenceModelSpec:
    """Mode B rigid-body reference model (docs/basis.md §4.8).

    ``orientation_kp`` [1/s^2] and ``orientation_kd`` [1/s] of the PD on gamma;
    ``inertia_estimate_scale`` [-]: the model's TDE uses D~ = scale diag D(theta0).
    """

    orientation_kp: float
    orientation_kd: float
    inertia_estimate_scale: float


@dataclass(frozen=True, eq=False)
class ServoSpec:
    """Per-cylinder stroke servo (Eq. 15, docs/basis.md §5), arrays ordered (boom, arm, bucket).

    ``proportional_gain`` K_p [V/m], ``integral_gain`` K_i [V/(m s)], ``feedforward_gain`` K_ff
    [s^2], ``leak_constant`` a [(m/s)^2] (NPI only); the dynamic pressure feedback [A]
    (control.pressure_feedback): ``pressure_feedback_gain`` K_pf [V/Pa] (0: off) and
    ``pressure_feedback_cutoff`` omega_pf [rad/s]; ``design``: the gains designed at set-up
    for the run's own path (the file's values are then the fallback of a cylinder whose design
    fails).
    """

    kind: ServoKind
    proportional_gain: np.ndarray
    integral_gain: np.ndarray
    feedforward_gain: np.ndarray
    leak_constant: float
    pressure_feedback_gain: np.ndarray = field(default_factory=lambda: np.zeros(3))
    pressure_feedback_cutoff: float = 0.0
    design: ServoDesignMode = ServoDesignMode.NONE

    def __post_init__(self) -> None:
        _set_arrays(
            self,
            {
                "proportional_gain": (3,),
                "integral_gain": (3,),
                "feedforward_gain": (3,),
                "pressure_feedback_gain": (3,),
            },
        )


@dataclass(frozen=True, eq=False)
class ContourSpec:
    """Contour compensation (Eqs. 16-18): ``weights`` (2,) W1, W2 [-]."""

    enabled: bool
    weights: np.ndarray

    def __post_init__(self) -> None:
        _set_arrays(self, {"weights": (2,)})


@dataclass(frozen=True)
class TdeFeedforwardSpec:
    """The optional valve feed-forward (docs/basis.md §4.6): the orifice inverted for the stroke
    rate reference against a load, ``load`` the feed-forward's TDE (D~ = scale diag D(theta0)) or
    the static G(q) + J^T F_d (:mod:`excavsim.control.valve_feedforward`)."""

    enabled: bool
    inertia_estimate_scale: float
    load: FeedforwardLoad = FeedforwardLoad.TDE


@dataclass(frozen=True, eq=False)
class ForceFeedbackSpec:
    """The outer loop on the machine's measured force (paper architecture,
    :mod:`excavsim.control.force_feedback`): ``integral_gain`` (2,) k_F [1/s]."""

    enabled: bool = False
    integral_gain: np.ndarray | None = None  # None: designed from the model at the run's setup

    def __post_init__(self) -> None:
        if self.integral_gain is not None:
            _set_arrays(self, {"integral_gain": (2,)})


@dataclass(frozen=True)
class ControllerSpec:
    """The integrated controller of Fig. 3 (docs/basis.md §4)."""

    architecture: Architecture
    impedance: ImpedanceSpec
    reference_model: ReferenceModelSpec
    servo: ServoSpec
    contour: ContourSpec
    tde_feedforward: TdeFeedforwardSpec
    reference_timing: ReferenceTiming = ReferenceTiming.ALIGNED
    force_feedback: ForceFeedbackSpec = field(default_factory=ForceFeedbackSpec)


# ------------------------------------------------------------------------------------ the schema
@dataclass(frozen=True)
class KeySpec:
    """One key of the scenario file: where it is, what fills it and what it must obey.

    ``form`` says how the key is written and read:

    - ``"quantity"``: ``{ value = ..., unit = "..." }`` of the unit family ``kind``
      (:data:`excavsim.files.units.KINDS`), a scalar (``shape`` ``()``) or a list of
      ``shape[0]`` numbers named ``elements``, every number obeying ``rule``;
    - ``"points"``: a quantity whose value is a list of [x, y] pairs (``shape`` ``(-1, 2)``);
    - ``"sinusoid"``: one ``{ offset, amplitude, angular_frequency, unit }`` table per element,
      under the keys ``<key>_<element>`` (``stiffness_x``, ``stiffness_y``); ``rule`` is the
      offset's;
    - ``"choice"``: a text, one of ``choices`` (an enum class, or texts read as their index);
    - ``"bool"``, ``"text"``; ``"machine"`` (a machine name or file), ``"table"`` (free
      tables).

    ``field`` is the dotted path of the :class:`Scenario` field the key fills (None: none).
    ``optional``: the key may be left out (then ``default``, when not None, is its value);
    ``when`` words when the key is used (empty: always); ``meaning`` is one line for the docs.
    """

    key: str  # the dotted TOML key
    field: str | None
    form: str = "quantity"
    kind: str = ""
    shape: tuple[int, ...] = ()
    elements: tuple[str, ...] = ()
    rule: str = ANY
    choices: type[enum.Enum] | tuple[str, ...] | None = None
    optional: bool = False
    default: Any = None
    when: str = ""
    meaning: str = ""
    #: the value's physical range in SI; None: its kind's (excavsim.files.bounds.BOUNDS)
    bound: Bound | None = None

    @property
    def name(self) -> str:
        """The key inside its table (the last part of ``key``)."""
        return self.key.rsplit(".", 1)[-1]

    @property
    def table(self) -> str:
        """The dotted key of the table the key is in ("" for the top level)."""
        return self.key.rpartition(".")[0]

    @property
    def file_names(self) -> tuple[str, ...]:
        """The key(s) the file writes inside the table: one, or one per sinusoid element."""
        if self.form == "sinusoid":
            return tuple(f"{self.name}_{e}" for e in self.elements)
        return (self.name,)

    @property
    def write_kind(self) -> str:
        """How :meth:`Scenario.replace` writes the field: a unit kind or the value's type."""
        if self.form == "sinusoid":
            return f"sinusoids:{self.kind}"
        if self.form == "choice":
            return "enum" if isinstance(self.choices, type) else "joint"
        if self.form in ("text", "bool"):
            return self.form
        return self.kind


_XY = ("x", "y")
_TIP = 'path.kind is "line" or "polyline"'
_STEP = 'path.kind = "stroke-step"'
_SPRING = 'environment.kind = "spring-damper"'
_GROUND = 'environment.kind = "fixed-ground"'
_P, _N, _A = POSITIVE, NON_NEGATIVE, ANY
#: The range of an inertia-estimate scale D~ = scale diag D(theta0): TDE needs rho(I - D^-1 D~) < 1,
#: about scale < 2; far beyond it the estimate is not one (and the model's solve fails).
_SCALE = Bound(1e-3, 100.0, "-")


def _q(key: str, field: str | None, kind: str, rule: str, meaning: str, **kw: Any) -> KeySpec:
    return KeySpec(key, field, "quantity", kind, rule=rule, meaning=meaning, **kw)


#: THE scenario file's keys, in the order they are read: TOML key, the Scenario field it fills,
#: its form, unit kind, shape, rule, whether optional, when it is used and its meaning. The allowed
#: keys of every table, the values a reader reads generically (quantities, vectors, switches, the
#: controller's sections as a whole), the field -> TOML table of Scenario.replace and the key table
#: of docs/parts/scenarios.md (scripts/scenario_keys.py --write; tests/test_docs.py keeps it
#: current) all come from here. The cross-field rules are written by hand in the readers.
SCHEMA: tuple[KeySpec, ...] = (
    KeySpec(
        "name", "name", "text", meaning="the scenario's name; the built-ins use their file name"
    ),
    KeySpec(
        "description",
        "description",
        "text",
        optional=True,
        default="",
        meaning="one line for listings",
    ),
    KeySpec(
        "machine",
        "machine",
        "machine",
        meaning='a built-in machine name ("paper") or a path to a machine .toml, relative to the '
        "scenario file's folder",
    ),
    KeySpec(
        "machine_overrides",
        None,
        "table",
        optional=True,
        meaning="changed machine values in tables that mirror the machine file, e.g. "
        '`[machine_overrides.boom]` `mass = { value = 1300, unit = "kg" }`; '
        '`with_value("machine.…")` writes these',
    ),
    _q("timing.duration", "timing.duration", "time", _P, "T_end, the run's length"),
    _q(
        "timing.control_period",
        "timing.control_period",
        "time",
        _P,
        "δ, the period of every control loop (the command is held between ticks); a whole "
        "multiple of h, at most T_end",
    ),
    _q(
        "timing.plant_step",
        "timing.plant_step",
        "time",
        _P,
        "h, the step of fixed-step RK4 (integrator `rk4`); the other integrators choose theirs",
    ),
    KeySpec(
        "timing.integrator",
        "timing.integrator",
        "choice",
        choices=Integrator,
        optional=True,
        default=Integrator.DP54,
        meaning="how the plant is advanced over a control period: `rk4` fixed steps of h, or an "
        "error-controlled pair, `bs32` (Bogacki-Shampine 3(2)) or `dp54` (Dormand-Prince 5(4)), "
        "its steps chosen for rtol/atol (docs/model.md, Integration)",
    ),
    _q(
        "timing.rtol",
        "timing.rtol",
        "dimensionless",
        _P,
        "relative tolerance of the local error per step (`bs32`, `dp54`)",
        optional=True,
        default=1e-7,
        bound=Bound(1e-12, 1e-1, "-"),
    ),
    _q(
        "timing.atol",
        "timing.atol",
        "dimensionless",
        _P,
        "absolute tolerance of the local error, in units of each state's nominal size: 1 rad, "
        "1 rad/s, the supply pressure, the spool's full stroke, its natural frequency "
        "(`bs32`, `dp54`)",
        optional=True,
        default=1e-7,
        bound=Bound(1e-12, 1e-1, "-"),
    ),
    KeySpec("path.kind", "path.kind", "choice", choices=PathKind, meaning="the task"),
    KeySpec(
        "path.points",
        "path.points",
        "points",
        "length",
        (-1, 2),
        when=_TIP,
        meaning="the vertices in the order of travel: exactly 2 for `line`, at least 2 for "
        "`polyline`, consecutive ones different",
    ),
    _q(
        "path.start_time",
        "path.start_time",
        "time",
        _N,
        "start of the quintic time law over [start, end] (`polyline` stops at each corner)",
        when=_TIP,
    ),
    _q(
        "path.end_time",
        "path.end_time",
        "time",
        _P,
        "end of the motion, after the start and at most T_end; the path then holds",
        when=_TIP,
    ),
    _q(
        "path.orientation",
        "path.orientation",
        "angle",
        _A,
        "γ_r, the constant bucket angle along the path",
        when=_TIP,
    ),
    KeySpec(
        "stroke_step.joint",
        "stroke_step.joint",
        "choice",
        choices=JOINTS,
        when=_STEP,
        meaning="the cylinder that steps; the others hold",
    ),
    _q(
        "stroke_step.size",
        "stroke_step.size",
        "length",
        _A,
        "the step of the stroke reference, ≠ 0; positive extends",
        when=_STEP,
    ),
    _q(
        "stroke_step.time",
        "stroke_step.time",
        "time",
        _N,
        "when the step is applied, before T_end",
        when=_STEP,
    ),
    _q(
        "stroke_step.pose",
        "stroke_step.pose",
        "angle",
        _A,
        "the initial joint angles (θ1, θ2, θ3); the machine starts there at rest",
        shape=(3,),
        elements=JOINTS,
        when=_STEP,
    ),
    KeySpec(
        "environment.enabled",
        "environment.enabled",
        "bool",
        meaning="`false` means free space; the other environment keys may then be left out",
    ),
    KeySpec(
        "environment.kind",
        "environment.kind",
        "choice",
        choices=ContactKind,
        optional=True,
        default=ContactKind.SPRING_DAMPER,
        meaning="the contact law: the paper's Eq. (24) on the path, or a fixed ground "
        "(docs/parts/hydraulics_environment.md); the keys of the other kind are rejected",
    ),
    KeySpec(
        "environment.unilateral",
        "environment.unilateral",
        "bool",
        when=_SPRING,
        meaning="`true` clips each axis to F_e,i = min(·, 0), so the surface only pushes; "
        "`false` is bilateral, the paper's law",
    ),
    _q(
        "environment.offset",
        "environment.offset",
        "length",
        _A,
        "Δ_e: the environment lies at X_e(t) = X_r(t) + Δ_e",
        shape=(2,),
        elements=_XY,
        when=_SPRING,
    ),
    KeySpec(
        "environment.stiffness",
        "environment.stiffness",
        "sinusoid",
        "stiffness",
        (2,),
        _XY,
        _P,
        when=_SPRING,
        meaning="K_e(t) per axis (Eq. 24); offset > 0, |amplitude| ≤ offset",
    ),
    KeySpec(
        "environment.damping",
        "environment.damping",
        "sinusoid",
        "damping",
        (2,),
        _XY,
        _N,
        when=_SPRING,
        meaning="B_e(t) per axis; |amplitude| ≤ offset",
    ),
    KeySpec(
        "environment.profile",
        "environment.ground.profile",
        "points",
        "length",
        (-1, 2),
        when=_GROUND,
        meaning=f"2 to {MAX_GROUND_VERTICES} vertices in the world frame, x strictly increasing; "
        "the ground is below the line, which continues along its end segments",
    ),
    _q(
        "environment.normal_stiffness",
        "environment.ground.normal_stiffness",
        "stiffness",
        _P,
        "k_n, the ground's normal stiffness",
        when=_GROUND,
    ),
    _q(
        "environment.normal_damping",
        "environment.ground.normal_damping",
        "damping",
        _N,
        "b_n, the ground's normal damping",
        when=_GROUND,
    ),
    _q(
        "environment.friction_coefficient",
        "environment.ground.friction_coefficient",
        "dimensionless",
        _N,
        "Coulomb μ",
        when=_GROUND,
    ),
    _q(
        "environment.slip_velocity",
        "environment.ground.slip_velocity",
        "velocity",
        _P,
        "v_s of the regularised friction μF_n tanh(v_t/v_s)",
        when=_GROUND,
    ),
    _q(
        "force.desired",
        "desired_force",
        "force",
        _A,
        "F_d, the force the tip should exert on the environment; negative y presses down. "
        "Required when the environment is enabled, else 0",
        shape=(2,),
        elements=_XY,
        optional=True,
    ),
    KeySpec(
        "controller.architecture",
        "controller.architecture",
        "choice",
        choices=Architecture,
        meaning="Mode B, docs/basis.md §4.8 (impedance on a rigid-body reference model that the "
        "plant tracks), or Mode A, docs/basis.md §4 (admittance through the hydraulics)",
    ),
    KeySpec(
        "controller.reference_timing",
        "controller.reference_timing",
        "choice",
        choices=ReferenceTiming,
        optional=True,
        default=ReferenceTiming.ALIGNED,
        meaning="which instant of the commanded motion the servos track at tick k: the command "
        "at t_k (aligned), or after this tick's update, t_(k+1) (next-tick, the earlier reading, "
        "one tick ahead; docs/model.md)",
    ),
    _q(
        "controller.impedance.mass",
        "controller.impedance.mass",
        "mass",
        _P,
        "the target M (Eqs. 20–21)",
        shape=(2,),
        elements=_XY,
    ),
    _q(
        "controller.impedance.damping",
        "controller.impedance.damping",
        "damping",
        _P,
        "the target B (Eqs. 20–21)",
        shape=(2,),
        elements=_XY,
    ),
    _q(
        "controller.impedance.adaptation_gain",
        "controller.impedance.adaptation_gain",
        "dimensionless",
        _N,
        "η of the adaptive law, applied once per tick",
    ),
    _q(
        "controller.impedance.reference_stiffness",
        "controller.impedance.reference_stiffness",
        "stiffness",
        _P,
        "the mean ground stiffness M and B are given for: a run scales M and B by its ground's "
        "mean stiffness over this, which keeps the force loop's roots (only up where the "
        "ground's stiffness reaches 0; docs/parts/controllers.md). Left out: M and B as given",
        shape=(2,),
        elements=_XY,
        optional=True,
    ),
    _q(
        "controller.impedance.reference_damping",
        "controller.impedance.reference_damping",
        "damping",
        _P,
        "the mean ground damping M and B are given for (with reference_stiffness): on another "
        "ground M, B and η are fitted so that the force loop keeps its roots, or, where no fit "
        "exists (a ground softened with its damping kept), M and B scale by the larger of the "
        "stiffness' and the damping's ratio (docs/parts/controllers.md). Left out: the "
        "stiffness' ratio alone",
        shape=(2,),
        elements=_XY,
        optional=True,
    ),
    _q(
        "controller.reference_model.orientation_kp",
        "controller.reference_model.orientation_kp",
        "per_second_squared",
        _P,
        "Mode B: K_P of the reference model's PD on γ",
    ),
    _q(
        "controller.reference_model.orientation_kd",
        "controller.reference_model.orientation_kd",
        "per_second",
        _P,
        "Mode B: K_D of the reference model's PD on γ",
    ),
    _q(
        "controller.reference_model.inertia_estimate_scale",
        "controller.reference_model.inertia_estimate_scale",
        "dimensionless",
        _P,
        "Mode B: the model's TDE uses D̃ = scale·diag D(θ0)",
        bound=_SCALE,
    ),
    KeySpec(
        "controller.servo.kind",
        "controller.servo.kind",
        "choice",
        choices=ServoKind,
        meaning="the nonlinear PI of Eq. (15), or the linear PI baseline (a → ∞)",
    ),
    _q(
        "controller.servo.proportional_gain",
        "controller.servo.proportional_gain",
        "gain_v_per_m",
        _P,
        "K_p per cylinder",
        shape=(3,),
        elements=JOINTS,
    ),
    _q(
        "controller.servo.integral_gain",
        "controller.servo.integral_gain",
        "gain_v_per_m_s",
        _P,
        "K_i per cylinder",
        shape=(3,),
        elements=JOINTS,
    ),
    _q(
        "controller.servo.feedforward_gain",
        "controller.servo.feedforward_gain",
        "time_squared",
        _N,
        "K_ff, the gain of the stroke acceleration inside the integral",
        shape=(3,),
        elements=JOINTS,
    ),
    _q(
        "controller.servo.leak_constant",
        "controller.servo.leak_constant",
        "speed_squared",
        _P,
        "a, the NPI leak (unused by `pi`)",
    ),
    _q(
        "controller.servo.pressure_feedback_gain",
        "controller.servo.pressure_feedback_gain",
        "gain_v_per_pa",
        _N,
        "K_pf of the dynamic pressure feedback u_pf = −K_pf·highpass(p1 − (A2/A1)·p2), added "
        "inside the saturation of Eq. 15 [A]; 0: off",
        shape=(3,),
        elements=JOINTS,
        optional=True,
        default=np.zeros(3),
    ),
    _q(
        "controller.servo.pressure_feedback_cutoff",
        "controller.servo.pressure_feedback_cutoff",
        "angular_frequency",
        _N,
        "ω_pf, the corner of the pressure feedback's first-order high-pass",
        optional=True,
        default=0.0,
    ),
    KeySpec(
        "controller.servo.design",
        "controller.servo.design",
        "choice",
        choices=ServoDesignMode,
        optional=True,
        default=ServoDesignMode.NONE,
        meaning="`none`: the gains above; `pi`: K_p, K_i, K_ff designed at set-up for the run's "
        "own path (GM ≥ 6 dB, PM ≥ 45°, as `excavsim tune`; cached); "
        "`pi-and-pressure-feedback`: K_pf, ω_pf too (as `tune --pressure-feedback`); the "
        "gains above stay the fallback (docs/parts/controllers.md)",
    ),
    KeySpec(
        "controller.contour.enabled",
        "controller.contour.enabled",
        "bool",
        meaning="the contour compensation of Eqs. 16–18",
    ),
    _q(
        "controller.contour.weights",
        "controller.contour.weights",
        "dimensionless",
        _N,
        "the contour weights",
        shape=(2,),
        elements=("W1", "W2"),
    ),
    KeySpec(
        "controller.tde_feedforward.enabled",
        "controller.tde_feedforward.enabled",
        "bool",
        meaning="Mode A's optional TDE valve feed-forward (docs/basis.md §4.6)",
    ),
    _q(
        "controller.tde_feedforward.inertia_estimate_scale",
        "controller.tde_feedforward.inertia_estimate_scale",
        "dimensionless",
        _P,
        "Mode A: the feed-forward uses D̃ = scale·diag D(θ0)",
        bound=_SCALE,
    ),
    KeySpec(
        "controller.tde_feedforward.load",
        "controller.tde_feedforward.load",
        "choice",
        choices=FeedforwardLoad,
        optional=True,
        default=FeedforwardLoad.TDE,
        meaning="the load the feed-forward's orifice inverse works against: `tde`, its time-delay "
        "estimate (docs/basis.md §4.6), or `static`, G(θ) + Jᵀ F_d at the measured pose (no TDE; "
        "docs/parts/controllers.md); with either, set the servo's K_ff = 0",
    ),
    KeySpec(
        "controller.force_feedback.enabled",
        "controller.force_feedback.enabled",
        "bool",
        meaning="Mode B: the outer loop on the machine's measured force, which corrects the "
        "model's F_d (docs/parts/controllers.md); the section may be left out (off)",
    ),
    _q(
        "controller.force_feedback.integral_gain",
        "controller.force_feedback.integral_gain",
        "per_second",
        _N,
        "k_F of Δ_(k+1) = Δ_k + k_F δ (F_d − F_m,k), the correction limited to ±|F_d|. "
        "Left out: designed from the model for 10 dB and 60° at the run's setup",
        shape=(2,),
        elements=_XY,
        optional=True,
    ),
    KeySpec(
        "force_sensor.kind",
        "force_sensor.kind",
        "choice",
        choices=ForceSensorKind,
        optional=True,
        default=ForceSensorKind.TIP_SENSOR,
        meaning="the controller's contact force: a force sensor at the tip, or estimated from the "
        "chamber pressures and the arm's model (docs/parts/controllers.md); the section may be "
        "left out (an ideal tip sensor)",
    ),
    _q(
        "force_sensor.noise",
        "force_sensor.noise",
        "force",
        _N,
        "standard deviation of the sensor's white noise per axis, one draw per tick",
        shape=(2,),
        elements=_XY,
        optional=True,
        default=np.zeros(2),
    ),
    _q(
        "force_sensor.cutoff",
        "force_sensor.cutoff",
        "angular_frequency",
        _N,
        "cut-off of the first-order low-pass on the reading; 0: no filter",
        optional=True,
        default=0.0,
    ),
    _q(
        "force_sensor.seed",
        "force_sensor.seed",
        "dimensionless",
        _N,
        "seed of the noise (an integer); the same seed gives the same run",
        optional=True,
        default=0.0,
        bound=Bound(1.0, 2.0**63, "-"),
    ),
    KeySpec(
        "force_sensor.friction_model",
        "force_sensor.friction_model",
        "bool",
        optional=True,
        default=True,
        meaning="the pressure estimate subtracts the friction model of Eq. 9 (false: it does not "
        "know the friction)",
    ),
    _q(
        "scoring.tracking",
        "scoring.tracking",
        "time",
        _N,
        "the contour, tracking and stroke errors' window; start < end ≤ T_end. Default: "
        "[path.start_time + 0.5 s, path.end_time]",
        shape=(2,),
        elements=("start", "end"),
        optional=True,
        when=_TIP,
    ),
    _q(
        "scoring.force",
        "scoring.force",
        "time",
        _N,
        "the force errors' window; start < end ≤ T_end. Default: [2 s, min(8 s, timing.duration)]",
        shape=(2,),
        elements=("start", "end"),
        optional=True,
        when=_TIP,
    ),
    _q(
        "scoring.after_motion",
        "scoring.after_motion",
        "time",
        _N,
        "the force errors' window after the motion; start < end ≤ T_end. Default: "
        "[path.end_time, timing.duration]",
        shape=(2,),
        elements=("start", "end"),
        optional=True,
        when=_TIP,
    ),
)
#: SCHEMA by dotted TOML key.
KEYS: Mapping[str, KeySpec] = MappingProxyType({spec.key: spec for spec in SCHEMA})


@functools.cache  # SCHEMA is fixed; every variant of a sweep asks again
def _children(table: str) -> tuple[str, ...]:
    """The keys and sub-tables of ``table`` ("" for the top level) that SCHEMA gives, in order."""
    prefix = f"{table}." if table else ""
    out: dict[str, None] = {}
    for spec in SCHEMA:
        if spec.key.startswith(prefix):
            rest = spec.key[len(prefix) :]
            if "." in rest:
                out[rest.split(".", 1)[0]] = None
            else:
                out.update(dict.fromkeys(spec.file_names))
    return tuple(out)


@functools.cache
def _allowed(table: str) -> frozenset[str]:
    """The keys ``table`` may hold: what :meth:`Reader.check_keys` checks."""
    return frozenset(_children(table))


def _names_when(table: str, when: str) -> tuple[str, ...]:
    """The file keys of ``table`` used only when ``when``."""
    return tuple(n for s in SCHEMA if s.table == table and s.when == when for n in s.file_names)


#: The windows a ``[scoring]`` section may give, each ``{ value = [start, end], unit = "s" }``.
SCORING_WINDOWS = _children("scoring")


@dataclass(frozen=True)
class _File:
    """The parsed file a scenario was read from, kept for :meth:`Scenario.with_value`."""

    data: Mapping[str, Any]
    origin: str  # the file (or from_dict origin) the scenario was first read from
    folder: Path | None
    changes: tuple[str, ...] = ()  # with_value / replace edits since, in order


@dataclass(frozen=True, eq=False)
class Scenario:
    """One closed-loop run, in SI; build it with :func:`load_scenario` or :meth:`from_dict`.

    ``desired_force`` (2,) F_d [N]: the force the tip should exert on the environment (x, y).
    ``scoring``: the windows a tip path's run is scored on (:class:`Windows`, [s]): the file's
    ``[scoring]`` windows, the default rule (:func:`default_windows`) for each one it leaves out;
    None for a stroke step, which is scored on no window.
    ``source`` is the TOML text that gives this scenario; ``sources`` maps dotted keys to the
    ``source`` texts of the file.
    """

    name: str
    description: str
    machine: Machine
    timing: Timing
    path: PathSpec
    stroke_step: StrokeStepSpec | None
    environment: EnvironmentSpec
    desired_force: np.ndarray
    controller: ControllerSpec
    scoring: Windows | None
    force_sensor: ForceSensorParams = field(default_factory=ForceSensorParams)
    sources: Mapping[str, str] = field(default_factory=dict, repr=False)
    _file: _File | None = field(default=None, repr=False)
    _source_text: str | None = field(default=None, repr=False)  # None: render on first use

    def __post_init__(self) -> None:
        _set_arrays(self, {"desired_force": (2,)})
        object.__setattr__(self, "sources", MappingProxyType(dict(self.sources)))

    @property
    def source(self) -> str:
        """The TOML text that gives this scenario (rendered from its parsed file on first use:
        a sweep builds thousands of variants and reads the text of none)."""
        if self._source_text is None:
            text = _render_toml(self._file.data) if self._file is not None else ""
            object.__setattr__(self, "_source_text", text)
            return text
        return self._source_text

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_dict(
        cls,
        data: Mapping[str, Any],
        origin: str = "<dict>",
        folder: str | Path | None = None,
        source: str | None = None,
    ) -> Scenario:
        """Build and validate a scenario from the parsed content of a scenario file.

        ``folder`` is where a relative machine path is looked up (the file's folder; the current
        directory when None); ``source`` the text it was parsed from (rendered from ``data`` when
        None). Raises :class:`ScenarioError`.
        """
        folder = Path(folder) if folder is not None else None
        problem = structure_problem(data)  # before the copy: a list 10,000 deep is refused
        if problem:
            raise ScenarioError(f"{origin}: {problem}")
        return cls._build(copy.deepcopy(dict(data)), origin, source, _File({}, origin, folder))

    @classmethod
    def _build(
        cls, data: dict[str, Any], origin: str, source: str | None, file: _File, checked=False
    ) -> Scenario:
        # ``data`` becomes the scenario's own (callers pass a copy nobody else holds)
        scenario = _read(data, origin, file.folder, checked)
        return dataclasses.replace(
            scenario, _source_text=source, _file=dataclasses.replace(file, data=data)
        )

    @classmethod
    def _from_owned_dict(
        cls, data: dict[str, Any], origin: str, folder: str | None, checked: bool = False
    ) -> Scenario:
        """:meth:`from_dict` without the defensive copy, for a ``data`` made for this call;
        ``checked``: ``data`` is known to keep the file limits (:func:`structure_problem`)."""
        folder_path = Path(folder) if folder is not None else None
        return cls._build(data, origin, None, _File({}, origin, folder_path), checked)

    def replace(self, **changes: Any) -> Scenario:
        """A copy with some fields changed, in SI, validated like a file.

        Top-level fields by name, nested fields joined by ``__``::

            scenario.replace(controller__contour__enabled=False)
            scenario.replace(controller__servo__kind=ServoKind.PI, timing__duration=5.0)

        The changed values are written into the parsed file (quantities in their SI unit) and the
        file is read again, so ``source`` stays the TOML text of the copy. The machine is changed
        by name or path (``machine="paper"``) or by :meth:`with_value` (``"machine.boom.mass"``).
        """
        where = f"scenario {self.name!r} (replace)"
        if sets_servo_values(".".join(k.split("__")) for k in changes):  # a gain set is run
            changes = {**changes, "controller__servo__design": ServoDesignMode.NONE}
        tree: dict[str, Any] = {}
        for key, value in changes.items():
            parts = key.split("__")
            node = tree
            for i, part in enumerate(parts):
                last = i == len(parts) - 1
                if (last and part in node) or (not last and isinstance(node.get(part), _Leaf)):
                    raise ScenarioError(f"{where}: {key}: given twice (also as a whole or a part)")
                if last:
                    node[part] = _Leaf(value)
                else:
                    node = node.setdefault(part, {})
        candidate = _replace_tree(self, tree, where, "")
        data = self._data(where)
        for path in _leaf_paths(tree):
            if path == ("machine",):
                data["machine"] = str(tree["machine"].value)
                continue
            for toml_path, toml_value in _fragments(path, _get_path(candidate, path), where):
                _set_toml(data, toml_path, toml_value, "Scenario.replace")
        label = ", ".join(f"{k}={_plain(v)!r}" for k, v in changes.items())
        return self._reread(data, f"replace {label}")

    def with_value(self, dotted_key: str, value: Any) -> Scenario:
        """A copy with one value of the file changed, given in the file's units.

        ``dotted_key`` is the TOML key: ``"controller.contour.weights"``, ``"timing.duration"``,
        ``"environment.stiffness_y.amplitude"``, ``"controller.servo.kind"``; a quantity takes
        its new ``value`` in the unit the file gives it (``"<key>.unit"`` changes the unit).
        ``"machine.<section>.<key>"`` (e.g. ``"machine.boom.mass"``, ``"machine.arm.linkage.pin_a"``)
        changes a value of the machine file, recorded in the scenario's ``[machine_overrides]``.
        ``"scoring.<window>"`` (``tracking``, ``force``, ``after_motion``) sets a scoring window
        ``[start, end]``, in s when the file does not give that window.
        Unknown keys and invalid values raise :class:`ScenarioError`.
        """
        where = f"scenario {self.name!r} (with_value)"
        if not isinstance(dotted_key, str) or not dotted_key:
            raise ScenarioError(f"{where}: the key must be a dotted text, got {dotted_key!r}")
        data = self._data(where)
        value = _plain(value)
        parts = dotted_key.split(".")
        if parts[0] == "machine" and len(parts) > 1:
            _override_machine(data, parts[1:], value, dotted_key, where, self._file)
        elif _absent_window(data, parts):
            _add_window(data, parts[1], value, self.scoring)
        else:
            _set_existing(data, parts, value, dotted_key, where)
        if (
            sets_servo_values([dotted_key])
            and self.controller.servo.design is not ServoDesignMode.NONE
        ):  # a gain you set is the gain you get
            data["controller"]["servo"]["design"] = ServoDesignMode.NONE.value
        return self._reread(data, f"with {dotted_key} = {value!r}")

    def with_source(self, dotted_key: str, text: str) -> Scenario:
        """A copy whose quantity ``dotted_key`` (e.g. ``"controller.servo.integral_gain"``) has
        the ``source`` text ``text``: where the value came from (``excavsim tune`` writes what it
        designed and the margins achieved). Unknown keys and keys that are not a quantity raise
        :class:`ScenarioError`."""
        where = f"scenario {self.name!r} (with_source)"
        if not isinstance(text, str):
            raise ScenarioError(f"{where}: {dotted_key}: the source must be a text, got {text!r}")
        data = self._data(where)
        node: Any = data
        parts = dotted_key.split(".")
        for i, part in enumerate(parts):
            if not isinstance(node, dict) or part not in node:
                parent = ".".join(parts[:i]) or "the file"
                raise ScenarioError(f"{where}: {dotted_key}: unknown key of {parent}")
            node = node[part]
        if not (isinstance(node, dict) and "value" in node):
            raise ScenarioError(
                f"{where}: {dotted_key}: not a quantity {{ value = ..., unit = ... }}"
            )
        node["source"] = text
        return self._reread(data, f"source of {dotted_key}")

    @property
    def folder(self) -> Path | None:
        """The folder of the file this scenario was read from (relative machine paths start here)."""
        return None if self._file is None else self._file.folder

    def machine_file_data(self) -> dict[str, Any]:
        """The machine file this scenario names, parsed, with its ``[machine_overrides]``
        applied: values in the file's units (what ``with_value("machine.<...>", v)`` edits)."""
        data = parse_toml(self.source)
        r = Reader(f"scenario {self.name!r}", ScenarioError, source_required=False)
        path = _machine_file(r, str(data.get("machine", "")), self.folder)
        _, machine = load_toml(path, ScenarioError, "machine")
        _apply_overrides(
            r, machine, data.get("machine_overrides", {}), "machine_overrides", str(path)
        )
        return machine

    def _data(self, where: str) -> dict[str, Any]:
        if self._file is None:
            raise ScenarioError(
                f"{where}: this scenario was not read from a file; use load_scenario or from_dict"
            )
        return copy.deepcopy(dict(self._file.data))

    def _reread(self, data: dict[str, Any], change: str) -> Scenario:
        """Read the edited file again; ``source`` is its text with the edits listed on top."""
        assert self._file is not None
        file = dataclasses.replace(self._file, changes=(*self._file.changes, change))
        header = [f"# Scenario read from {file.origin}, then changed in code:"]
        header += [f"#   {c}" for c in file.changes]
        text = "\n".join(header) + "\n\n" + _render_toml(data)
        return Scenario._build(data, f"scenario {self.name!r} ({change})", text, file)

    # ------------------------------------------------------------------ objects for a run
    def path_object(self) -> LinePath | PolylinePath | None:
        """The reference path with its time law (:mod:`excavsim.control.trajectory`); None for a stroke
        step, which has no tip path. Made once per path: a run's set-up, record and metrics
        each ask for it (the path objects are immutable)."""
        p = self.path
        made = self.__dict__.get("_path_object")  # not a field: a replaced path is made anew
        if made is not None and made[0] is p:
            return made[1]
        path: LinePath | PolylinePath | None = None
        if p.kind is PathKind.LINE:
            path = LinePath(p.points[0], p.points[1], p.start_time, p.end_time, p.orientation)
        elif p.kind is PathKind.POLYLINE:
            path = PolylinePath(p.points, p.start_time, p.end_time, p.orientation)
        object.__setattr__(self, "_path_object", (p, path))
        return path

    def contact(self) -> SpringDamper | FixedGround | None:
        """The environment's contact model, None in free space: the spring-damper of Eq. (24)
        (:class:`excavsim.model.environment.SpringDamper`, located at the reference path plus
        ``environment.offset``) or the fixed ground (:class:`excavsim.model.environment.FixedGround`,
        fixed in the world)."""
        env = self.environment
        if not env.enabled:
            return None
        if env.kind is ContactKind.FIXED_GROUND:
            return env.ground
        return SpringDamper(env.stiffness, env.damping, env.unilateral)


# ------------------------------------------------------------------------------------ loading
def builtin_scenarios() -> list[str]:
    """Names of the scenario files shipped with excavsim."""
    return sorted(
        p.name.removesuffix(".toml") for p in _folder().iterdir() if p.name.endswith(".toml")
    )


def builtin_source(name: str) -> str:
    """The TOML text of a built-in scenario (for ``excavsim show NAME``)."""
    return _builtin_path(name).read_text(encoding="utf-8")


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a built-in scenario by name (``"paper-levelling"``) or a scenario file by path.

    Raises :class:`ScenarioError` with one line naming the dotted key for any invalid content.
    """
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise ScenarioError(f"scenario file {path}: no such file (give a path to a .toml file)")
    else:
        path = _builtin_path(str(name_or_path))
    text, data = load_toml(path, ScenarioError, "scenario")
    return Scenario.from_dict(data, origin=str(path), folder=path.parent, source=text)


def _folder():
    return resources.files("excavsim") / "data" / "scenarios"


def _builtin_path(name: str) -> Path:
    candidate = _folder() / f"{name}.toml"
    if not candidate.is_file():
        raise ScenarioError(
            f"scenario {name!r}: not a file and not a built-in; built-ins: "
            f"{', '.join(builtin_scenarios())}"
        )
    return Path(str(candidate))


# ------------------------------------------------------------------------------------ reading
_TOP_KEYS = _allowed("")
_STEP_KIND = '"stroke-step"'


def _read(data: dict[str, Any], origin: str, folder: Path | None, checked=False) -> Scenario:
    r = Reader(origin, ScenarioError, source_required=False)
    problem = "" if checked else structure_problem(data)
    if problem:
        raise ScenarioError(f"{origin}: {problem}")
    r.check_keys(data, "", _TOP_KEYS)
    name = data.get("name")
    if not isinstance(name, str) or not name:
        raise r.fail("name", 'missing or empty; give a text, e.g. name = "paper-levelling"')
    if len(name) > MAX_NAME:
        raise r.fail("name", f"at most {MAX_NAME} characters, got {len(name)}")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise r.fail("description", f"must be a text, got {description!r}")
    machine = _read_machine(r, data, folder)
    timing = _read_timing(r, data)
    path, step = _read_task(r, data, machine, timing)
    environment = _read_environment(r, data, timing)
    if "force" in data or environment.enabled:
        force = r.section(data, "force")
        r.check_keys(force, "force", _allowed("force"))
        desired = _get(r, force, "force.desired")
    else:
        desired = np.zeros(2)
    controller = _read_controller(r, data)
    force_sensor = _read_force_sensor(r, data)
    scoring = _read_scoring(r, data, path, timing)
    if path.kind is not PathKind.STROKE_STEP:
        _check_reach(r, machine, path, environment, desired)
    return Scenario(
        name=name,
        description=description,
        machine=machine,
        timing=timing,
        path=path,
        stroke_step=step,
        environment=environment,
        desired_force=desired,
        controller=controller,
        scoring=scoring,
        force_sensor=force_sensor,
        sources=r.sources,
    )


def _text(r: Reader, table: Mapping, where: str, key: str, example: str) -> str:
    if key not in table:
        raise r.fail(where, f"missing; give a text, e.g. {key} = {example}")
    value = table[key]
    if not isinstance(value, str) or not value:
        raise r.fail(where, f"must be a non-empty text, e.g. {key} = {example}, got {value!r}")
    return value


def _flag(r: Reader, table: Mapping, where: str, key: str) -> bool:
    if key not in table:
        raise r.fail(where, "missing; give true or false")
    value = table[key]
    if not isinstance(value, bool):
        raise r.fail(where, f"must be true or false, got {value!r}")
    return value


def _choice(r: Reader, table: Mapping, where: str, key: str, allowed: tuple[str, ...]) -> str:
    names = ", ".join(allowed)
    if key not in table:
        raise r.fail(where, f"missing; give one of {names}")
    value = table[key]
    if value not in allowed:  # also rejects non-text values
        raise r.fail(where, f"unknown value {value!r}; allowed: {names}")
    return value


def _enum(r: Reader, table: Mapping, where: str, key: str, kind: type[enum.Enum]):
    return kind(_choice(r, table, where, key, tuple(m.value for m in kind)))


def _get(r: Reader, table: Mapping, key: str) -> Any:
    """The value of the SCHEMA key ``key`` (dotted) from its ``table``, read by its form, unit
    kind, shape and rule; an optional key with a default takes it when the table leaves it out."""
    spec = KEYS[key]
    if spec.optional and spec.default is not None and spec.name not in table:
        return spec.default
    if spec.form == "bool":
        return _flag(r, table, key, spec.name)
    if spec.form == "choice":
        if isinstance(spec.choices, type):
            return _enum(r, table, key, spec.name, spec.choices)
        assert spec.choices is not None
        return spec.choices.index(_choice(r, table, key, spec.name, spec.choices))
    if spec.form == "quantity" and not spec.shape:
        return r.quantity(table, key, spec.name, spec.kind, spec.rule, spec.bound)
    if spec.form == "quantity" and len(spec.shape) == 1:
        return r.vector(
            table, key, spec.name, spec.kind, spec.shape[0], spec.rule, spec.elements, spec.bound
        )
    raise TypeError(f"{key}: a {spec.form} key is read by hand, not by _get")


def _read_part(r: Reader, data: Mapping, where: str, cls: type) -> Any:
    """``cls`` built from the table ``where`` (dotted) of ``data``: its keys checked against
    SCHEMA, then every key read by :func:`_get` and every sub-table by this function (as the
    field of that name, of its annotated class), in SCHEMA order."""
    parent, _, name = where.rpartition(".")
    table = r.section(data, name, f"{parent}." if parent else "")
    r.check_keys(table, where, _allowed(where))
    values = {}
    for child in _children(where):
        key = f"{where}.{child}"
        if key in KEYS:
            spec = KEYS[key]
            if spec.optional and spec.default is None and child not in table:
                continue  # left out, no default: the class's own (e.g. None: derived later)
            field_path = spec.field
            assert field_path is not None
            values[field_path.rsplit(".", 1)[-1]] = _get(r, table, key)
        elif child not in table and _has_default(cls, child):
            continue  # an optional section the file leaves out: the class's default
        else:
            values[child] = _read_part(r, table, key, _field_types(cls)[child])
    return cls(**values)


def _has_default(cls: type, name: str) -> bool:
    """True when the dataclass ``cls`` gives its field ``name`` a default."""
    f = {f.name: f for f in dataclasses.fields(cls)}[name]
    return f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING


@functools.cache
def _field_types(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


# ----------------------------------------------------------------- machine
def _short(text: str) -> str:
    """A text cut to 80 characters for a message."""
    return text if len(text) <= 80 else text[:77] + "..."


def _machine_file(r: Reader, ref: str, folder: Path | None) -> Path:
    """The machine file a scenario names: a path (relative to the scenario's folder) or a
    built-in name."""
    path = Path(ref)
    if not path.is_absolute() and folder is not None:
        path = folder / path
    try:
        is_file = path.is_file()
    except (OSError, ValueError) as exc:  # a name too long, a NUL in it
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise r.fail(
            "machine", f"machine file {_short(str(path))}: cannot be read: {reason}"
        ) from None
    if ref.endswith(".toml") or "/" in ref or "\\" in ref:
        if not is_file:
            raise r.fail("machine", f"machine file {_short(str(path))}: no such file")
        return path
    if is_file:
        return path
    if ref not in builtin_machines():
        raise r.fail(
            "machine",
            f"{_short(ref)!r} is not a built-in machine ({', '.join(builtin_machines())}) nor a "
            f"file (looked for {_short(str(path))})",
        )
    return Path(str(resources.files("excavsim") / "data" / "machines" / f"{ref}.toml"))


def _read_machine(r: Reader, data: Mapping, folder: Path | None) -> Machine:
    ref = _text(r, data, "machine", "machine", '"paper" or a path to a machine .toml')
    path = _machine_file(r, ref, folder)
    try:
        _, machine_data = load_toml(path, MachineError, "machine")
    except MachineError as exc:
        raise r.fail("machine", str(exc)) from None
    if "machine_overrides" in data:
        overrides = r.section(data, "machine_overrides")
        _apply_overrides(r, machine_data, overrides, "machine_overrides", str(path))
    try:  # the file's content as load_toml checked it, the overrides as _read checked them
        return Machine.from_dict(machine_data, origin=str(path), checked=True)
    except MachineError as exc:
        raise r.fail("machine", str(exc)) from None


def _apply_overrides(r: Reader, target: dict, overrides: Mapping, where: str, mpath: str) -> None:
    """Merge ``[machine_overrides]`` (mirroring the machine file's tables) into the machine dict."""
    for key, value in overrides.items():
        here = f"{where}.{key}"
        if key not in target or not isinstance(target[key], Mapping):
            keys = ", ".join(k for k, v in target.items() if isinstance(v, Mapping))
            raise r.fail(here, f"not a table or value of machine file {mpath}; allowed: {keys}")
        if "value" in target[key]:  # a quantity: replace it
            if not isinstance(value, Mapping) or "value" not in value or "unit" not in value:
                raise r.fail(here, 'must be a table { value = ..., unit = "..." }')
            extra = set(value) - {"value", "unit", "source"}
            if extra:
                raise r.fail(
                    here, f"unknown entry {sorted(extra)[0]!r}; allowed: value, unit, source"
                )
            target[key] = {
                "value": value["value"],
                "unit": value["unit"],
                "source": value.get("source", f"set by the scenario's {here}"),
            }
        else:
            if not isinstance(value, Mapping):
                raise r.fail(here, f"must be a table [{here}] (as in the machine file)")
            _apply_overrides(r, target[key], value, here, mpath)


# ----------------------------------------------------------------- timing
def _read_timing(r: Reader, data: Mapping) -> Timing:
    timing: Timing = _read_part(r, data, "timing", Timing)
    duration, period, step = timing.duration, timing.control_period, timing.plant_step
    ratio = period / step
    n = round(ratio)
    if n < 1 or abs(ratio - n) > _MULTIPLE_TOLERANCE * ratio:
        raise r.fail(
            "timing.control_period",
            f"must be a whole multiple (1, 2, ...) of timing.plant_step ({step * 1e3:g} ms), got "
            f"{period * 1e3:g} ms = {ratio:.6g} plant steps",
        )
    if period > duration:
        raise r.fail(
            "timing.control_period",
            f"must not exceed timing.duration ({duration:g} s), got {period:g} s",
        )
    ticks = duration / period
    if ticks > MAX_TICKS:
        raise r.fail(
            "timing.duration",
            f"the run may have at most {MAX_TICKS} control ticks (the record of each is kept), got "
            f"{duration:g} s / {period * 1e3:g} ms = {ticks:.0f}; shorten it or lengthen "
            "timing.control_period",
        )
    steps = duration / step
    if steps > MAX_PLANT_STEPS:
        raise r.fail(
            "timing.plant_step",
            f"the run may take at most {MAX_PLANT_STEPS} plant steps, got {duration:g} s / "
            f"{step * 1e3:g} ms = {steps:.3g}; lengthen it or shorten timing.duration",
        )
    return timing


# ----------------------------------------------------------------- task
def _read_task(
    r: Reader, data: Mapping, machine: Machine, timing: Timing
) -> tuple[PathSpec, StrokeStepSpec | None]:
    p = r.section(data, "path")
    kind = _get(r, p, "path.kind")
    if kind is PathKind.STROKE_STEP:
        for key in p:
            if key != "kind":
                raise r.fail(
                    f"path.{key}",
                    f"not used with kind = {_STEP_KIND} (the step is given in [stroke_step]); "
                    "remove it",
                )
        step = _read_stroke_step(r, data, machine, timing)
        path = PathSpec(
            kind, np.zeros((0, 2)), step.time, timing.duration, float(np.sum(step.pose))
        )
        return path, step
    if "stroke_step" in data:
        raise r.fail(
            "stroke_step",
            f"only used with path.kind = {_STEP_KIND}; remove the [stroke_step] table",
        )
    r.check_keys(p, "path", _allowed("path"))
    points = _read_points(r, p, kind)
    start = _get(r, p, "path.start_time")
    end = _get(r, p, "path.end_time")
    if not end > start:
        raise r.fail("path.end_time", f"must be after path.start_time ({start:g} s), got {end:g} s")
    if end > timing.duration:
        raise r.fail(
            "path.end_time",
            f"must not be after the run's end, timing.duration ({timing.duration:g} s), got "
            f"{end:g} s",
        )
    orientation = _get(r, p, "path.orientation")
    return PathSpec(kind, points, start, end, orientation), None


def _read_points(r: Reader, p: Mapping, kind: PathKind) -> np.ndarray:
    where = "path.points"
    entry = r.entry(p, where, "points", KEYS[where].kind)
    values = entry["value"]
    if not isinstance(values, list):
        raise r.fail(where, f"value must be a list of [x, y] points, got {values!r}")
    if len(values) < 2:
        raise r.fail(where, f"a path needs at least 2 points, got {len(values)}")
    if len(values) > MAX_PATH_POINTS:
        raise r.fail(where, f"a path has at most {MAX_PATH_POINTS} points, got {len(values)}")
    if kind is PathKind.LINE and len(values) != 2:
        raise r.fail(
            where,
            f'a line has exactly 2 points (start, end), got {len(values)}; use kind = "polyline"',
        )
    points = _point_list(r, where, values, entry["unit"], "point")
    for i in range(len(points) - 1):
        if np.array_equal(points[i], points[i + 1]):
            raise r.fail(
                where,
                f"points {i + 1} and {i + 2} coincide at ({points[i, 0]:g}, {points[i, 1]:g}) m; "
                "a segment needs two different points",
            )
    return points


def _point_list(r: Reader, where: str, values: list, unit: Any, name: str) -> np.ndarray:
    """(N, 2) [m] from a list of [x, y] pairs in ``unit``; ``name`` words an element."""
    points = np.empty((len(values), 2))
    for i, point in enumerate(values):
        if not isinstance(point, list) or len(point) != 2:
            raise r.fail(where, f"{name} {i + 1} must be [x, y] (2 numbers), got {point!r}")
        for j, v in enumerate(point):
            number = r.number(where, v, what=f"{name} {i + 1} {'xy'[j]}")
            points[i, j] = r.convert(where, "length", number, unit)
            shown = functools.partial("{} {} {} {!r} {}".format, name, i + 1, "xy"[j], v, unit)
            r.check_bound(where, points[i, j], "length", ANY, shown)
    return points


def _read_stroke_step(r: Reader, data: Mapping, machine: Machine, timing: Timing) -> StrokeStepSpec:
    s = r.section(data, "stroke_step")
    r.check_keys(s, "stroke_step", _allowed("stroke_step"))
    joint = _get(r, s, "stroke_step.joint")
    size = _get(r, s, "stroke_step.size")
    if size == 0.0:
        raise r.fail("stroke_step.size", "must not be zero (a step of 0 mm tests nothing)")
    time = _get(r, s, "stroke_step.time")
    if not time < timing.duration:
        raise r.fail(
            "stroke_step.time",
            f"must be before the run's end, timing.duration ({timing.duration:g} s), got "
            f"{time:g} s",
        )
    pose = _get(r, s, "stroke_step.pose")
    for i, j in enumerate(JOINTS):
        lo, hi = machine.joint_min[i], machine.joint_max[i]
        if not lo <= pose[i] <= hi:
            raise r.fail(
                "stroke_step.pose",
                f"{j} angle {math.degrees(pose[i]):.2f} deg is outside the declared range "
                f"[{math.degrees(lo):g}, {math.degrees(hi):g}] deg of machine {machine.name!r}",
            )
    strokes = linkage.stroke(machine, pose)
    for i, j in enumerate(JOINTS):
        if not 0.0 <= strokes[i] <= machine.stroke_max[i]:
            raise r.fail(
                "stroke_step.pose",
                f"{j} stroke {strokes[i] * 1e3:.1f} mm at this pose is outside [0, "
                f"{machine.stroke_max[i] * 1e3:g}] mm",
            )
    target = strokes.copy()
    target[joint] += size
    s_max = machine.stroke_max[joint]
    what = (
        f"the {JOINTS[joint]} step {size * 1e3:g} mm from stroke {strokes[joint] * 1e3:.1f} mm "
        f"ends at {target[joint] * 1e3:.1f} mm"
    )
    if not 0.0 <= target[joint] <= s_max:
        raise r.fail("stroke_step.size", f"{what}, outside [0, {s_max * 1e3:g}] mm")
    try:
        linkage.joint_angle(machine, target)
    except ValueError as exc:
        raise r.fail("stroke_step.size", f"{what}: {exc}") from None
    return StrokeStepSpec(joint, size, time, pose)


# ----------------------------------------------------------------- environment
_SINUSOID_PARTS = {"offset", "amplitude", "angular_frequency", "unit", "frequency_unit", "source"}


def _read_sinusoid(r: Reader, env: Mapping, spec: KeySpec, axis: int) -> Sinusoid:
    """Element ``axis`` of the sinusoid key ``spec``: offset obeying ``spec.rule``, >= 0 for all t."""
    key, kind, name = spec.file_names[axis], spec.kind, spec.name
    where = f"{spec.table}.{key}"
    example = KINDS[kind].si
    form = f'{{ offset = ..., amplitude = ..., angular_frequency = ..., unit = "{example}" }}'
    if key not in env:
        raise r.fail(where, f"missing; give {form} with {KINDS[kind].hint}")
    entry = env[key]
    if not isinstance(entry, Mapping):
        raise r.fail(where, f"must be a table {form}")
    r.check_keys(entry, where, _SINUSOID_PARTS)
    for part in ("offset", "amplitude", "angular_frequency", "unit"):
        if part not in entry:
            raise r.fail(where, f"missing {part}; give {form}")
    if "source" in entry:
        if not isinstance(entry["source"], str):
            raise r.fail(where, f"source must be a text, got {entry['source']!r}")
        r.sources[where] = entry["source"]
    unit = entry["unit"]
    offset = r.convert(where, kind, r.number(where, entry["offset"], "offset"), unit)
    amplitude = r.convert(where, kind, r.number(where, entry["amplitude"], "amplitude"), unit)
    omega_unit = entry.get("frequency_unit", "rad/s")
    omega = r.number(where, entry["angular_frequency"], "angular_frequency")
    omega = r.convert(where, "angular_frequency", omega, omega_unit)
    if omega < 0.0:
        raise r.fail(where, f"angular_frequency must not be negative (>= 0), got {omega:g} rad/s")
    shown = f"offset {entry['offset']!r} {unit}"
    if spec.rule == POSITIVE and not offset > 0.0:
        raise r.fail(where, f"offset must be positive (> 0), got {shown}")
    if offset < 0.0:
        raise r.fail(where, f"offset must not be negative (>= 0), got {shown}")
    for part, value, part_kind, part_unit in (
        ("offset", offset, kind, unit),
        ("amplitude", amplitude, kind, unit),
        ("angular_frequency", omega, "angular_frequency", omega_unit),
    ):
        r.check_bound(
            where, value, part_kind, NON_NEGATIVE if part != "amplitude" else ANY,
            functools.partial("{} {!r} {}".format, part, entry[part], part_unit),
        )  # fmt: skip
    if abs(amplitude) > offset:
        raise r.fail(
            where,
            f"the {name} offset + amplitude sin(w t) must stay >= 0: need |amplitude| <= offset, "
            f"got amplitude {entry['amplitude']!r} {unit} with {shown}",
        )
    return Sinusoid(offset, amplitude, omega)


_SPRING_DAMPER_KEYS = _names_when("environment", _SPRING)
_GROUND_KEYS = _names_when("environment", _GROUND)
_GROUND_KIND = '"fixed-ground"'


def _read_environment(r: Reader, data: Mapping, timing: Timing) -> EnvironmentSpec:
    env = r.section(data, "environment")
    kind = ContactKind.SPRING_DAMPER
    if "kind" in env:
        kind = _get(r, env, "environment.kind")
    fixed = kind is ContactKind.FIXED_GROUND
    for key in env:
        if fixed and key in _SPRING_DAMPER_KEYS:
            raise r.fail(
                f"environment.{key}",
                f"not used with kind = {_GROUND_KIND} (the ground is fixed in the world, not on "
                "the path, and always unilateral); remove it",
            )
        if not fixed and key in _GROUND_KEYS:
            raise r.fail(f"environment.{key}", f"only used with kind = {_GROUND_KIND}")
    keys = _GROUND_KEYS if fixed else _SPRING_DAMPER_KEYS
    r.check_keys(env, "environment", {*_names_when("environment", ""), *keys})
    enabled = _get(r, env, "environment.enabled")
    zero = Sinusoid(0.0, 0.0, 0.0)
    if not enabled and set(env) - {"kind"} == {"enabled"}:
        return EnvironmentSpec(False, (zero, zero), (zero, zero), False, np.zeros(2))
    if fixed:
        ground = _read_ground(r, env)
        return EnvironmentSpec(
            enabled, (zero, zero), (zero, zero), False, np.zeros(2), kind, ground
        )
    unilateral = _get(r, env, "environment.unilateral")
    offset = _get(r, env, "environment.offset")
    k, b = KEYS["environment.stiffness"], KEYS["environment.damping"]
    stiffness = (_read_sinusoid(r, env, k, 0), _read_sinusoid(r, env, k, 1))
    damping = (_read_sinusoid(r, env, b, 0), _read_sinusoid(r, env, b, 1))
    return EnvironmentSpec(enabled, stiffness, damping, unilateral, offset)


def _read_ground(r: Reader, env: Mapping) -> FixedGround:
    """The fixed ground of ``[environment]`` (kind = "fixed-ground"): its profile and law."""
    where = "environment.profile"
    entry = r.entry(env, where, "profile", KEYS[where].kind)
    values = entry["value"]
    if not isinstance(values, list):
        raise r.fail(where, f"value must be a list of [x, y] vertices, got {values!r}")
    if not 2 <= len(values) <= MAX_GROUND_VERTICES:
        raise r.fail(
            where, f"a profile needs 2 to {MAX_GROUND_VERTICES} vertices, got {len(values)}"
        )
    profile = _point_list(r, where, values, entry["unit"], "vertex")
    for i in range(len(profile) - 1):
        if not profile[i + 1, 0] > profile[i, 0]:
            raise r.fail(
                where,
                f"the vertices' x must increase (the ground lies below the line): vertex {i + 2} "
                f"at x = {profile[i + 1, 0]:g} m follows vertex {i + 1} at x = {profile[i, 0]:g} m",
            )
    return FixedGround(
        profile,
        _get(r, env, "environment.normal_stiffness"),
        _get(r, env, "environment.normal_damping"),
        _get(r, env, "environment.friction_coefficient"),
        _get(r, env, "environment.slip_velocity"),
    )


# ----------------------------------------------------------------- controller
def _read_controller(r: Reader, data: Mapping) -> ControllerSpec:
    """``[controller]`` and its sections, every key read as SCHEMA gives it."""
    controller: ControllerSpec = _read_part(r, data, "controller", ControllerSpec)
    return controller


def _read_force_sensor(r: Reader, data: Mapping) -> ForceSensorParams:
    """``[force_sensor]``, or the ideal tip sensor when the file has none."""
    if "force_sensor" not in data:
        return ForceSensorParams()
    sensor: ForceSensorParams = _read_part(r, data, "force_sensor", ForceSensorParams)
    seed = sensor.seed
    if not (float(seed).is_integer() and 0 <= seed < 2**63):
        raise r.fail("force_sensor.seed", f"must be a whole number in [0, 2^63), got {seed!r}")
    nx, ny = (float(v) for v in np.asarray(sensor.noise, dtype=float))
    return dataclasses.replace(sensor, seed=int(seed), noise=(nx, ny))


# ----------------------------------------------------------------- scoring windows
def _read_scoring(r: Reader, data: Mapping, path: PathSpec, timing: Timing) -> Windows | None:
    """The ``[scoring]`` windows of a tip path, each one left out by the default rule; None for
    a stroke step, which takes no ``[scoring]``."""
    if path.kind is PathKind.STROKE_STEP:
        if "scoring" in data:
            raise r.fail(
                "scoring",
                f"not used with path.kind = {_STEP_KIND} (a step is scored by its settling times "
                "and overshoot, on no window); remove the [scoring] table",
            )
        return None
    rule = default_windows(path.start_time, path.end_time, timing.duration)
    if "scoring" not in data:
        return rule
    table = r.section(data, "scoring")
    r.check_keys(table, "scoring", _allowed("scoring"))
    windows = {}
    for key in SCORING_WINDOWS:
        if key not in table:
            windows[key] = getattr(rule, key)
            continue
        where = f"scoring.{key}"
        start, end = _get(r, table, where)
        shown = f"{table[key]['value']!r} {table[key]['unit']}"
        if not start < end:
            raise r.fail(where, f"start must be before end, got {shown}")
        if end > timing.duration:
            raise r.fail(
                where,
                f"must lie within the run, [0, timing.duration] = [0, {timing.duration:g}] s, got "
                f"{shown}",
            )
        windows[key] = (float(start), float(end))
    return Windows(**windows)


def _absent_window(data: Mapping, parts: list[str]) -> bool:
    """True for ``scoring.<window>`` when the file gives no such window (with_value adds it)."""
    if len(parts) != 2 or parts[0] != "scoring" or parts[1] not in SCORING_WINDOWS:
        return False
    table = data.get("scoring", {})
    return isinstance(table, Mapping) and parts[1] not in table


def _add_window(data: dict, name: str, value: Any, current: Windows | None) -> None:
    """Write the scoring window ``name`` = ``value`` [s] into ``[scoring]`` (made if missing)."""
    was = "no window"
    if current is not None:
        start, end = getattr(current, name)
        was = f"the default [{start:g}, {end:g}] s"
    data.setdefault("scoring", {})[name] = {
        "value": value,
        "unit": "s",
        "source": f"set by Scenario.with_value (was {was})",
    }


# ----------------------------------------------------------------- reach of the task
def _samples(points: np.ndarray) -> np.ndarray:
    """(N, 2): the vertices first, then points along each segment at _SAMPLE_SPACING or finer."""
    out = [np.asarray(points, dtype=float)]
    for i in range(len(points) - 1):
        a, b = points[i], points[i + 1]
        k = np.arange(1, _segment_divisions(a, b))
        out.append(a + (b - a) * k[:, None] / _segment_divisions(a, b))
    return np.concatenate(out)


def _segment_divisions(a: np.ndarray, b: np.ndarray) -> int:
    return max(2, math.ceil(float(np.hypot(*(b - a))) / _SAMPLE_SPACING))


def _sample_labels(points: np.ndarray) -> list[str]:
    """The label of each sample of :func:`_samples`, same order (only to word a failure)."""
    out = [f"vertex {i + 1}" for i in range(len(points))]
    for i in range(len(points) - 1):
        n = _segment_divisions(points[i], points[i + 1])
        out += [f"segment {i + 1}-{i + 2}, {100 * k / n:.0f} % along" for k in range(1, n)]
    return out


def _check_reach(
    r: Reader, machine: Machine, path: PathSpec, env: EnvironmentSpec, desired: np.ndarray
) -> None:
    """Every sample of the path (and of the path shifted as the run will shift it) must have an
    inverse kinematics solution within the declared joint ranges and strokes.

    A shift is (2,) for the whole path or (N, 2) per sample of :func:`_samples`. The spring-damper
    moves with the path: its surface (path + offset) and the force loop's rest position (+ F_d/K_e)
    are checked. A fixed ground does not: where the force loop presses (F_d != 0) or the path runs
    below the ground, the tip ends on the ground, so the profile's height under every sample plus
    the rest penetration F_d/k_n is checked instead.
    """
    reach = float(np.sum(machine.link_length))  # no tip gets farther from the boom foot
    for i, (x, y) in enumerate(path.points):
        if math.hypot(x, y) > 2.0 * reach:  # checked first: sampling it would take long
            raise r.fail(
                "path.points",
                f"point {i + 1} ({x:g}, {y:g}) m is {math.hypot(x, y):.4g} m from the boom foot, "
                f"beyond the machine's reach l1 + l2 + l3 = {reach:.3g} m",
            )
    shifts: list[tuple[np.ndarray, str]] = [(np.zeros(2), "reference path")]
    if env.enabled and env.ground is not None:
        samples = _samples(path.points)
        below = env.ground.height(samples[:, 0]) - samples[:, 1]
        if np.any(desired != 0.0) or np.any(below > 0.0):
            on_ground = np.column_stack([np.zeros(len(samples)), below])
            shifts.append(
                (
                    on_ground + desired / env.ground.normal_stiffness,
                    "force loop's rest position on the fixed ground (the profile under the path "
                    "+ F_d/k_n)",
                )
            )
    elif env.enabled and np.any(env.offset != 0.0):
        shifts.append((env.offset.copy(), "environment surface (path + environment.offset)"))
    if env.enabled and env.ground is None and np.any(desired != 0.0):
        k_mean = np.array([s.offset for s in env.stiffness])  # > 0, checked when read
        shifts.append(
            (
                env.offset + desired / k_mean,
                "force loop's rest position (path + environment.offset + F_d/K_e, K_e the "
                "stiffness offsets)",
            )
        )
    gamma = path.orientation
    key = (
        linkage.geometry_key(machine),
        machine.joint_min.tobytes(),
        machine.joint_max.tobytes(),
        np.asarray(path.points, dtype=float).tobytes(),
        float(gamma),
        tuple(np.asarray(shift, dtype=float).tobytes() for shift, _ in shifts),
    )
    if key in _REACHABLE:  # this geometry reached this path before (a sweep over masses, gains)
        return
    points = _samples(path.points)
    if all(_all_reachable(machine, points + shift, gamma) for shift, _ in shifts):
        if len(_REACHABLE) >= 1024:
            _REACHABLE.clear()
        _REACHABLE.add(key)
        return  # the vectorised check passed; the loop below only words the first failure
    for shift, what in shifts:
        for i, (point, label) in enumerate(zip(points, _sample_labels(path.points), strict=True)):
            x, y = point + (shift[i] if shift.ndim == 2 else shift)
            problem = _reach_problem(machine, float(x), float(y), gamma)
            if problem:
                raise r.fail(
                    "path.points",
                    f"the {what} at ({x:.3f}, {y:.3f}) m ({label}, bucket angle "
                    f"{math.degrees(gamma):g} deg) {problem}",
                )


#: (geometry, joint ranges, path, orientation, shifts) that passed _check_reach
_REACHABLE: set[tuple] = set()


def _all_reachable(machine: Machine, points: np.ndarray, gamma: float) -> bool:
    """True when every point (N, 2) has a solution within the joint ranges and strokes."""
    q = kinematics.inverse_batch(machine, points, gamma)
    if not np.all(np.isfinite(q)):
        return False
    if np.any(q < machine.joint_min) or np.any(q > machine.joint_max):
        return False
    strokes = linkage.cylinder_lengths(machine, q) - machine.cylinder_length_min
    return bool(np.all(strokes >= 0.0) and np.all(strokes <= machine.stroke_max))


def _reach_problem(machine: Machine, x: float, y: float, gamma: float) -> str:
    """What stops the machine from putting its tip at (x, y, gamma); '' when it can."""
    try:
        q = kinematics.inverse(machine, x, y, gamma)
    except kinematics.UnreachableError as exc:
        return f"cannot be reached: {exc}"
    for i, j in enumerate(JOINTS):
        lo, hi = machine.joint_min[i], machine.joint_max[i]
        if not lo <= q[i] <= hi:
            return (
                f"needs {j} angle {math.degrees(q[i]):.2f} deg, outside the declared range "
                f"[{math.degrees(lo):g}, {math.degrees(hi):g}] deg"
            )
    try:
        strokes = linkage.stroke(machine, q)
    except ValueError as exc:
        return f"cannot be reached: {exc}"
    for i, j in enumerate(JOINTS):
        if not 0.0 <= strokes[i] <= machine.stroke_max[i]:
            return (
                f"needs {j} stroke {strokes[i] * 1e3:.1f} mm, outside [0, "
                f"{machine.stroke_max[i] * 1e3:g}] mm"
            )
    return ""


# ------------------------------------------------------------------------------------ editing
@dataclass(frozen=True)
class _Leaf:
    value: Any


def _replace_tree(obj: Any, tree: Mapping[str, Any], where: str, prefix: str) -> Any:
    names = [f.name for f in dataclasses.fields(obj) if not f.name.startswith("_")]
    if isinstance(obj, Scenario):
        names = [n for n in names if n not in ("source", "sources")]
    updates = {}
    for name, sub in tree.items():
        key = f"{prefix}{name}"
        if name not in names:
            raise ScenarioError(f"{where}: {key}: unknown field; fields: {', '.join(names)}")
        if isinstance(sub, _Leaf):
            updates[name] = sub.value
        else:
            current = getattr(obj, name)
            if not dataclasses.is_dataclass(current):
                raise ScenarioError(f"{where}: {key}: has no fields to set (it is a value)")
            updates[name] = _replace_tree(current, sub, where, f"{key}__")
    if isinstance(obj, Scenario) and "machine" in updates:
        if not isinstance(updates["machine"], (str, Path)):
            raise ScenarioError(
                f"{where}: machine: give a machine name or file path; change machine values with "
                'with_value("machine.<section>.<key>", value)'
            )
        updates["machine"] = obj.machine  # the name is written into the file below
    try:
        return dataclasses.replace(obj, **updates)
    except ValueError as exc:  # ScenarioError, or a model class's own check (FixedGround)
        raise ScenarioError(f"{where}: {exc}") from None


def _leaf_paths(tree: Mapping[str, Any], prefix: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    out = []
    for name, sub in tree.items():
        if isinstance(sub, _Leaf):
            out.append((*prefix, name))
        else:
            out.extend(_leaf_paths(sub, (*prefix, name)))
    return out


def _get_path(obj: Any, path: tuple[str, ...]) -> Any:
    for name in path:
        obj = getattr(obj, name)
    return obj


# Dataclass field path -> (TOML key path, unit kind or value type) for the leaves, from SCHEMA
# (the machine is written by name in Scenario.replace; [machine_overrides] fills no field).
_FIELD_TOML: dict[tuple[str, ...], tuple[tuple[str, ...], str]] = {
    tuple(spec.field.split(".")): (tuple(spec.key.split(".")), spec.write_kind)
    for spec in SCHEMA
    if spec.field is not None and spec.form != "machine"
}
_DELETE = object()


def _fragments(path: tuple[str, ...], value: Any, where: str) -> list[tuple[tuple[str, ...], Any]]:
    """The TOML (key path, value) edits that write the field at ``path`` with ``value`` (SI)."""
    if path == ("stroke_step",) and value is None:
        return [(("stroke_step",), _DELETE)]
    if path == ("scoring",) and value is None:
        return [(("scoring",), _DELETE)]  # no [scoring]: the default windows (none for a step)
    free = (
        path == ("environment",)
        and value.kind is ContactKind.SPRING_DAMPER
        and not value.enabled
        and value.stiffness[0].offset == 0.0
    )
    if free:
        # free space as read from a file that gives only ``enabled = false``
        others = ("kind", *_SPRING_DAMPER_KEYS, *_GROUND_KEYS)
        return [(("environment", "enabled"), False)] + [
            (("environment", k), _DELETE) for k in others
        ]
    if path == ("environment",) and value.kind is ContactKind.FIXED_GROUND:
        # the spring-damper's fields are unused: only the ground is written
        return [
            (("environment", "enabled"), bool(value.enabled)),
            (("environment", "kind"), value.kind.value),
            *[(("environment", k), _DELETE) for k in _SPRING_DAMPER_KEYS],
            *_fragments(("environment", "ground"), value.ground, where),
        ]
    if path == ("environment", "ground") and value is None:
        return [(("environment", k), _DELETE) for k in _GROUND_KEYS]
    if dataclasses.is_dataclass(value) and not isinstance(value, Sinusoid | type):
        out: list[tuple[tuple[str, ...], Any]] = []
        for f in dataclasses.fields(value):
            if not f.init:
                continue  # derived (FixedGround's compiled block)
            sub = getattr(value, f.name)
            stroke_step = getattr(value, "kind", None) is PathKind.STROKE_STEP
            if path == ("path",) and stroke_step and f.name != "kind":
                out.append(((*path, f.name), _DELETE))  # a stroke step's [path] has only kind
                continue
            out.extend(_fragments((*path, f.name), sub, where))
        return out
    if path not in _FIELD_TOML:
        raise ScenarioError(f"{where}: {'__'.join(path)}: cannot be written to a scenario file")
    if value is None and ".".join(path) in _OPTIONAL_WITHOUT_DEFAULT:
        return [(_FIELD_TOML[path][0], _DELETE)]  # left out: derived (e.g. a designed gain)
    toml_path, kind = _FIELD_TOML[path]
    if kind.startswith("sinusoids:"):
        unit = si_unit(kind.split(":")[1])
        tables: list[tuple[tuple[str, ...], Any]] = []
        for axis, s in zip("xy", value, strict=True):
            key = (*toml_path[:-1], f"{toml_path[-1]}_{axis}")
            table = {
                "offset": float(s.offset),
                "amplitude": float(s.amplitude),
                "angular_frequency": float(s.angular_frequency),
                "unit": unit,
            }
            tables.append((key, table))
        return tables
    if kind == "text":
        return [(toml_path, value)]
    if kind == "bool":
        return [(toml_path, bool(value))]
    if kind == "enum":
        return [(toml_path, value.value if isinstance(value, enum.Enum) else value)]
    if kind == "joint":
        return [(toml_path, JOINTS[value] if isinstance(value, (int, np.integer)) else value)]
    number = np.asarray(value, dtype=float).tolist()
    return [(toml_path, {"value": number, "unit": si_unit(kind)})]


def _set_toml(data: dict, path: tuple[str, ...], value: Any, by: str) -> None:
    node = data
    for part in path[:-1]:
        node = node.setdefault(part, {})
    key = path[-1]
    if value is _DELETE:
        node.pop(key, None)
        return
    if isinstance(value, dict) and "value" in value:
        old = node.get(key)
        note = f"set by {by}"
        if isinstance(old, Mapping) and "value" in old:
            note += f" (was {old['value']!r} {old.get('unit', '')})"
        value = {**value, "source": note}
    node[key] = value


def _plain(value: Any) -> Any:
    """A TOML-ready value: enums to their text, arrays to lists, paths to text."""
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    if isinstance(value, list):
        return [_plain(v) for v in value]
    return value


#: The optional keys whose absence means "derive it" (their field is None when left out).
_OPTIONAL_WITHOUT_DEFAULT = {s.field for s in SCHEMA if s.optional and s.default is None}


#: The sections a file may leave out (their defaults are the dataclasses' own).
def _optional_tables() -> frozenset[str]:
    """The tables of SCHEMA whose Scenario field has a default (what _read_part does with a
    section the file leaves out)."""
    found = set()
    for table in {spec.table for spec in SCHEMA if spec.table}:
        cls: Any = Scenario
        *parents, name = table.split(".")
        for part in parents:
            cls = _field_types(cls).get(part)
        if not (isinstance(cls, type) and dataclasses.is_dataclass(cls)):
            continue
        if name in {f.name for f in dataclasses.fields(cls)} and _has_default(cls, name):
            found.add(table)
    return frozenset(found)


_OPTIONAL_TABLES = _optional_tables()
#: The keys with_value may add when the file leaves them out: the plain values (texts, choices,
#: switches; a quantity needs its unit, so it must be in the file) that are optional or belong to
#: a section that is (the section is made with them).
_ADDABLE = {
    s.key
    for s in SCHEMA
    if s.form in ("text", "choice", "bool") and (s.optional or s.table in _OPTIONAL_TABLES)
}
ADDABLE_KEYS = frozenset(_ADDABLE)  # for the sweep KEYs (study.variation)
#: Optional plain numbers (dimensionless quantities: the integrator's tolerances) with_value may
#: add, written with the unit "-".
_ADDABLE_NUMBERS = {
    s.key
    for s in SCHEMA
    if s.table == "timing" and s.form == "quantity" and s.optional and s.default is not None
}


def _set_existing(data: dict, parts: list[str], value: Any, key: str, where: str) -> None:
    """Set ``data[parts]`` in place: a quantity takes the value in its unit; the key must exist."""
    node: Any = data
    for i, part in enumerate(parts):
        parent = ".".join(parts[:i]) or "the file"
        if not isinstance(node, dict):  # parsed TOML: tables are dicts
            raise ScenarioError(f"{where}: {key}: unknown key; {parent} is a value, not a table")
        if part not in node:
            if ".".join(parts) in _ADDABLE:
                for missing in parts[i:-1]:  # an optional section the key belongs to
                    node = node.setdefault(missing, {})
                node[parts[-1]] = value
                return
            if ".".join(parts) in _ADDABLE_NUMBERS and i == len(parts) - 1:
                node[part] = {"value": value, "unit": "-", "source": "set by Scenario.with_value"}
                return
            keys = ", ".join(node) if node else "(none)"
            raise ScenarioError(f"{where}: {key}: unknown key; keys of {parent}: {keys}")
        if i == len(parts) - 1:
            target = node[part]
            entry: Any
            if isinstance(target, Mapping) and "value" in target:
                entry, leaf = target, "value"
            elif isinstance(target, Mapping):
                raise ScenarioError(
                    f"{where}: {key}: is a table; set one of its keys: {', '.join(target)}"
                )
            else:
                entry, leaf = node, part
            old = entry[leaf]
            entry[leaf] = value
            if "unit" in entry and leaf != "source":  # a quantity or sinusoid: its reason changes
                was = f"was {old!r} {entry['unit']}" if leaf == "value" else f"{leaf} was {old!r}"
                entry["source"] = f"set by Scenario.with_value ({was})"
            return
        node = node[part]


def _override_machine(
    data: dict, parts: list[str], value: Any, key: str, where: str, file: _File | None
) -> None:
    """Record ``machine.<section>.<key> = value`` (in the machine file's unit) in
    ``[machine_overrides]``."""
    assert file is not None
    r = Reader(where, ScenarioError, source_required=False)
    path = _machine_file(r, str(data.get("machine", "")), file.folder)
    _, machine_data = load_toml(path, ScenarioError, "machine")
    overrides = data.get("machine_overrides", {})
    _apply_overrides(r, machine_data, overrides, "machine_overrides", str(path))
    node: Any = machine_data
    for i, part in enumerate(parts):
        parent = "machine." + ".".join(parts[:i]) if i else "machine"
        if not isinstance(node, Mapping) or part not in node or "value" in node:
            keys = ", ".join(node) if isinstance(node, Mapping) else "(a value)"
            raise ScenarioError(f"{where}: {key}: unknown key; keys of {parent}: {keys}")
        node = node[part]
    if not isinstance(node, Mapping) or "value" not in node:
        keys = ", ".join(node) if isinstance(node, Mapping) else ""
        raise ScenarioError(
            f"{where}: {key}: not a value of machine file {path}; set one of its keys: {keys}"
        )
    table = data.setdefault("machine_overrides", {})
    for part in parts[:-1]:
        table = table.setdefault(part, {})
    table[parts[-1]] = {
        "value": value,
        "unit": node["unit"],
        "source": f"set by Scenario.with_value (was {node['value']!r} {node['unit']})",
    }


# ------------------------------------------------------------------------------------ TOML text
_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def _toml_string(text: str) -> str:
    # JSON escapes the control characters U+0000-U+001F; TOML also forbids a raw DEL.
    return json.dumps(text, ensure_ascii=False).replace("\x7f", "\\u007f")


def _toml_key(key: str) -> str:
    return key if _BARE_KEY.fullmatch(key) else _toml_string(key)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return _toml_string(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, Mapping):
        items = ", ".join(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in value.items())
        return "{ " + items + " }" if items else "{}"
    raise TypeError(f"cannot write {value!r} ({type(value).__name__}) to TOML")


def _render_toml(data: Mapping[str, Any]) -> str:
    """TOML text of a parsed scenario (tables as [sections], quantities inline)."""
    lines: list[str] = []

    def is_section(value: Any, top: bool) -> bool:
        return isinstance(value, Mapping) and (
            top or any(isinstance(v, Mapping) for v in value.values())
        )

    def emit(table: Mapping[str, Any], prefix: str) -> None:
        top = not prefix
        simple = [(k, v) for k, v in table.items() if not is_section(v, top)]
        sections = [(k, v) for k, v in table.items() if is_section(v, top)]
        if prefix:
            lines.append("")
            lines.append(f"[{prefix}]")
        for k, v in simple:
            lines.append(f"{_toml_key(k)} = {_toml_value(_plain(v))}")
        for k, v in sections:
            emit(v, f"{prefix}.{_toml_key(k)}" if prefix else _toml_key(k))

    emit(data, "")
    return "\n".join(lines).lstrip("\n") + "\n"
