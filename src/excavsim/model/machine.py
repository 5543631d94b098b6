"""The excavator's parameters: one frozen, SI-valued object loaded from a data file.

A machine file (TOML, see ``data/machines/paper.toml``) gives every value as
``{ value = ..., unit = "...", source = "..." }`` in the units a person reads (mm, bar, L/min, deg);
:meth:`Machine.load` converts them to SI once and validates them. Per-joint quantities are arrays of
shape (3,) ordered boom, arm, bucket. Derived quantities (piston areas, valve coefficient) are
computed when the object is built, never stored in the file.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from excavsim.files.toml_reader import ANY, NON_NEGATIVE, POSITIVE, Reader, load_toml
from excavsim.model.joints import JOINTS
from excavsim.model.linkage import cylinder_lengths, geometry_key


class MachineError(ValueError):
    """A machine file or value that cannot describe a machine; the message names the field."""


# File key -> (quantity kind, must be strictly positive)
_JOINT_KEYS: dict[str, tuple[str, bool]] = {
    "link_length": ("length", True),
    "mass": ("mass", True),
    "com_distance": ("length", True),
    "inertia": ("inertia", True),
    "joint_min": ("angle", False),
    "joint_max": ("angle", False),
    "cylinder_count": ("dimensionless", True),
    "head_diameter": ("length", True),
    "rod_diameter": ("length", True),
    "stroke": ("length", True),
    "rated_flow": ("flow", True),
    "dead_volume_head": ("volume", True),
    "dead_volume_rod": ("volume", True),
    "leakage": ("leakage", False),
    "viscous_friction": ("damping", False),
    "coulomb_friction": ("force", False),
    "friction_velocity": ("velocity", True),
    "spool_natural_frequency": ("angular_frequency", True),
    "spool_damping": ("dimensionless", True),
    "valve_gain": ("per_voltage", True),
}
# Keys a machine file may leave out: (kind, must be positive, default, the default's reason)
_OPTIONAL_JOINT_KEYS: dict[str, tuple[str, bool, float, str]] = {
    "meter_out_ratio": (
        "dimensionless",
        True,
        1.0,
        "[A] equal metering edges, the critical-centre valve of docs/basis.md §1.3; below 1 "
        "throttles the outflow",
    ),
}
_TRIANGLE_KEYS: dict[str, tuple[str, bool]] = {
    "pin_a": ("length", True),
    "pin_b": ("length", True),
    "pin_angle": ("angle", False),
    "direction": ("dimensionless", False),
    "length_min": ("length", True),
}
_FOURBAR_KEYS: dict[str, tuple[str, bool]] = {
    "base_u": ("length", False),
    "base_v": ("length", False),
    "rocker_u": ("length", False),
    "rocker_v": ("length", False),
    "crank_length": ("length", True),
    "crank_angle": ("angle", False),
    "link_length": ("length", True),
    "rocker_length": ("length", True),
    "length_min": ("length", True),
}
_GENERAL_KEYS: dict[str, tuple[str, bool]] = {"gravity": ("acceleration", True)}
_HYDRAULIC_KEYS: dict[str, tuple[str, bool]] = {
    "bulk_modulus": ("pressure", True),
    "supply_pressure": ("pressure", True),
    "tank_pressure": ("pressure", False),
    "relief_pressure": ("pressure", True),
    "rated_pressure_drop": ("pressure", True),
    "orifice_smoothing_pressure": ("pressure", True),
    "minimum_pressure": ("pressure", True),
    "max_command": ("voltage", True),
}


def _vec(values) -> np.ndarray:
    a = np.array(values, dtype=float)
    a.setflags(write=False)
    return a


# Machine field -> (shape, rule, file key used in messages); rule "+" strictly positive, "0+" not
# negative, "" any finite value. Applied to every Machine, so ``replace`` and direct construction
# are held to the same rules as a machine file (the reader checks them first, in the file's units).
_FIELD_RULES: dict[str, tuple[tuple[int, ...], str, str]] = {
    "gravity": ((), "+", "general.gravity"),
    "link_length": ((3,), "+", "link_length"),
    "link_mass": ((3,), "+", "mass"),
    "com_distance": ((3,), "+", "com_distance"),
    "link_inertia": ((3,), "+", "inertia"),
    "joint_min": ((3,), "", "joint_min"),
    "joint_max": ((3,), "", "joint_max"),
    "cylinder_count": ((3,), "+", "cylinder_count"),
    "head_diameter": ((3,), "+", "head_diameter"),
    "rod_diameter": ((3,), "+", "rod_diameter"),
    "stroke_max": ((3,), "+", "stroke"),
    "cylinder_length_min": ((3,), "+", "linkage.length_min"),
    "dead_volume_head": ((3,), "+", "dead_volume_head"),
    "dead_volume_rod": ((3,), "+", "dead_volume_rod"),
    "leakage": ((3,), "0+", "leakage"),
    "viscous_friction": ((3,), "0+", "viscous_friction"),
    "coulomb_friction": ((3,), "0+", "coulomb_friction"),
    "friction_velocity": ((3,), "+", "friction_velocity"),
    "rated_flow": ((3,), "+", "rated_flow"),
    "spool_natural_frequency": ((3,), "+", "spool_natural_frequency"),
    "spool_damping": ((3,), "+", "spool_damping"),
    "valve_gain": ((3,), "+", "valve_gain"),
    "meter_out_ratio": ((3,), "+", "meter_out_ratio"),
    "bulk_modulus": ((), "+", "hydraulics.bulk_modulus"),
    "supply_pressure": ((), "+", "hydraulics.supply_pressure"),
    "tank_pressure": ((), "", "hydraulics.tank_pressure"),
    "relief_pressure": ((), "+", "hydraulics.relief_pressure"),
    "rated_pressure_drop": ((), "+", "hydraulics.rated_pressure_drop"),
    "orifice_smoothing_pressure": ((), "+", "hydraulics.orifice_smoothing_pressure"),
    "minimum_pressure": ((), "+", "hydraulics.minimum_pressure"),
    "max_command": ((), "+", "hydraulics.max_command"),
    "triangle_pin_a": ((2,), "+", "linkage.pin_a"),
    "triangle_pin_b": ((2,), "+", "linkage.pin_b"),
    "triangle_pin_angle": ((2,), "", "linkage.pin_angle"),
    "triangle_direction": ((2,), "", "linkage.direction"),
    "fourbar_base": ((2,), "", "bucket.linkage.base_u/base_v"),
    "fourbar_rocker_pivot": ((2,), "", "bucket.linkage.rocker_u/rocker_v"),
    "fourbar_crank_length": ((), "+", "bucket.linkage.crank_length"),
    "fourbar_crank_angle": ((), "", "bucket.linkage.crank_angle"),
    "fourbar_link_length": ((), "+", "bucket.linkage.link_length"),
    "fourbar_rocker_length": ((), "+", "bucket.linkage.rocker_length"),
}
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
    sources: Mapping[str, str] = field(default_factory=dict, repr=False)
    # derived
    area_head: np.ndarray = field(init=False)  # (3,) A1 = n pi D_h^2 / 4 [m^2]
    area_rod: np.ndarray = field(init=False)  # (3,) A2 = n pi (D_h^2 - D_r^2) / 4 [m^2]
    # (3,) K_v = Q_N / sqrt(dp_N) [m^3/(s sqrt(Pa))]
    valve_coefficient: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        for name, (shape, _, _) in _FIELD_RULES.items():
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
        return cls.from_dict(data, origin=str(path))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], origin: str = "<dict>") -> Machine:
        """Build a machine from the parsed content of a machine file (see :meth:`load`)."""
        reader = _Reader(origin)
        reader.check_keys(data, "", {"name", "description", "general", "hydraulics", *JOINTS})
        name = data.get("name")
        if not isinstance(name, str) or not name:
            raise MachineError(
                f'{origin}: name: missing or empty; give a text, e.g. name = "paper"'
            )
        if not isinstance(data.get("description", ""), str):
            raise MachineError(f"{origin}: description: must be a text")
        general = reader.table(data, "general", _GENERAL_KEYS)
        hyd = reader.table(data, "hydraulics", _HYDRAULIC_KEYS)
        joints = {}
        for j in JOINTS:
            joints[j] = reader.table(
                data, j, _JOINT_KEYS, with_linkage=True, optional=_OPTIONAL_JOINT_KEYS
            )
        tri = {
            j: reader.table(data[j], "linkage", _TRIANGLE_KEYS, prefix=f"{j}.") for j in JOINTS[:2]
        }
        bar = reader.table(data["bucket"], "linkage", _FOURBAR_KEYS, prefix="bucket.")

        def per_joint(key: str) -> np.ndarray:
            return _vec([joints[j][key] for j in JOINTS])

        machine = cls(
            name=name,
            gravity=general["gravity"],
            link_length=per_joint("link_length"),
            link_mass=per_joint("mass"),
            com_distance=per_joint("com_distance"),
            link_inertia=per_joint("inertia"),
            joint_min=per_joint("joint_min"),
            joint_max=per_joint("joint_max"),
            cylinder_count=per_joint("cylinder_count"),
            head_diameter=per_joint("head_diameter"),
            rod_diameter=per_joint("rod_diameter"),
            stroke_max=per_joint("stroke"),
            cylinder_length_min=_vec(
                [tri["boom"]["length_min"], tri["arm"]["length_min"], bar["length_min"]]
            ),
            dead_volume_head=per_joint("dead_volume_head"),
            dead_volume_rod=per_joint("dead_volume_rod"),
            leakage=per_joint("leakage"),
            viscous_friction=per_joint("viscous_friction"),
            coulomb_friction=per_joint("coulomb_friction"),
            friction_velocity=per_joint("friction_velocity"),
            rated_flow=per_joint("rated_flow"),
            spool_natural_frequency=per_joint("spool_natural_frequency"),
            spool_damping=per_joint("spool_damping"),
            valve_gain=per_joint("valve_gain"),
            meter_out_ratio=per_joint("meter_out_ratio"),
            bulk_modulus=hyd["bulk_modulus"],
            supply_pressure=hyd["supply_pressure"],
            tank_pressure=hyd["tank_pressure"],
            relief_pressure=hyd["relief_pressure"],
            rated_pressure_drop=hyd["rated_pressure_drop"],
            orifice_smoothing_pressure=hyd["orifice_smoothing_pressure"],
            minimum_pressure=hyd["minimum_pressure"],
            max_command=hyd["max_command"],
            triangle_pin_a=_vec([tri[j]["pin_a"] for j in JOINTS[:2]]),
            triangle_pin_b=_vec([tri[j]["pin_b"] for j in JOINTS[:2]]),
            triangle_pin_angle=_vec([tri[j]["pin_angle"] for j in JOINTS[:2]]),
            triangle_direction=_vec([tri[j]["direction"] for j in JOINTS[:2]]),
            fourbar_base=_vec([bar["base_u"], bar["base_v"]]),
            fourbar_rocker_pivot=_vec([bar["rocker_u"], bar["rocker_v"]]),
            fourbar_crank_length=bar["crank_length"],
            fourbar_crank_angle=bar["crank_angle"],
            fourbar_link_length=bar["link_length"],
            fourbar_rocker_length=bar["rocker_length"],
            sources=reader.sources,
        )
        machine._check_consistency(origin)
        machine.check_strokes(origin)
        return machine

    def replace(self, **changes: Any) -> Machine:
        """A copy with some fields changed (derived quantities recomputed).

        The copy is validated like a loaded machine (shapes, signs, the cross-field rules and the
        stroke check); an invalid combination raises :class:`MachineError`.
        """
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
        for name, (_, rule, key) in _FIELD_RULES.items():
            values = np.atleast_1d(getattr(self, name))
            if np.all(np.isfinite(values)) and (
                rule not in ("+", "0+") or np.all(values > 0.0 if rule == "+" else values >= 0.0)
            ):
                continue  # the common case, vectorised; the loop below words a failure
            for i, v in enumerate(values):
                whole = key.startswith(("general.", "hydraulics.", "bucket."))
                label = key if whole else f"{JOINTS[i]}.{key}"  # per-joint: boom./arm./bucket.
                if not math.isfinite(v):
                    raise MachineError(f"{where}: {label}: must be finite, got {v!r}")
                if rule == "+" and not v > 0.0:
                    raise MachineError(f"{where}: {label}: must be positive (> 0), got {v:g} (SI)")
                if rule == "0+" and v < 0.0:
                    raise MachineError(
                        f"{where}: {label}: must not be negative (>= 0), got {v:g} (SI)"
                    )
        for i, j in enumerate(JOINTS):
            d_h, d_r = self.head_diameter[i], self.rod_diameter[i]
            if d_r >= d_h:
                raise MachineError(
                    f"{where}: {j}.rod_diameter: must be smaller than head_diameter "
                    f"({d_h * 1e3:g} mm), got {d_r * 1e3:g} mm"
                )
            lo, hi = math.degrees(self.joint_min[i]), math.degrees(self.joint_max[i])
            if lo >= hi:
                raise MachineError(
                    f"{where}: {j}.joint_min: must be below joint_max ({hi:g} deg), got {lo:g} deg"
                )
            n = self.cylinder_count[i]
            if n != round(n):
                raise MachineError(
                    f"{where}: {j}.cylinder_count: must be a whole number (1, 2, ...), got {n:g}"
                )
        for i, j in enumerate(JOINTS[:2]):
            sigma = self.triangle_direction[i]
            if sigma not in (1.0, -1.0):
                raise MachineError(
                    f"{where}: {j}.linkage.direction: must be +1 or -1, got {sigma:g}"
                )
        p_s, p_t, p_r = self.supply_pressure, self.tank_pressure, self.relief_pressure
        if p_t >= p_s:
            raise MachineError(
                f"{where}: hydraulics.tank_pressure: must be below supply_pressure "
                f"({p_s / 1e5:g} bar), got {p_t / 1e5:g} bar"
            )
        if p_r <= p_s:
            raise MachineError(
                f"{where}: hydraulics.relief_pressure: must be above supply_pressure "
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


#: Geometries (with their joint ranges) that passed Machine.check_strokes, so a sweep over masses
#: or hydraulics checks its geometry once.
_STROKES_CHECKED: set[tuple] = set()


def builtin_machines() -> list[str]:
    """Names of the machine files shipped with excavsim."""
    folder = resources.files("excavsim") / "data" / "machines"
    return sorted(
        p.name.removesuffix(".toml") for p in folder.iterdir() if p.name.endswith(".toml")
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
    """Machine-file reader: every value needs its source; (kind, positive) per key."""

    def __init__(self, origin: str):
        super().__init__(origin, MachineError, source_required=True)

    def table(
        self,
        data: Mapping[str, Any],
        name: str,
        keys: Mapping[str, tuple[str, bool]],
        prefix: str = "",
        with_linkage: bool = False,
        optional: Mapping[str, tuple[str, bool, float, str]] | None = None,
    ) -> dict[str, float]:
        section = self.section(data, name, prefix)
        where = prefix + name
        optional = optional or {}
        allowed = set(keys) | set(optional) | ({"linkage"} if with_linkage else set())
        self.check_keys(section, where, allowed)
        out = {}
        for key, (kind, positive, default, reason) in optional.items():
            if key in section:
                rule = POSITIVE if positive else ANY
                out[key] = self.quantity(section, f"{where}.{key}", key, kind, rule)
            else:
                out[key] = default
                self.sources[f"{where}.{key}"] = reason
        for key, (kind, positive) in keys.items():
            if positive:
                rule = POSITIVE
            elif kind in ("leakage", "damping", "force"):
                rule = NON_NEGATIVE
            else:
                rule = ANY
            out[key] = self.quantity(section, f"{where}.{key}", key, kind, rule)
        return out
