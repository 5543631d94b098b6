"""What a sweep varies: the KEY syntax, where each KEY points in the scenario file, and the runs.

A KEY is a dotted path into the scenario file, exactly as :meth:`Scenario.with_value` takes it
(``controller.servo.kind``, ``environment.stiffness_y.offset``, ``machine.boom.mass``), optionally
followed by element indices for vector values (``controller.servo.proportional_gain[1]``, 0-based;
``path.points[1][0]``). Values are in the file's units. A spec gives the values of one KEY:

======================================  ==========================================================
``KEY=LO:HI:N``                         grid: ``numpy.linspace(LO, HI, N)`` (to 12 digits), LO < HI
``KEY=V1,V2,...``                       grid: the listed values (numbers, ``true``/``false``, text)
``KEY=LO:HI`` or ``KEY=uniform:LO:HI``  random: uniform on [LO, HI), LO < HI
``KEY=normal:MEAN:SD``                  random: normal, SD > 0
======================================  ==========================================================

A number may carry its own unit, ``1.3t``, ``1300 kg``, ``200bar`` (any unit of the KEY's dimension
that :mod:`excavsim.files.units` reads): it is converted to the file's unit for the KEY, and the run
table records it so; every number of a spec in the same unit, or all without one (the file's).
A number with ``%`` is relative to the file's (nominal) value: ``machine.boom.mass=-20%:+20%`` samples
the mass in [0.8, 1.2] x nominal, ``normal:0%:10%`` has mean nominal and SD 10 % of it. Both ends
of a spec are relative or neither. A relative spec may address a whole vector (``proportional_gain``
without an index): every element is scaled by the same factor. An absolute value needs a scalar,
or one element ``KEY[i]``. The run table records the sampled number as written: the value in the
file's unit, or the relative change in % (its unit then says ``%``).

Grid axes combine as a Cartesian product (first KEY slowest). Random axes draw ``samples`` runs; each
KEY has its own stream seeded by ``(seed, crc32(KEY))``, so the samples of a KEY depend only on
the seed and the KEY, and the first n of N samples are the samples of a sweep of n. That is the
``random`` design, the default; a space-filling design (``lhs``, ``sobol``, ``halton``, or
``saltelli`` for Sobol' indices: :mod:`excavsim.study.designs`) instead draws the unit hypercube
jointly for all random KEYs and maps column j through KEY j's distribution
(:meth:`RandomAxis.from_unit`).

A variant is the scenario's parsed file with every change applied at once, read again by
:meth:`Scenario.from_dict`: validated exactly like a file, whatever the order of the KEYs
(``timing.duration`` and ``path.end_time`` may shorten together).

A scoring window (``scoring.tracking``, ``scoring.force``, ``scoring.after_motion``, [start, end]
in s) is a KEY even where the file leaves it to the default rule: its nominal value is then the
rule's window, written into the variants' ``[scoring]`` (the windows not varied keep the rule).
"""

from __future__ import annotations

import copy
import dataclasses
import enum
import itertools
import math
import re
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from excavsim.config.scenario import (
    KEYS,
    SCORING_WINDOWS,
    Scenario,
    ServoDesignMode,
    sets_servo_values,
)
from excavsim.files import units as file_units
from excavsim.files.toml_reader import copy_tree, parse_toml, structure_problem
from excavsim.files.units import UnitError, convert
from excavsim.model.machine import FIELD_OF_KEY, FIELDS
from excavsim.study.designs import NAMES as DESIGN_NAMES
from excavsim.study.designs import Design, is_power_of_two, unit_points

#: The largest seed: the table stores it as a signed 64-bit integer (2^63 - 1).
MAX_SEED = 2**63 - 1


class SweepError(ValueError):
    """A sweep that cannot run as asked: a malformed spec, an empty range, N <= 0; one line."""


class Distribution(enum.Enum):
    """How a random axis draws its values."""

    UNIFORM = "uniform"
    NORMAL = "normal"


@dataclass(frozen=True)
class GridAxis:
    """``values`` of one KEY, as written (numbers in the file's unit or in % when ``relative``;
    in ``unit`` when written with one, until :func:`make_plan` converts them to the
    file's)."""

    key: str
    values: tuple[Any, ...]
    relative: bool
    spec: str  # the text it was parsed from, "KEY=..."
    unit: str | None = None


@dataclass(frozen=True)
class RandomAxis:
    """One KEY drawn at random: uniform on [a, b) or normal with mean a and SD b."""

    key: str
    distribution: Distribution
    a: float
    b: float
    relative: bool
    spec: str
    unit: str | None = None  # the unit of a and b when written with one (see GridAxis)

    def draw(self, seed: int, n: int) -> np.ndarray:
        """The first ``n`` samples (n,) of this KEY's stream for ``seed``."""
        rng = np.random.default_rng([seed, zlib.crc32(self.key.encode("utf-8"))])
        if self.distribution is Distribution.UNIFORM:
            return rng.uniform(self.a, self.b, n)
        return rng.normal(self.a, self.b, n)

    def from_unit(self, u: np.ndarray) -> np.ndarray:
        """Points ``u`` in [0, 1) (a design's column) mapped through this KEY's distribution:
        uniform LO + u (HI - LO); normal the quantile of u, with u kept within 2^-53 of the ends
        (at most 8.2 SD from the mean) so no sample is infinite."""
        u = np.asarray(u, dtype=float)
        if self.distribution is Distribution.UNIFORM:
            return self.a + u * (self.b - self.a)
        from scipy.stats import norm

        return norm.ppf(np.clip(u, _U_END, 1.0 - _U_END), loc=self.a, scale=self.b)


_U_END = 2.0**-53  # the normal quantile's guard at u = 0 (a scrambled point can be exactly 0)


Axis = GridAxis | RandomAxis

_SPEC = re.compile(r"\s*(?P<key>[^=\s]+)\s*=(?P<body>.*)\Z", re.DOTALL)
_KEY = re.compile(r"(?P<base>[A-Za-z0-9_\-]+(?:\.[A-Za-z0-9_\-]+)*)(?P<index>(?:\[\d+\])*)\Z")
# a number, then % (relative) or a unit (a letter, ° or a bracket first: 1.3t, 200 bar, 90°)
_NUMBER = re.compile(
    r"\s*(?P<num>[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\s*"
    r"(?:(?P<pct>%)|(?P<unit>(?:[^\W\d]|[°(])[^%]*?))?\s*\Z"
)

_GRID_FORMS = "KEY=LO:HI:N or KEY=V1,V2,..."
_RANDOM_FORMS = "KEY=LO:HI, KEY=uniform:LO:HI or KEY=normal:MEAN:SD"


def _split(text: str, option: str, forms: str) -> tuple[str, str]:
    if not isinstance(text, str):
        raise SweepError(f"{option} {text!r}: must be a text {forms}")
    m = _SPEC.match(text)
    if m is None or not m.group("body").strip():
        raise SweepError(f"{option} {text!r}: malformed; expected {forms}")
    key = m.group("key")
    if _KEY.match(key) is None:
        raise SweepError(
            f"{option} {text!r}: malformed KEY {key!r}; give a dotted key of the scenario file, "
            "with [i] for an element of a vector (e.g. controller.servo.proportional_gain[1])"
        )
    return key, m.group("body").strip()


def _quantity(text: str, where: str) -> tuple[float, bool, str | None]:
    """(number, whether in %, its unit or None) of one value text."""
    m = _NUMBER.match(text)
    if m is None:
        raise SweepError(
            f"{where}: {text.strip()!r} is not a number (e.g. 1.5, -2e3, +20%, 1.3t, 200 bar)"
        )
    return float(m.group("num")), bool(m.group("pct")), m.group("unit")


def _number(text: str, where: str) -> tuple[float, bool]:
    """(number, whether in %) of a value text that takes no unit."""
    value, pct, unit = _quantity(text, where)
    if unit is not None:
        raise SweepError(f"{where}: {text.strip()!r}: give a plain number here, without a unit")
    return value, pct


def _numbers(parts: Sequence[str], where: str) -> tuple[list[float], bool]:
    """The numbers of ``parts`` (no units) and whether they are in %."""
    values, relative, unit = _quantities(parts, where)
    if unit is not None:
        raise SweepError(f"{where}: give plain numbers here, without a unit")
    return values, relative


def _quantities(parts: Sequence[str], where: str) -> tuple[list[float], bool, str | None]:
    """The numbers of ``parts``, whether they are in %, and the unit they are written in (None:
    the file's); all in % or none, all in one unit or none with a unit."""
    parsed = [_quantity(p, where) for p in parts]
    relative = {pct for _, pct, _ in parsed}
    if len(relative) > 1:
        raise SweepError(f"{where}: give every number in % or none of them")
    units = {unit for _, _, unit in parsed}
    if len(units) > 1:
        raise SweepError(
            f"{where}: give every number in the same unit, or all without one (the file's unit)"
        )
    return [v for v, _, _ in parsed], relative.pop(), units.pop()


def _scalar(text: str) -> Any:
    """A listed grid value: a number, true/false, or a text."""
    word = text.strip()
    if word in ("true", "false"):
        return word == "true"
    if _NUMBER.match(word):
        return word  # parsed with the others, so a list is all numbers or all texts
    return word


def parse_grid(text: str, option: str = "--vary") -> GridAxis:
    """One grid spec ``KEY=LO:HI:N`` or ``KEY=V1,V2,...`` (see the module docstring)."""
    key, body = _split(text, option, _GRID_FORMS)
    where = f"{option} {text.strip()}"
    if ":" in body:
        parts = body.split(":")
        if len(parts) != 3:
            raise SweepError(f"{where}: malformed; expected {_GRID_FORMS}")
        (lo, hi), relative, unit = _quantities(parts[:2], where)
        n_text = parts[2].strip()
        try:
            n = int(n_text)
        except ValueError:
            raise SweepError(f"{where}: N = {n_text!r} must be a whole number >= 1") from None
        if n <= 0:
            raise SweepError(f"{where}: N = {n} gives no runs; N must be >= 1")
        if not lo < hi:
            raise SweepError(f"{where}: empty range; LO ({lo:g}) must be below HI ({hi:g})")
        # 12 significant digits: 0.02, not linspace's 0.020000000000000004
        points = tuple(float(f"{v:.12g}") for v in np.linspace(lo, hi, n))
        return GridAxis(key, points, relative, f"{key}={body}", unit)
    items = [s for s in body.split(",")]
    if any(not s.strip() for s in items):
        raise SweepError(f"{where}: an empty value in the list; expected {_GRID_FORMS}")
    raw = [_scalar(s) for s in items]
    is_number = [isinstance(v, str) and _NUMBER.match(v) is not None for v in raw]
    if any(is_number) and not all(is_number):
        raise SweepError(f"{where}: the list mixes numbers and texts; give one kind")
    unit = None
    if all(is_number):
        numbers, relative, unit = _quantities(raw, where)
        values: tuple[Any, ...] = tuple(numbers)
    else:
        if any(isinstance(v, str) and v.endswith("%") for v in raw):
            raise SweepError(f"{where}: a list in % must hold numbers only")
        values, relative = tuple(raw), False
    if len(set(values)) != len(values):
        raise SweepError(f"{where}: a value is listed twice")
    return GridAxis(key, values, relative, f"{key}={body}", unit)


def parse_random(text: str, option: str = "--random") -> RandomAxis:
    """One random spec ``KEY=LO:HI``, ``KEY=uniform:LO:HI`` or ``KEY=normal:MEAN:SD``."""
    key, body = _split(text, option, _RANDOM_FORMS)
    where = f"{option} {text.strip()}"
    parts = body.split(":")
    kind = Distribution.UNIFORM
    if parts[0].strip() in {d.value for d in Distribution}:
        kind = Distribution(parts.pop(0).strip())
    if len(parts) != 2:
        raise SweepError(f"{where}: malformed; expected {_RANDOM_FORMS}")
    (a, b), relative, unit = _quantities(parts, where)
    if kind is Distribution.UNIFORM and not a < b:
        raise SweepError(f"{where}: empty range; LO ({a:g}) must be below HI ({b:g})")
    if kind is Distribution.NORMAL and not b > 0.0:
        raise SweepError(f"{where}: SD = {b:g} must be positive")
    return RandomAxis(key, kind, a, b, relative, f"{key}={body}", unit)


# ------------------------------------------------------------------------------------ targets
@dataclass(frozen=True)
class Target:
    """Where a KEY's value lives in the parsed scenario file, and its nominal value there.

    ``path`` leads from the top of the file to the entry holding the number(s) (``...["value"]``
    for a quantity; ``machine.*`` keys live in ``[machine_overrides]``); ``index`` selects an
    element; ``nominal`` is the value at the target in the file's ``unit`` (a number, a list for
    a whole vector, or a text/bool for a switch).
    """

    key: str
    base_key: str
    path: tuple[str, ...]
    index: tuple[int, ...]
    nominal: Any
    unit: str | None


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _walk(root: Mapping, parts: Sequence[str], key: str, top: str) -> tuple[tuple[str, ...], Any]:
    """(path to the leaf, unit) of ``parts`` in a parsed TOML file; one-line error if unknown."""
    node: Any = root
    path: list[str] = []
    unit = None
    for i, part in enumerate(parts):
        parent = ".".join([top, *parts[:i]]) if top else ".".join(parts[:i]) or "the file"
        if not isinstance(node, Mapping) or part not in node or (i and "value" in node):
            keys = ", ".join(node) if isinstance(node, Mapping) else "(a value)"
            raise SweepError(f"{key}: unknown key; keys of {parent}: {keys}")
        if isinstance(node, Mapping) and "unit" in node:
            unit = node["unit"]  # a sinusoid's offset / amplitude take the table's unit
            if part == "angular_frequency" and "offset" in node:  # ... its frequency its own
                unit = node.get("frequency_unit", "rad/s")
        node = node[part]
        path.append(part)
    if isinstance(node, Mapping):
        if "value" not in node:
            raise SweepError(f"{key}: is a table; vary one of its keys: {', '.join(node)}")
        unit = node.get("unit")
        path.append("value")
    return tuple(path), unit


def _get(root: Mapping, path: Sequence[str]) -> Any:
    node: Any = root
    for part in path:
        node = node[part]
    return node


def resolve(scenario: Scenario, key: str) -> Target:
    """The :class:`Target` of a KEY (``base.key[i]...``) in ``scenario``'s file."""
    m = _KEY.match(key)
    if m is None:
        raise SweepError(f"{key}: malformed KEY")
    base = m.group("base")
    index = tuple(int(i) for i in re.findall(r"\[(\d+)\]", m.group("index")))
    parts = base.split(".")
    if parts[0] == "machine" and len(parts) > 1:
        machine = scenario.machine_file_data()
        leaf, unit = _walk(machine, parts[1:], key, "machine")
        nominal = _get(machine, leaf)
        path = ("machine_overrides", *leaf)
    else:
        data = parse_toml(scenario.source)
        default = _default_window(scenario, data, parts, key)
        switch = _default_switch(scenario, data, parts)
        if default is not None:  # with_value writes it into [scoring] (make_plan)
            path, unit, nominal = ("scoring", parts[1], "value"), "s", default
        elif switch is not None:  # an optional switch the file leaves out (make_plan adds it)
            path, unit, nominal = tuple(parts), None, switch
        else:
            path, unit = _walk(data, parts, key, "")
            nominal = _get(data, path)
    value = nominal
    for depth, i in enumerate(index):
        shown = base + "".join(f"[{j}]" for j in index[:depth])
        if not isinstance(value, list):
            raise SweepError(f"{key}: {shown} is a single value, not a vector; drop the [{i}]")
        if i >= len(value):
            raise SweepError(f"{key}: index {i} out of range; {shown} has {len(value)} values")
        value = value[i]
    return Target(key, base, path, index, copy.deepcopy(value), unit)


def _default_switch(scenario: Scenario, data: Mapping, parts: Sequence[str]) -> Any:
    """The value of an optional switch (a choice, a bool, a text: ``Scenario.with_value`` may add
    it) that the file leaves out, as the file would write it; None otherwise."""
    from excavsim.config.scenario import ADDABLE_KEYS, KEYS

    key = ".".join(parts)
    if key not in ADDABLE_KEYS:
        return None
    node: Any = data
    for part in parts:
        if not isinstance(node, Mapping) or part not in node:
            break
        node = node[part]
    else:
        return None  # the file gives it: an ordinary key
    field = KEYS[key].field
    assert field is not None
    value: Any = scenario
    for name in field.split("."):
        value = getattr(value, name)
    return value.value if isinstance(value, enum.Enum) else value


def _default_window(
    scenario: Scenario, data: Mapping, parts: Sequence[str], key: str
) -> list[float] | None:
    """The value [s] of a scoring window the file leaves to the default rule; None otherwise."""
    if len(parts) != 2 or parts[0] != "scoring" or parts[1] not in SCORING_WINDOWS:
        return None
    if parts[1] in data.get("scoring", {}):
        return None  # the file gives it: an ordinary quantity
    if scenario.scoring is None:
        raise SweepError(f"{key}: a stroke-step scenario has no scoring windows")
    return list(getattr(scenario.scoring, parts[1]))


def _kind_of(target: Target) -> str | None:
    """The quantity kind (:data:`excavsim.files.units.KINDS`) of the value at ``target``; None
    for a value that is not a quantity (a switch, a text, a seed)."""
    path = target.path
    if path[0] == "machine_overrides":
        field = FIELD_OF_KEY.get(".".join(path[1:-1]))  # boom.mass of (..., boom, mass, value)
        return None if field is None else FIELDS[field[0]].kind
    if path[0] == "scoring":
        return "time"
    key = ".".join(path[:-1] if path[-1] == "value" else path)
    spec = KEYS.get(key)
    if spec is not None:
        return spec.kind if spec.form in ("quantity", "points") else None
    table, _, part = key.rpartition(".")  # a sinusoid's part: environment.stiffness_y.offset
    section, _, name = table.rpartition(".")
    for spec in KEYS.values():
        if spec.form == "sinusoid" and spec.table == section and name in spec.file_names:
            if part == "angular_frequency":
                return "angular_frequency"
            return spec.kind if part in ("offset", "amplitude") else None
    return None


def _in_file_unit(axis: Axis, target: Target) -> Axis:
    """``axis`` with the numbers it gave in a unit of their own (``1.3t``) converted to the file's
    unit for the KEY (1300 for a mass the file gives in kg): the values every run then writes.
    :class:`SweepError` (one line naming the KEY and the dimension expected) for a unit of
    another dimension, an unknown unit, or a unit on a value that takes none."""
    unit = axis.unit
    if unit is None:
        return axis
    kind = _kind_of(target)
    if kind is None or target.unit is None:
        raise SweepError(f"{axis.spec}: {target.key} takes no unit; give its value without one")
    to = str(target.unit)
    try:
        if isinstance(axis, RandomAxis):
            a, b = (convert(kind, v, unit, to) for v in (axis.a, axis.b))
            return dataclasses.replace(axis, a=a, b=b, unit=None)
        values = tuple(
            tuple(convert(kind, x, unit, to) for x in v)
            if isinstance(v, tuple)
            else convert(kind, v, unit, to)
            for v in axis.values
        )
    except UnitError as exc:
        raise SweepError(f"{axis.spec}: {exc}") from None
    return dataclasses.replace(axis, values=values, unit=None)


def _check_axis(axis: Axis, target: Target) -> None:
    spec = axis.spec
    nominal = target.nominal
    numeric = isinstance(axis, RandomAxis) or all(_is_number(v) for v in axis.values)
    if isinstance(nominal, list):
        whole = isinstance(axis, GridAxis) and all(
            isinstance(v, tuple) and len(v) == len(nominal) for v in axis.values
        )  # a whole vector per value (``with_settings``: KEY=V1,V2,...)
        if not axis.relative and not whole:
            raise SweepError(
                f"{spec}: {target.key} is a vector of {len(nominal)} values; vary one element "
                f"{target.key}[i] or scale all of them by a relative range, e.g. -20%:+20%"
            )
        if not all(_is_number(v) for v in nominal):
            raise SweepError(f"{spec}: {target.key} is not a vector of numbers; address an element")
    elif _is_number(nominal) and not numeric:
        raise SweepError(f"{spec}: {target.key} is a number ({nominal!r}); give numbers")
    elif numeric and not _is_number(nominal):
        raise SweepError(
            f"{spec}: {target.key} is {nominal!r}, not a number; list its values instead "
            "(KEY=V1,V2,...)"
        )
    if axis.relative and isinstance(nominal, int | float) and nominal == 0:
        raise SweepError(f"{spec}: {target.key} is 0 in the file; a % change of 0 stays 0")


def apply(data: dict, target: Target, value: Any, relative: bool) -> Any:
    """Write one sampled ``value`` at ``target`` into a parsed scenario file, in place; what was
    written (the value in the file's unit)."""
    if relative:
        factor = 1.0 + float(value) / 100.0
        nominal = target.nominal
        value = (
            [float(v) * factor for v in nominal] if isinstance(nominal, list) else nominal * factor
        )
    elif isinstance(value, np.generic):
        value = value.item()
    elif isinstance(value, tuple):  # a whole vector
        value = list(value)
    node: Any = data
    for part in target.path[:-1]:
        node = node[part]
    leaf = target.path[-1]
    if not target.index:
        node[leaf] = value
        return value
    node = node[leaf]
    for i in target.index[:-1]:
        node = node[i]
    node[target.index[-1]] = value
    return value


# ------------------------------------------------------------------------------------ the plan
@dataclass(frozen=True)
class Variants:
    """How to build the scenario of any run: plain data, picklable, sent to the workers.

    ``template`` is the scenario's parsed file with a slot for every target (``machine.*`` KEYs in
    ``[machine_overrides]``); ``folder`` is where its relative machine path is looked up;
    ``units`` are the units the plan's process parsed reading the files, handed to the process
    that builds a variant (:func:`excavsim.files.units.seed`: a worker then needs no pint).
    """

    name: str
    template: dict
    folder: str | None
    axes: tuple[Axis, ...]
    targets: tuple[Target, ...]
    units: Mapping[str, file_units.Parsed] = field(default_factory=dict)

    def __post_init__(self) -> None:
        problem = structure_problem(self.template)  # once: build() checks only what it writes
        if problem:
            raise SweepError(f"{self.name}: {problem}")

    def build(self, values: Sequence[Any], run_id: int, origin: str | None = None) -> Scenario:
        """The scenario of run ``run_id``: ``template`` with its ``values`` (one per axis, as
        written) applied, read like a file; raises :class:`ScenarioError`, whose message starts
        with ``origin`` (default: the scenario's name and the run id)."""
        file_units.seed(self.units)
        data = copy_tree(self.template)
        checked = True  # the template keeps the file limits: only what is written can break them
        for target, axis, value in zip(self.targets, self.axes, values, strict=True):
            written = apply(data, target, value, axis.relative)
            depth = len(target.path) + len(target.index)
            checked = checked and not structure_problem(written, depth)
        where = origin if origin is not None else f"{self.name} run {run_id}"
        # not checked: the whole file is, and the message names the key as for a file
        return Scenario._from_owned_dict(data, where, self.folder, checked)


@dataclass(frozen=True)
class Plan:
    """Every run of a sweep: ``values[i]`` is run ``i``'s tuple of values, one per axis, as
    written (see the module docstring); ``variants`` builds its scenario."""

    variants: Variants
    values: tuple[tuple[Any, ...], ...]
    samples: int | None
    seed: int | None
    design: Design | None = None  # how the random axes were drawn; None for a grid

    @property
    def name(self) -> str:
        return self.variants.name

    @property
    def axes(self) -> tuple[Axis, ...]:
        return self.variants.axes

    @property
    def targets(self) -> tuple[Target, ...]:
        return self.variants.targets

    @property
    def kind(self) -> str:
        """``"grid"`` or ``"random"``."""
        return "random" if isinstance(self.axes[0], RandomAxis) else "grid"

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(a.key for a in self.axes)

    def __len__(self) -> int:
        return len(self.values)

    def variant(self, run_id: int) -> Scenario:
        """Run ``run_id``'s scenario, validated like a file; raises :class:`ScenarioError`."""
        return self.variants.build(self.values[run_id], run_id)


def make_plan(
    scenario: Scenario,
    vary: Sequence[Axis] = (),
    random: Sequence[Axis] = (),
    samples: int | None = None,
    seed: int | None = None,
    design: str | Design | None = None,
    servo_design: bool = False,
) -> Plan:
    """Resolve the axes against ``scenario`` and list every run; :class:`SweepError` if unusable.

    ``design`` (random axes only): ``"random"`` (the default), ``"lhs"``, ``"sobol"``,
    ``"halton"`` or ``"saltelli"`` (:mod:`excavsim.study.designs`).

    ``servo_design``: keep the scenario's ``[controller.servo] design`` for the variants (one
    run's ``--set`` does: it is designed for). False (a study): the variants run the file's servo
    gains, ``design = "none"``, unless an axis is ``controller.servo.design`` itself: a study
    measures the scenario's controller as given, and a design per variant would cost seconds
    each. Either way an axis on a servo value the design writes turns it off (the value varied
    is the value run).
    """
    vary, random = tuple(vary), tuple(random)
    chosen = parse_design(design)
    if vary and chosen is not Design.RANDOM:
        raise SweepError(
            f"--design {chosen.value} is for random axes (--random); a grid (--vary) runs every "
            "point"
        )
    if vary and random:
        raise SweepError("give grid axes (--vary) or random axes (--random), not both")
    if not vary and not random:
        raise SweepError("nothing to vary; give --vary KEY=LO:HI:N or --random KEY=LO:HI")
    if not all(isinstance(a, GridAxis) for a in vary) or not all(
        isinstance(a, RandomAxis) for a in random
    ):
        raise SweepError("grid axes come from parse_grid (--vary), random ones from parse_random")
    axes = vary or random
    keys = [a.key for a in axes]
    if len(set(keys)) != len(keys):
        twice = next(k for k in keys if keys.count(k) > 1)
        raise SweepError(f"{twice}: varied twice; give each KEY once")
    if random:
        if samples is None:
            raise SweepError("--random needs --samples N (the number of runs)")
        if isinstance(samples, bool) or not isinstance(samples, int | np.integer) or samples <= 0:
            raise SweepError(f"--samples {samples}: must be a whole number >= 1")
        if seed is None:
            seed = 0
        if (
            isinstance(seed, bool)
            or not isinstance(seed, int | np.integer)
            or not 0 <= seed <= MAX_SEED
        ):  # the table's seed column is a 64-bit integer
            raise SweepError(f"--seed {seed}: must be a whole number from 0 to 2^63 - 1")
        samples, seed = int(samples), int(seed)
        if chosen.needs_power_of_two and not is_power_of_two(samples):
            low = 1 << (samples.bit_length() - 1)
            raise SweepError(
                f"--samples {samples}: the {chosen.value} design needs a power of 2 (a Sobol' "
                f"sequence is balanced only then); give {low} or {2 * low}"
            )
    elif samples is not None:
        raise SweepError("--samples is only for --random sweeps; a grid has one run per point")
    targets = []
    probe = scenario
    converted = []
    for axis in axes:
        target = resolve(scenario, axis.key)
        axis = _in_file_unit(axis, target)
        _check_axis(axis, target)
        targets.append(target)
        converted.append(axis)
        if target.path[0] == "machine_overrides":
            # with_value writes the override slot (and its unit) the variants then fill in.
            whole = _get(scenario.machine_file_data(), target.path[1:])
            probe = probe.with_value(target.base_key, whole)
        elif _default_switch(probe, parse_toml(probe.source), target.path) is not None:
            # an optional switch the file leaves out: with_value adds it for the variants
            probe = probe.with_value(target.base_key, target.nominal)
        elif target.path[0] == "scoring" and probe.scoring is not None:
            # a window left to the default rule: with_value writes it (in s) for the variants
            if target.path[1] not in parse_toml(probe.source).get("scoring", {}):
                probe = probe.with_value(target.base_key, getattr(probe.scoring, target.path[1]))
    varied = {t.base_key for t in targets}
    if probe.controller.servo.design is not ServoDesignMode.NONE and (
        sets_servo_values(varied) or (not servo_design and "controller.servo.design" not in varied)
    ):  # the file's gains, or the servo value varied, are the ones run: no design over them
        probe = probe.with_value("controller.servo.design", ServoDesignMode.NONE.value)
    template = parse_toml(probe.source)
    axes = tuple(converted)  # numbers with a unit now in the file's
    values: tuple[tuple[Any, ...], ...]
    if random:
        assert seed is not None and samples is not None  # set above for random axes
        columns = draw_columns(
            [a for a in axes if isinstance(a, RandomAxis)], samples, seed, chosen
        )
        values = tuple(zip(*(c.tolist() for c in columns), strict=True))
    else:
        values = tuple(itertools.product(*(a.values for a in axes if isinstance(a, GridAxis))))
    folder = scenario.folder
    variants = Variants(
        name=scenario.name,
        template=template,
        folder=None if folder is None else str(folder),
        axes=axes,
        targets=tuple(targets),
        units=file_units.parsed_units(),  # the files' units: the scenario and probe are read
    )
    if random:
        return Plan(variants, values, samples, seed, chosen)
    return Plan(variants, values, samples, None)


def parse_design(design: str | Design | None) -> Design:
    """The :class:`Design` of a name (``None``: the default, ``random``); one-line error."""
    if design is None or isinstance(design, Design):
        return design or Design.RANDOM
    name = design.strip() if isinstance(design, str) else design
    if name not in DESIGN_NAMES:
        raise SweepError(
            f"--design {design}: unknown design; give one of {', '.join(DESIGN_NAMES)}"
        )
    return Design(name)


def draw_columns(
    axes: Sequence[RandomAxis], samples: int, seed: int, design: Design = Design.RANDOM
) -> list[np.ndarray]:
    """The sampled values of each random axis (one array per axis, the runs in order): each KEY
    its own stream for ``random``, one joint unit-hypercube design mapped per axis otherwise."""
    if design is Design.RANDOM:
        return [a.draw(seed, samples) for a in axes]
    try:
        u = unit_points(design, samples, len(axes), seed)
    except ImportError as exc:  # SALib, for the saltelli design
        raise SweepError(str(exc)) from None
    return [a.from_unit(u[:, j]) for j, a in enumerate(axes)]


def with_settings(scenario: Scenario, settings: Sequence[str], option: str = "--set") -> Scenario:
    """``scenario`` with each ``KEY=VALUE`` of ``settings`` applied, validated like a file.

    KEY is a sweep KEY (dotted, ``[i]`` for an element, ``machine.*`` for the machine file) and
    VALUE one value as a grid lists it: a number in the file's unit, a number with its own unit
    (``1.3t``, ``200bar``: converted to the file's unit for the KEY), ``+10%`` relative to the
    file's value, ``true``/``false`` or a text; for a vector KEY also all its numbers,
    ``V1,V2,...`` in the file's unit or one unit of their own (``scoring.force=3,7``,
    ``scoring.force=3s,7s``). It is a one-run grid, so the rules
    and the one-line errors (:class:`SweepError`, :class:`ScenarioError`) are the sweep's.
    """
    axes = []
    for text in settings:
        key, body = _split(text, option, "KEY=VALUE")
        if "," in body and ":" not in body:
            axes.append(_vector_setting(scenario, key, body, text, option))
            continue
        axis = parse_grid(text, option)
        if ":" in axis.spec.split("=", 1)[1] or len(axis.values) != 1:
            raise SweepError(f"{option} {text}: give one value, KEY=VALUE (a range is for sweeps)")
        axes.append(axis)
    if not axes:
        return scenario
    plan = make_plan(scenario, vary=axes, servo_design=True)
    origin = f"{scenario.name} with {option} {' '.join(a.spec for a in axes)}"
    return plan.variants.build(plan.values[0], 0, origin)


def _vector_setting(scenario: Scenario, key: str, body: str, text: str, option: str) -> GridAxis:
    """``KEY=V1,V2,...`` of ``with_settings``: every number of a vector KEY, in the file's unit."""
    where = f"{option} {text.strip()}"
    nominal = resolve(scenario, key).nominal
    if not isinstance(nominal, list):
        raise SweepError(
            f"{where}: give one value, KEY=VALUE (a list V1,V2,... is for a vector KEY; a range "
            "is for sweeps)"
        )
    items = body.split(",")
    if len(items) != len(nominal):
        raise SweepError(
            f"{where}: {key} is a vector of {len(nominal)} values; give {len(nominal)} numbers "
            f"V1,V2,... or one element {key}[i]=VALUE"
        )
    values, relative, unit = _quantities(items, where)
    if relative:
        raise SweepError(
            f"{where}: give a vector's numbers in the file's unit; a % change scales every element, "
            f"as in {key}=+10%"
        )
    return GridAxis(key, (tuple(values),), False, f"{key}={body}", unit)


def parse_axes(specs: Sequence[str] | Mapping[str, Any] | None, kind: str) -> tuple[Axis, ...]:
    """Axes from spec texts (``["KEY=LO:HI:N", ...]``) or a mapping ``{KEY: "LO:HI:N"}``.

    A grid mapping may also give the values themselves, ``{KEY: [v1, v2, ...]}``.
    """
    if specs is None:
        return ()
    if isinstance(specs, str):
        specs = [specs]
    parse = parse_grid if kind == "grid" else parse_random
    option = "--vary" if kind == "grid" else "--random"
    axes = []
    if isinstance(specs, Mapping):
        for key, spec in specs.items():
            if kind == "grid" and not isinstance(spec, str):
                values = np.asarray(spec).tolist() if isinstance(spec, np.ndarray) else list(spec)
                if not values:
                    raise SweepError(f"{option} {key}: no values; give at least one")
                spec = ",".join(_text(v) for v in values)
            axes.append(parse(f"{key}={spec}", option))
        return tuple(axes)
    return tuple(parse(s, option) for s in specs)


def _text(value: Any) -> str:
    if isinstance(value, bool | np.bool_):
        return "true" if value else "false"
    if _is_number(value) or isinstance(value, np.number):
        return repr(float(value)) if math.isfinite(float(value)) else str(value)
    return str(value)
