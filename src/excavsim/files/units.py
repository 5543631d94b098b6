"""Units a person reads at the edges (data files, command line), SI inside.

A unit is any expression `pint <https://pint.readthedocs.io>`_ parses (``psi``, ``in``,
``L/min``, ``gpm``, ``N s/m``, ``kN/mm``, ``L/(min*bar)``, ``deg``, ``rpm``, ``t``, ...) whose
dimension is that of the quantity's kind (:data:`KINDS`): a mass takes ``kg``, ``t`` or ``lb``, and
``m`` is refused for it with one line naming the dimension found and the one expected. A value is
converted to SI once, when a file is read (:func:`to_si`), or from one unit to another when a
value on the command line carries its own unit (:func:`convert`).

How a unit is checked and converted, and why:

* **The dimension** of a unit is its pint *root units* (metre, gram, second, ampere, ...) with
  their exponents, the radian included: pint counts the radian as dimensionless, but keeps it as a
  root unit, so an angle (``deg``, ``rad``) differs from a plain number (``-``, ``%``) and an
  angular frequency (``rad/s``, ``rpm``) from a rate (``1/s``). A kind's dimension is that of its
  SI unit.
* **Cycles**: an angular frequency also takes hertz (``Hz``, ``kHz``) as cycles per second,
  1 Hz = 2π rad/s (what the hand-written table did; pint alone converts 1 Hz to 1 rad/s). A
  plain ``1/s`` is refused there: rad/s or cycles per second, it does not say.
* **The factors are exact**: the registry computes in fractions (``non_int_type=Fraction``), and a
  factor is rounded to a float once, so it is the float nearest its true value (``L/min`` gives
  1e-3/60 to the last bit, as the table did; float arithmetic in pint would give ``L`` as
  0.0010000000000000002).
* **``t`` is the metric tonne** (1000 kg), defined so on the registry whatever a pint version
  calls ``t`` (pint 0.25's ``t`` is ``metric_ton``). ``gpm`` is the US gallon per minute, which
  pint lacks. ``-`` is a plain number, as the files write it.
* **Speed**: the units of the built-in files and every kind's SI and example units are in
  :mod:`excavsim.files.unit_table`, what pint makes of them written out exactly
  (scripts/unit_table.py; tests/test_units.py holds it equal to pint), so reading the built-in
  files needs no pint; the registry is made on first use of any other unit (pint's import and
  registry take ~0.6 s, paid only by a process that reads such a unit), each unit text is parsed
  once per process (:func:`parse`) and
  every (kind, unit) factor is cached (:func:`functools.lru_cache`), so a sweep that reads the
  same file thousands of times parses each unit once; a cached conversion is one multiplication,
  as with the table. A sweep hands its workers the units the parent parsed (:func:`seed`, through
  ``study.variation.Variants``), so a worker does not import pint at all.
"""

from __future__ import annotations

import functools
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from fractions import Fraction
from typing import Any


class UnitError(ValueError):
    """A unit that is not one of its quantity's kind, or that pint does not know; one line,
    without the key (the reader that catches it puts the key in front)."""


@dataclass(frozen=True)
class Kind:
    """A quantity kind: its SI unit (what excavsim computes in, and what it writes back into a
    file), what it is called in a message, and units it accepts, for messages and the docs."""

    si: str
    name: str  # "mass", "angular frequency": what a message calls a value of the kind
    examples: tuple[str, ...]  # accepted units, the SI unit first
    #: an angular frequency: a unit with a hertz in it counts cycles (1 Hz = 2π rad/s)
    cycles: bool = False

    @property
    def noun(self) -> str:
        """The name with its article: "a mass", "an angle"."""
        return f"{'an' if self.name[0] in 'aeiou' else 'a'} {self.name}"

    @property
    def expected(self) -> str:
        """``"a mass is expected (e.g. kg, t, lb)"``."""
        return f"{self.noun} is expected (e.g. {', '.join(self.examples)})"

    @property
    def hint(self) -> str:
        """``"a unit of mass, e.g. kg, t, lb"``: what a missing unit should be."""
        return f"a unit of {self.name}, e.g. {', '.join(self.examples)}"


#: Every quantity kind a machine or scenario file uses -> its SI unit, name and example units.
KINDS: Mapping[str, Kind] = {
    "length": Kind("m", "length", ("m", "mm", "cm", "in")),
    "mass": Kind("kg", "mass", ("kg", "t", "lb")),
    "inertia": Kind("kg*m^2", "moment of inertia", ("kg*m^2", "t*m^2", "lb*ft^2")),
    "angle": Kind("rad", "angle", ("rad", "deg")),
    "pressure": Kind("Pa", "pressure", ("Pa", "kPa", "MPa", "bar", "psi")),
    "flow": Kind("m^3/s", "flow", ("m^3/s", "L/min", "gpm")),
    "volume": Kind("m^3", "volume", ("m^3", "L", "cm^3", "in^3")),
    "leakage": Kind(
        "m^3/(s*Pa)", "leakage coefficient (flow per pressure)", ("m^3/(s*Pa)", "L/(min*bar)")
    ),
    "damping": Kind("N*s/m", "damping coefficient", ("N*s/m", "N s/m", "kN*s/m")),
    "stiffness": Kind("N/m", "stiffness", ("N/m", "kN/m", "kN/mm", "MN/m")),
    "force": Kind("N", "force", ("N", "kN", "lbf")),
    "velocity": Kind("m/s", "velocity", ("m/s", "mm/s")),
    "acceleration": Kind("m/s^2", "acceleration", ("m/s^2",)),
    "angular_frequency": Kind("rad/s", "angular frequency", ("rad/s", "Hz", "rpm"), cycles=True),
    "voltage": Kind("V", "voltage", ("V", "mV")),
    "per_voltage": Kind("1/V", "inverse voltage", ("1/V",)),
    "time": Kind("s", "time", ("s", "ms", "min")),
    "dimensionless": Kind("-", "plain number", ("-", "%")),
    # controller gains and constants (scenario files)
    "gain_v_per_m": Kind("V/m", "voltage per length", ("V/m", "V/mm")),  # stroke servo K_p
    "gain_v_per_m_s": Kind(
        "V/(m*s)", "voltage per length and time", ("V/(m*s)", "V/(mm*s)")
    ),  # K_i
    "time_squared": Kind("s^2", "time squared", ("s^2",)),  # stroke servo K_ff
    "speed_squared": Kind("m^2/s^2", "speed squared", ("m^2/s^2", "(m/s)^2")),  # NPI leak a
    "gain_v_per_pa": Kind("V/Pa", "voltage per pressure", ("V/Pa", "V/bar", "V/MPa")),  # K_pf
    "per_second": Kind("1/s", "inverse time", ("1/s",)),  # orientation PD K_D
    "per_second_squared": Kind("1/s^2", "inverse time squared", ("1/s^2",)),  # orientation PD K_P
}

#: How the files write a plain number; pint reads it as dimensionless.
_PLAIN = {"-": "dimensionless"}
#: Defined on the registry, replacing pint's own if it has them: ``t`` is the metric tonne
#: whatever a pint version calls ``t``; ``gpm`` (US gallons per minute) pint lacks.
_DEFINITIONS = ("t = 1000 * kilogram", "gpm = gallon / minute")
#: The largest power of a unit in an expression (``m^3`` is fine; ``km^1e308`` would make the
#: exact factor a number of 10^308 digits).
MAX_POWER = 12
#: Root units -> the dimension a message calls them.
_DIMENSIONS = {
    "meter": "[length]", "gram": "[mass]", "second": "[time]", "ampere": "[current]",
    "kelvin": "[temperature]", "mole": "[substance]", "candela": "[luminosity]",
    "radian": "[angle]",
}  # fmt: skip

Dimension = frozenset[tuple[str, Fraction]]


@dataclass(frozen=True)
class Parsed:
    """A unit text as pint reads it: its exact factor to pint's root units, its dimension (the
    root units and their powers, the radian included) and whether it names a hertz."""

    factor: Fraction
    dimension: Dimension
    hertz: bool


@functools.cache
def _registry() -> Any:
    """The pint registry, made on first use: exact fractions, ``t`` = 1000 kg, ``gpm``."""
    import pint

    registry: Any = pint.UnitRegistry(non_int_type=Fraction, on_redefinition="ignore")
    for definition in _DEFINITIONS:
        registry.define(definition)
    return registry


#: Unit text -> what pint made of it: filled by :func:`parse`, or handed over by :func:`seed`.
_PARSED: dict[str, Parsed] = {}
#: The most unit texts kept (a file has a few dozen; a fuzzer may write thousands).
MAX_PARSED = 1024


def parse(unit: str) -> Parsed:
    """The exact factor to root units, the dimension and whether the text ``unit`` counts cycles
    (a hertz in it); cached, so each text is parsed once per process.

    Raises :class:`UnitError` for a text pint does not read as a unit, a unit that is not
    multiplicative (``degC``, ``dB``), or a power beyond ``MAX_POWER``.
    """
    found = _PARSED.get(unit)
    if found is not None:
        return found
    parsed = _known().get(unit) or _parse(unit)
    if len(_PARSED) < MAX_PARSED:
        _PARSED[unit] = parsed
    return parsed


@functools.cache
def _known() -> dict[str, Parsed]:
    """The units of the built-in files and of every kind (:mod:`excavsim.files.unit_table`, what
    pint makes of them, written by scripts/unit_table.py): reading a built-in file needs no pint."""
    from excavsim.files.unit_table import UNITS

    return {
        text: Parsed(Fraction(f), frozenset((name, Fraction(p)) for name, p in dimension), hertz)
        for text, (f, dimension, hertz) in UNITS.items()
    }


def parsed_units() -> dict[str, Parsed]:
    """Every unit text parsed so far in this process (for :func:`seed` in another)."""
    return dict(_PARSED)


def seed(known: Mapping[str, Parsed]) -> None:
    """Take units another process parsed (:func:`parsed_units`): a sweep's worker reads the
    files the parent read, and so needs neither pint's import nor its registry (~0.3 s)."""
    for unit, parsed in known.items():
        if len(_PARSED) >= MAX_PARSED:
            break
        _PARSED.setdefault(unit, parsed)


def _parse(unit: str) -> Parsed:
    text = _PLAIN.get(unit.strip(), unit)
    problem = _number_problem(text)
    if problem:
        raise UnitError(f"unit {unit!r}: {problem}")
    registry = _registry()
    try:
        names = registry.parse_units_as_container(text)
        if any(abs(power) > MAX_POWER for _, power in names.items()):
            raise UnitError(f"unit {unit!r} has a power beyond {MAX_POWER}")
        parsed = registry.Unit(names)
        factor, root = registry.get_root_units(parsed)
    except UnitError:
        raise
    except Exception:  # pint's errors, and its parser's (AssertionError, TypeError, ...)
        raise UnitError(f"unknown unit {unit!r}") from None
    try:  # 1 and 2 of the unit in root units: twice the factor, unless an offset or a logarithm
        one, two = (
            registry.Quantity(Fraction(n), parsed).to_root_units().magnitude for n in (1, 2)
        )
        linear = one == factor and two == 2 * factor
    except Exception:  # pint refuses to convert some of them (dB)
        linear = False
    if not linear:
        raise UnitError(f"unit {unit!r} has an offset or a logarithmic scale")
    # the root units and their powers: a Unit's ``_units``, which pint has no public name for
    dimension = frozenset((name, Fraction(p)) for name, p in root._units.items())
    return Parsed(Fraction(factor), dimension, any(n.endswith("hertz") for n in names))


_TOKEN = re.compile(r"(\d*\.?\d+(?:[eE][+-]?\d+)?)|[^\W\d]\w*|\*\*|\S")
_POWER = ("^", "**")


def _number_problem(text: str) -> str:
    """'' when every number in the unit text ``text`` is a power of at most ``MAX_POWER``
    (``m^3``, ``s**-2``, ``m^(-1)``) that is not itself raised to a power, or the 1 of ``1/s``;
    else what is wrong. pint evaluates numbers exactly, so ``10**1e9`` or ``m^12^12^12`` would
    take it forever; no unit of a quantity needs them."""
    tokens = [m.group(0) for m in _TOKEN.finditer(text)]
    numbers = [m.group(1) is not None for m in _TOKEN.finditer(text)]
    for i, (token, is_number) in enumerate(zip(tokens, numbers, strict=True)):
        if not is_number:
            continue
        before = [t for t in tokens[:i] if t not in "(+-"]
        after = [t for t in tokens[i + 1 :] if t != ")"]
        if token == "1" and tokens[i + 1 : i + 2] == ["/"]:
            continue  # 1/s
        if not (before and before[-1] in _POWER):
            return "a number in a unit can only be a power (m^3, 1/s)"
        if after and after[0] in _POWER:
            return "a power of a power; write the power as one number"
        if abs(float(token)) > MAX_POWER:
            return f"a power beyond {MAX_POWER}"
    return ""


@functools.lru_cache(maxsize=64)
def _kind_unit(kind: str) -> Parsed:
    return parse(KINDS[kind].si)


@functools.cache
def _turn() -> Fraction:
    """One cycle in radians, 2π, exactly as pint defines it."""
    return parse("turn").factor


_RADIAN = ("radian", Fraction(1))


@functools.lru_cache(maxsize=1024)
def exact_factor(kind: str, unit: str) -> Fraction:
    """The exact factor taking a value in ``unit`` to the SI unit of ``kind``.

    Raises :class:`UnitError` (one line naming the unit, the dimension it has and the kind
    expected, with example units) when ``unit`` is unknown or of another dimension.
    """
    spec = KINDS[kind]
    try:
        given = parse(unit)
    except UnitError as exc:
        raise UnitError(f"{exc.args[0]}; {spec.expected}") from None
    si = _kind_unit(kind)
    if given.dimension == si.dimension:
        return given.factor / si.factor
    if spec.cycles and given.hertz and given.dimension | {_RADIAN} == si.dimension:
        return given.factor * _turn() / si.factor  # cycles per time: 1 Hz = 2π rad/s
    raise UnitError(f"unit {unit!r} is {describe(given.dimension)}; {spec.expected}")


@functools.lru_cache(maxsize=1024)
def factor(kind: str, unit: str) -> float:
    """The factor (a float, correctly rounded) taking a value in ``unit`` to the SI unit of
    ``kind``; raises :class:`UnitError` (see :func:`exact_factor`)."""
    value = float(exact_factor(kind, unit))
    if not (math.isfinite(value) and value > 0.0):
        raise UnitError(
            f"unit {unit!r} is too large or too small to compute in; {KINDS[kind].expected}"
        )
    return value


def to_si(kind: str, value: float, unit: str) -> float:
    """Convert ``value`` given in ``unit`` (of the dimension of ``kind``) to SI.

    Raises :class:`UnitError` naming the unit, its dimension and the kind expected.
    """
    return value * factor(kind, unit)


def convert(kind: str, value: float, unit: str, to_unit: str) -> float:
    """``value`` in ``unit`` expressed in ``to_unit``, both units of ``kind``: the exact product
    of ``value`` and the exact ratio of the units, rounded once (``1.3 t`` is 1300.0 kg).

    Raises :class:`UnitError` when either unit is not of ``kind``.
    """
    ratio = exact_factor(kind, unit) / exact_factor(kind, to_unit)
    return float(Fraction(value) * ratio)


def describe(dimension: Dimension) -> str:
    """What a dimension is, for a message: the kind that has it (``"a length"``) or its
    dimensions (``"of dimension [mass] / [length]^4 / [time]"``)."""
    for name, spec in KINDS.items():
        if _kind_unit(name).dimension == dimension:
            return spec.noun
    up = [(n, p) for n, p in sorted(dimension) if p > 0]
    down = [(n, -p) for n, p in sorted(dimension) if p < 0]

    def power(name: str, p: Fraction) -> str:
        shown = _DIMENSIONS.get(name, name)
        return shown if p == 1 else f"{shown}^{p}"

    if not up and not down:
        return "a plain number"
    text = " * ".join(power(n, p) for n, p in up) or "1"
    for n, p in down:
        text += f" / {power(n, p)}"
    return f"of dimension {text}"


def si_unit(kind: str) -> str:
    """The SI unit of ``kind`` as a file writes it (``"kg*m^2"``, ``"-"``)."""
    return KINDS[kind].si
