"""The excavator's parameters: one frozen, SI-valued object loaded from a data file.

A machine file (TOML, see ``data/machines/paper.toml``) gives every value as
``{ value = ..., unit = "...", source = "..." }`` in the units a person reads (mm, bar, L/min, deg);
:meth:`Machine.load` converts them to SI once and validates them. Per-joint quantities are arrays of
shape (3,) ordered boom, arm, bucket. Derived quantities (piston areas, valve coefficient) are
computed when the object is built, never stored in the file. :data:`FIELDS` is the one table
that says which file key gives which :class:`Machine` field (``mass`` -> ``link_mass``, ...).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from excavsim.files.bounds import BOUNDS, MAX_NAME, Bound
from excavsim.files.toml_reader import (
    ANY,
    NON_NEGATIVE,
    POSITIVE,
    Reader,
    load_toml,
    structure_problem,
)
from excavsim.model.joints import JOINTS
from excavsim.model.linkage import cylinder_lengths, geometry_key


class MachineError(ValueError):
    """A machine file or value that cannot describe a machine; the message names the field."""


#: The tables of a machine file each kind of field is read from, one per element of the field:
#: a per-joint field reads the same key in [boom], [arm] and [bucket], a triangle field in
#: [boom.linkage] and [arm.linkage].
_SECTION_TABLES: dict[str, tuple[str, ...]] = {
    "general": ("general",),
    "hydraulics": ("hydraulics",),
    "joint": JOINTS,
    "triangle": tuple(f"{j}.linkage" for j in JOINTS[:2]),
    "fourbar": ("bucket.linkage",),
    "linkage": tuple(f"{j}.linkage" for j in JOINTS),
}
#: The machine file's tables in the order they are read (joints before their linkages).
FILE_TABLES: tuple[str, ...] = ("general", "hydraulics", *JOINTS, *_SECTION_TABLES["linkage"])


@dataclass(frozen=True)
class FieldSpec:
    """Where one :class:`Machine` field comes from in a machine file, and what it must obey.

    ``keys`` are the field's key(s) inside its tables: one key read from each of the section's
    tables (a per-joint or per-linkage field, one element per table), or, in a single table, one
    key per element (``fourbar_base`` from ``base_u`` and ``base_v``) or one key (a scalar).
    """

    section: str  # a key of _SECTION_TABLES
    keys: tuple[str, ...]
    kind: str  # the quantity kind (units.KINDS): the dimension of its units and its SI unit
    rule: str  # POSITIVE "+" (> 0), NON_NEGATIVE "0+" (>= 0), ANY "" (any finite value)
    meaning: str  # what the value is, for the documentation
    #: an optional key: (its value in SI when the file leaves it out, the reason recorded as its
    #: source); None: the key is required
    default: tuple[float, str] | None = None
    #: the value's physical range in SI; None: its kind's (files.bounds.BOUNDS)
    bound: Bound | None = None

    @property
    def range(self) -> Bound:
        return self.bound if self.bound is not None else BOUNDS[self.kind]

    @functools.cached_property
    def tables(self) -> tuple[str, ...]:
        return _SECTION_TABLES[self.section]

    @functools.cached_property
    def file_keys(self) -> tuple[str, ...]:
        """The dotted file key of each element, in element order (e.g. ``boom.mass``, ...)."""
        return tuple(f"{table}.{key}" for table in self.tables for key in self.keys)

    @functools.cached_property
    def shape(self) -> tuple[int, ...]:
        n = len(self.file_keys)
        return (n,) if n > 1 else ()

    @property
    def elements(self) -> tuple[str, ...]:
        """What each element of an array field is (``boom``, ``arm``, ...; ``u``, ``v``)."""
        if len(self.tables) > 1:
            return tuple(t.split(".")[0] for t in self.tables)
        return tuple(k.rsplit("_", 1)[-1] for k in self.keys) if len(self.keys) > 1 else ()


def _spec(section: str, keys: str, kind: str, rule: str, meaning: str, **kw: Any) -> FieldSpec:
    return FieldSpec(section, tuple(keys.split()), kind, rule, meaning, **kw)


_P, _N, _A = POSITIVE, NON_NEGATIVE, ANY
#: THE mapping between the machine file and the Machine object: Machine field -> where it is in
#: the file (section and key(s)), its quantity kind, sign rule and meaning. Machine.from_dict reads
#: a file through it (in this order; in each table the optional keys first), every Machine (loaded,
#: built directly or made by Machine.replace) is checked against it, and the messages and the keys
#: of Machine.sources are its file keys, as are those of a scenario's [machine_overrides] and, with
#: "machine." in front, a sweep's KEYs. docs/parts/machine_linkage.md shows it as a table
#: (scripts/machine_fields.py --write; tests/test_docs.py keeps it current).
FIELDS: Mapping[str, FieldSpec] = MappingProxyType(
    {
        "gravity": _spec("general", "gravity", "acceleration", _P, "g, acting along −y"),
        "operating_mass": _spec(
            "general",
            "operating_mass",
            "mass",
            _N,
            "the whole machine's operating mass: its class (`excavsim machines`), not used by "
            "the model; 0 is not given; optional",
            default=(0.0, "[A] not given"),
        ),
        "bulk_modulus": _spec("hydraulics", "bulk_modulus", "pressure", _P, "β of the oil"),
        "supply_pressure": _spec("hydraulics", "supply_pressure", "pressure", _P, "p_s"),
        "tank_pressure": _spec(
            "hydraulics", "tank_pressure", "pressure", _A, "p_t; below `supply_pressure`"
        ),
        "relief_pressure": _spec(
            "hydraulics",
            "relief_pressure",
            "pressure",
            _P,
            "above `supply_pressure`; a chamber above it leaves the valid range",
        ),
        "rated_pressure_drop": _spec(
            "hydraulics", "rated_pressure_drop", "pressure", _P, "Δp_N of `rated_flow`"
        ),
        "orifice_smoothing_pressure": _spec(
            "hydraulics", "orifice_smoothing_pressure", "pressure", _P, "p_lin of the orifice law"
        ),
        "minimum_pressure": _spec(
            "hydraulics", "minimum_pressure", "pressure", _P, "p_min, the chamber-pressure floor"
        ),
        "max_command": _spec("hydraulics", "max_command", "voltage", _P, "u_max"),
        "pump_flow": _spec(
            "hydraulics",
            "pump_flow",
            "flow",
            _N,
            "Q_max, the pump's rated flow: above it the valves' meter-in flows are scaled down "
            "together (flow sharing); 0 is no limit; optional",
            default=(
                0.0,
                "[A] no flow limit: the ideal constant-pressure supply p_s of docs/basis.md §1",
            ),
        ),
        "link_length": _spec("joint", "link_length", "length", _P, "l_i (Eq. 2)"),
        "link_mass": _spec("joint", "mass", "mass", _P, "m_i"),
        "com_distance": _spec(
            "joint", "com_distance", "length", _P, "c_i, joint to centre of mass on the link axis"
        ),
        "link_inertia": _spec("joint", "inertia", "inertia", _P, "I_i about the centre of mass"),
        "joint_min": _spec("joint", "joint_min", "angle", _A, "declared joint range, low end"),
        "joint_max": _spec(
            "joint", "joint_max", "angle", _A, "declared joint range, high end; above `joint_min`"
        ),
        "cylinder_count": _spec(
            "joint",
            "cylinder_count",
            "dimensionless",
            _P,
            "n, cylinders in parallel; a whole number",
            bound=Bound(1.0, 16.0, "-"),
        ),
        "head_diameter": _spec("joint", "head_diameter", "length", _P, "D_h (Table 1)"),
        "rod_diameter": _spec(
            "joint", "rod_diameter", "length", _P, "D_r; smaller than `head_diameter`"
        ),
        "stroke_max": _spec("joint", "stroke", "length", _P, "S, the full stroke"),
        "rated_flow": _spec(
            "joint", "rated_flow", "flow", _P, "Q_N per metering edge at `rated_pressure_drop`"
        ),
        "dead_volume_head": _spec("joint", "dead_volume_head", "volume", _P, "V01"),
        "dead_volume_rod": _spec("joint", "dead_volume_rod", "volume", _P, "V02"),
        "leakage": _spec("joint", "leakage", "leakage", _N, "C_tp"),
        "viscous_friction": _spec("joint", "viscous_friction", "damping", _N, "B_p"),
        "coulomb_friction": _spec("joint", "coulomb_friction", "force", _N, "F_c"),
        "friction_velocity": _spec(
            "joint", "friction_velocity", "velocity", _P, "v_s of tanh(ẋ/v_s)"
        ),
        "spool_natural_frequency": _spec(
            "joint", "spool_natural_frequency", "angular_frequency", _P, "ω_v (Eq. 10)"
        ),
        "spool_damping": _spec("joint", "spool_damping", "dimensionless", _P, "ζ_v"),
        "valve_gain": _spec(
            "joint", "valve_gain", "per_voltage", _P, "K_u = K_a K_v, normalised spool per volt"
        ),
        "meter_out_ratio": _spec(
            "joint",
            "meter_out_ratio",
            "dimensionless",
            _P,
            "r, K_v of the meter-out edge over that of the meter-in edge; optional",
            default=(
                1.0,
                "[A] equal metering edges, the critical-centre valve of docs/basis.md §1.3; below 1 "
                "throttles the outflow",
            ),
        ),
        "triangle_pin_a": _spec("triangle", "pin_a", "length", _P, "a, joint to proximal pin"),
        "triangle_pin_b": _spec("triangle", "pin_b", "length", _P, "b, joint to distal pin"),
        "triangle_pin_angle": _spec("triangle", "pin_angle", "angle", _A, "φ of ψ = σθ + φ"),
        "triangle_direction": _spec(
            "triangle", "direction", "dimensionless", _A, "σ of ψ = σθ + φ; +1 or −1"
        ),
        "fourbar_base": _spec(
            "fourbar", "base_u base_v", "length", _A, "cylinder base C, arm frame"
        ),
        "fourbar_rocker_pivot": _spec(
            "fourbar", "rocker_u rocker_v", "length", _A, "rocker pivot M − J3, arm frame"
        ),
        "fourbar_crank_length": _spec("fourbar", "crank_length", "length", _P, "l_K, J3 to K"),
        "fourbar_crank_angle": _spec("fourbar", "crank_angle", "angle", _A, "φ_K"),
        "fourbar_link_length": _spec("fourbar", "link_length", "length", _P, "l_KN"),
        "fourbar_rocker_length": _spec("fourbar", "rocker_length", "length", _P, "l_MN"),
        "cylinder_length_min": _spec(
            "linkage", "length_min", "length", _P, "L_min, pin-to-pin length at zero stroke"
        ),
    }
)
#: Each file key -> (its Machine field, the element index; 0 for a scalar).
FIELD_OF_KEY: Mapping[str, tuple[str, int]] = MappingProxyType(
    {key: (name, i) for name, spec in FIELDS.items() for i, key in enumerate(spec.file_keys)}
)


#: Per table of the file: the keys it must (or may) hold, as (key, spec), optional keys first.
_TABLE_ENTRIES: dict[str, tuple[tuple[str, FieldSpec], ...]] = {
    table: tuple(
        sorted(
            ((key, spec) for spec in FIELDS.values() if table in spec.tables for key in spec.keys),
            key=lambda entry: entry[1].default is None,
        )
    )
    for table in FILE_TABLES
}


def file_key(field_name: str, index: int = 0) -> str:
    """The machine-file key of element ``index`` of a Machine field (``link_mass``, 1: ``arm.mass``)."""
    return FIELDS[field_name].file_keys[index]


def _vec(values) -> np.ndarray:
    a = np.array(values, dtype=float)
    a.setflags(write=False)
    return a


_SHAPE_NAMES = {(3,): " (boom, arm, bucket)", (2,): "", (): ""}


@dataclass(frozen=True, eq=False)
class Machine:
    """Parameters of a planar three-link excavator with its cylinders and valves, in SI.

    Per-joint arrays have shape (3,) ordered (boom, arm, bucket); triangle-linkage arrays have shape
    (2,) ordered (boom, arm). Areas are totals over the ``cylinder_count`` cylinders in parallel.
    """

    name: str
    gravity: float  # [m/s^2], along -y
    # links (Eq. 2, docs/basis.md §2)
    link_length: np.ndarray  # (3,) l_i [m]
    link_mass: np.ndarray  # (3,) m_i [kg]
    com_distance: np.ndarray  # (3,) c_i, joint i to centre of mass on the link axis [m]
    link_inertia: np.ndarray  # (3,) I_i about the centre of mass [kg m^2]
    joint_min: np.ndarray  # (3,) declared joint range [rad]
    joint_max: np.ndarray  # (3,) [rad]
    # cylinders (Table 1)
    cylinder_count: np.ndarray  # (3,) cylinders in parallel [-]
    head_diameter: np.ndarray  # (3,) [m]
    rod_diameter: np.ndarray  # (3,) [m]
    stroke_max: np.ndarray  # (3,) S [m]
    cylinder_length_min: np.ndarray  # (3,) pin-to-pin length at zero stroke L_min [m]
    dead_volume_head: np.ndarray  # (3,) V01 [m^3]
    dead_volume_rod: np.ndarray  # (3,) V02 [m^3]
    leakage: np.ndarray  # (3,) C_tp [m^3/(s Pa)]
    viscous_friction: np.ndarray  # (3,) B_p [N s/m]
    coulomb_friction: np.ndarray  # (3,) F_c [N]
    friction_velocity: np.ndarray  # (3,) v_s of tanh(xdot/v_s) [m/s]
    # valves (Eqs. 5, 10)
    rated_flow: np.ndarray  # (3,) Q_N per metering edge at rated_pressure_drop [m^3/s]
    spool_natural_frequency: np.ndarray  # (3,) omega_v [rad/s]
    spool_damping: np.ndarray  # (3,) zeta_v [-]
    valve_gain: np.ndarray  # (3,) K_u = K_a K_v, normalised spool per volt [1/V]
    meter_out_ratio: np.ndarray  # (3,) r = K_v of the meter-out edge / K_v of the meter-in edge [-]
    # shared hydraulics
    bulk_modulus: float  # beta [Pa]
    supply_pressure: float  # p_s [Pa]
    tank_pressure: float  # p_t [Pa]
    relief_pressure: float  # a chamber above it leaves the valid range [Pa]
    rated_pressure_drop: float  # dp_N [Pa]
    orifice_smoothing_pressure: float  # p_lin [Pa]
    minimum_pressure: float  # p_min floor [Pa]
    max_command: float  # u_max [V]
    # boom and arm triangles: L = sqrt(a^2 + b^2 - 2ab cos(sigma*theta + phi))
    triangle_pin_a: np.ndarray  # (2,) [m]
    triangle_pin_b: np.ndarray  # (2,) [m]
    triangle_pin_angle: np.ndarray  # (2,) phi [rad]
    triangle_direction: np.ndarray  # (2,) sigma, +1 or -1 [-]
    # bucket four-bar, arm frame (origin J2, u toward J3 = (l2, 0))
    fourbar_base: np.ndarray  # (2,) cylinder base C [m]
    fourbar_rocker_pivot: np.ndarray  # (2,) rocker pivot M relative to J3 [m]
    fourbar_crank_length: float  # l_K, J3 to K [m]
    fourbar_crank_angle: float  # phi_K [rad]
    fourbar_link_length: float  # l_KN [m]
    fourbar_rocker_length: float  # l_MN [m]
    # supply: the pump's rated flow Q_max [m^3/s]; 0 is no limit (the ideal pressure source)
    pump_flow: float = 0.0
    # the operating mass of the whole machine [kg]: its class, for the listing; 0: not given
    operating_mass: float = 0.0
    description: str = ""  # the file's one-line description, for listings
    sources: Mapping[str, str] = field(default_factory=dict, repr=False)
    # derived
    area_head: np.ndarray = field(init=False)  # (3,) A1 = n pi D_h^2 / 4 [m^2]
    area_rod: np.ndarray = field(init=False)  # (3,) A2 = n pi (D_h^2 - D_r^2) / 4 [m^2]
    # (3,) K_v = Q_N / sqrt(dp_N) [m^3/(s sqrt(Pa))]
    valve_coefficient: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        for name, spec in _CHECKED:
            shape = spec.shape
            value = getattr(self, name)
            if shape:
                value = _vec(value)
                set_(self, name, value)
            if np.shape(value) != shape:
                raise MachineError(
                    f"machine {self.name!r}: {name}: must have shape {shape}{_SHAPE_NAMES[shape]}, "
                    f"got shape {np.shape(value)}"
                )
        n = self.cylinder_count
        set_(self, "area_head", _vec(n * math.pi * self.head_diameter**2 / 4.0))
        set_(
            self,
            "area_rod",
            _vec(n * math.pi * (self.head_diameter**2 - self.rod_diameter**2) / 4.0),
        )
        set_(self, "valve_coefficient", _vec(self.rated_flow / math.sqrt(self.rated_pressure_drop)))
        set_(self, "sources", MappingProxyType(dict(self.sources)))

    # ------------------------------------------------------------------ construction
    @classmethod
    def load(cls, name_or_path: str | Path = "paper") -> Machine:
        """Load a built-in machine by name (``"paper"``) or a machine TOML file by path.

        Raises :class:`MachineError` with one line naming the field for any invalid content.
        """
        path = _resolve(name_or_path)
        _, data = load_toml(path, MachineError, "machine")
        return cls.from_dict(data, origin=str(path), checked=True)

    @classmethod
    def from_dict(
        cls, data: Mapping[str, Any], origin: str = "<dict>", *, checked: bool = False
    ) -> Machine:
        """Build a machine from the parsed content of a machine file (see :meth:`load`).
        ``checked``: ``data`` already keeps the file limits (:func:`structure_problem`), as what
        :func:`~excavsim.files.toml_reader.load_toml` returns does."""
        reader = _Reader(origin)
        problem = "" if checked else structure_problem(data)
        if problem:
            raise MachineError(f"{origin}: {problem}")
        reader.check_keys(data, "", {"name", "description", "general", "hydraulics", *JOINTS})
        name = data.get("name")
        if not isinstance(name, str) or not name or len(name) > MAX_NAME:
            raise MachineError(
                f"{origin}: name: missing, empty or longer than {MAX_NAME} characters; give a "
                'text, e.g. name = "paper"'
            )
        if not isinstance(data.get("description", ""), str):
            raise MachineError(f"{origin}: description: must be a text")
        read = {table: reader.table(data, table) for table in FILE_TABLES}
        values: dict[str, Any] = {}
        for field_name, spec in FIELDS.items():
            got = [read[table][key] for table in spec.tables for key in spec.keys]
            values[field_name] = _vec(got) if spec.shape else got[0]
        machine = cls(
            name=name, **values, description=data.get("description", ""), sources=reader.sources
        )
        machine._check_consistency(origin)
        machine.check_strokes(origin)
        return machine

    def replace(self, **changes: Any) -> Machine:
        """A copy with some fields changed (derived quantities recomputed).

        The copy is validated like a loaded machine (shapes, signs, the cross-field rules and the
        stroke check); an invalid combination raises :class:`MachineError`.
        """
        for k in changes:
            if k not in _FIELD_NAMES:
                raise TypeError(f"Machine.replace: {k!r} is not a Machine field{_field_hint(k)}")
        arrays: dict[str, Any] = {
            k: _vec(v) if isinstance(v, (list, tuple, np.ndarray)) else v
            for k, v in changes.items()
        }
        machine = dataclasses.replace(self, **arrays)
        where = f"machine {self.name!r} (replace)"
        machine._check_consistency(where)
        machine.check_strokes(where)
        return machine

    # ------------------------------------------------------------------ checks
    def _check_consistency(self, where: str) -> None:
        """Per-value signs and the rules that relate two values; messages use the file's keys."""
        for name, spec in () if _all_in_range(self) else _CHECKED:  # the loop words a failure
            rule = spec.rule
            values = np.atleast_1d(getattr(self, name))
            b = spec.range
            size = np.abs(values)
            if (
                np.all(np.isfinite(values))
                and (
                    rule not in ("+", "0+")
                    or np.all(values > 0.0 if rule == "+" else values >= 0.0)
                )
                and np.all(size <= b.high)
                and (rule == ANY or np.all((values == 0.0) | (size >= b.low)))
            ):
                continue  # the common case, vectorised; the loop below words a failure
            for i, v in enumerate(values):
                label = spec.file_keys[i]
                if not math.isfinite(v):
                    raise MachineError(f"{where}: {label}: must be finite, got {v!r}")
                if rule == "+" and not v > 0.0:
                    raise MachineError(f"{where}: {label}: must be positive (> 0), got {v:g} (SI)")
                if rule == "0+" and v < 0.0:
                    raise MachineError(
                        f"{where}: {label}: must not be negative (>= 0), got {v:g} (SI)"
                    )
                problem = b.problem(float(v), rule)
                if problem:
                    raise MachineError(f"{where}: {label}: {problem}, got {v:g} (SI)")
        rod, low, count = (
            FIELDS[f].file_keys for f in ("rod_diameter", "joint_min", "cylinder_count")
        )
        for i in range(len(JOINTS)):
            d_h, d_r = self.head_diameter[i], self.rod_diameter[i]
            if d_r >= d_h:
                raise MachineError(
                    f"{where}: {rod[i]}: must be smaller than head_diameter "
                    f"({d_h * 1e3:g} mm), got {d_r * 1e3:g} mm"
                )
            lo, hi = math.degrees(self.joint_min[i]), math.degrees(self.joint_max[i])
            if lo >= hi:
                raise MachineError(
                    f"{where}: {low[i]}: must be below joint_max ({hi:g} deg), got {lo:g} deg"
                )
            n = self.cylinder_count[i]
            if n != round(n):
                raise MachineError(
                    f"{where}: {count[i]}: must be a whole number (1, 2, ...), got {n:g}"
                )
        for i, key in enumerate(FIELDS["triangle_direction"].file_keys):
            sigma = self.triangle_direction[i]
            if sigma not in (1.0, -1.0):
                raise MachineError(f"{where}: {key}: must be +1 or -1, got {sigma:g}")
        p_s, p_t, p_r = self.supply_pressure, self.tank_pressure, self.relief_pressure
        if p_t >= p_s:
            raise MachineError(
                f"{where}: {file_key('tank_pressure')}: must be below supply_pressure "
                f"({p_s / 1e5:g} bar), got {p_t / 1e5:g} bar"
            )
        if p_r <= p_s:
            raise MachineError(
                f"{where}: {file_key('relief_pressure')}: must be above supply_pressure "
                f"({p_s / 1e5:g} bar), got {p_r / 1e5:g} bar"
            )

    def check_strokes(self, origin: str | None = None, samples: int = 401) -> None:
        """Check every cylinder over its declared joint range (``samples`` angles per joint).

        The linkage must close, the stroke must stay in [0, S] and be strictly monotonic (so a
        stroke gives one angle, which :func:`~excavsim.model.linkage.joint_angle` relies on). Raises
        :class:`MachineError` naming the joint, the angle and the stroke found there.
        """
        key = (geometry_key(self), self.joint_min.tobytes(), self.joint_max.tobytes(), samples)
        if key in _STROKES_CHECKED:  # a geometry passes or fails whatever the masses or hydraulics
            return
        where = origin or f"machine {self.name!r}"
        mid = 0.5 * (self.joint_min + self.joint_max)
        for i, joint in enumerate(JOINTS):
            declared = (
                f"[{math.degrees(self.joint_min[i]):g}, {math.degrees(self.joint_max[i]):g}] deg"
            )
            angles = np.linspace(self.joint_min[i], self.joint_max[i], samples)
            q = np.tile(mid, (samples, 1))
            q[:, i] = angles
            strokes = cylinder_lengths(self, q)[:, i] - self.cylinder_length_min[i]
            if not np.all(np.isfinite(strokes)):
                angle = angles[int(np.flatnonzero(~np.isfinite(strokes))[0])]
                raise MachineError(
                    f"{where}: {joint}.linkage: the linkage cannot close at "
                    f"{math.degrees(angle):.2f} deg; it must close over the whole declared "
                    f"joint range {declared}"
                )
            outside = (strokes < -1e-9) | (strokes > self.stroke_max[i] + 1e-9)
            if np.any(outside):
                k = int(np.flatnonzero(outside)[0])
                raise MachineError(
                    f"{where}: {joint}: the cylinder geometry gives stroke {strokes[k] * 1e3:.1f} mm "
                    f"at {math.degrees(angles[k]):.2f} deg, outside [0, "
                    f"{self.stroke_max[i] * 1e3:.0f}] mm within the declared joint range "
                    f"{declared}"
                )
            steps = np.diff(strokes)
            if not (np.all(steps > 0.0) or np.all(steps < 0.0)):
                turn = int(np.flatnonzero(np.sign(steps) != np.sign(steps[0]))[0])
                raise MachineError(
                    f"{where}: {joint}: the stroke is not monotonic in the declared joint range "
                    f"{declared}: it turns near {math.degrees(angles[turn]):.2f} deg (stroke "
                    f"{strokes[turn] * 1e3:.1f} mm), so a stroke would not give one angle"
                )
        if len(_STROKES_CHECKED) >= 1024:
            _STROKES_CHECKED.clear()
        _STROKES_CHECKED.add(key)


#: The fields FIELDS describes, in the order of the dataclass (the order they are checked in).
_CHECKED: tuple[tuple[str, FieldSpec], ...] = tuple(
    (f.name, FIELDS[f.name]) for f in dataclasses.fields(Machine) if f.name in FIELDS
)
_FIELD_NAMES = frozenset(f.name for f in dataclasses.fields(Machine))


@functools.cache
def _range_arrays() -> tuple[np.ndarray, ...]:
    """Per float of the _CHECKED fields, in order: low, high, and whether the value must be
    positive, must not be negative, or may have any sign (:func:`_all_in_range`)."""
    columns: list[tuple[float, float, bool, bool, bool]] = []
    for _, spec in _CHECKED:
        row = (spec.range.low, spec.range.high, spec.rule == POSITIVE, spec.rule == NON_NEGATIVE)
        columns += [(*row, spec.rule == ANY)] * (math.prod(spec.shape) if spec.shape else 1)
    return tuple(np.array(c) for c in zip(*columns, strict=True))


def _all_in_range(machine: Machine) -> bool:
    """True when every value of ``machine`` keeps its field's sign rule and range: the check of
    :meth:`Machine._check_consistency` over all fields at once (it words a failure field by
    field)."""
    low, high, positive, non_negative, any_sign = _range_arrays()
    values = np.concatenate([np.atleast_1d(getattr(machine, name)) for name, _ in _CHECKED])
    if values.shape != low.shape:
        return False  # the field-by-field check says which
    size = np.abs(values)
    return bool(
        np.all(np.isfinite(values))
        and np.all(~positive | (values > 0.0))
        and np.all(~non_negative | (values >= 0.0))
        and np.all(size <= high)
        and np.all(any_sign | (values == 0.0) | (size >= low))
    )


def _field_hint(name: str) -> str:
    """For a name that is not a Machine field: the field(s) a machine-file key of that name is."""
    fields = [f for f, spec in FIELDS.items() if name in spec.keys or name in spec.file_keys]
    return f"; the machine file's key {name!r} is {' or '.join(fields)}" if fields else ""


#: Geometries (with their joint ranges) that passed Machine.check_strokes, so a sweep over masses
#: or hydraulics checks its geometry once.
_STROKES_CHECKED: set[tuple] = set()


def builtin_machines() -> list[str]:
    """Names of the machine files shipped with excavsim."""
    folder = resources.files("excavsim") / "data" / "machines"
    return sorted(
        p.name.removesuffix(".toml") for p in folder.iterdir() if p.name.endswith(".toml")
    )


def builtin_machine_source(name: str) -> str:
    """The TOML text of a built-in machine (for ``excavsim show-machine NAME``).

    Raises :class:`MachineError` naming the built-ins for a name that is not one of them.
    """
    if name not in builtin_machines():
        raise MachineError(
            f"machine {name!r}: not a built-in machine; built-ins: {', '.join(builtin_machines())}"
        )
    return (resources.files("excavsim") / "data" / "machines" / f"{name}.toml").read_text(
        encoding="utf-8"
    )


def _resolve(name_or_path: str | Path) -> Path:
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise MachineError(f"machine file {path}: no such file (give a path to a .toml file)")
        return path
    folder = resources.files("excavsim") / "data" / "machines"
    candidate = folder / f"{name_or_path}.toml"
    if not candidate.is_file():
        builtins = ", ".join(builtin_machines())
        raise MachineError(
            f"machine {str(name_or_path)!r}: not a file and not a built-in; built-ins: {builtins}"
        )
    return Path(str(candidate))


class _Reader(Reader):
    """Machine-file reader: every value needs its source; the keys of a table come from FIELDS."""

    def __init__(self, origin: str):
        super().__init__(origin, MachineError, source_required=True)

    def table(self, data: Mapping[str, Any], table: str) -> dict[str, float]:
        """The SI values of one table of the file (``"boom"``, ``"bucket.linkage"``) by key."""
        parent, _, name = table.rpartition(".")
        section = self.section(
            data[parent] if parent else data, name, f"{parent}." if parent else ""
        )
        entries = _TABLE_ENTRIES[table]
        allowed = {key for key, _ in entries} | ({"linkage"} if table in JOINTS else set())
        self.check_keys(section, table, allowed)
        out = {}
        for key, spec in entries:
            where = f"{table}.{key}"
            if spec.default is not None and key not in section:
                out[key], self.sources[where] = spec.default
            else:
                out[key] = self.quantity(section, where, key, spec.kind, spec.rule, spec.bound)
        return out
