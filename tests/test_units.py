"""Units parsed by pint (src/excavsim/files/units.py): what is accepted, what is refused and how,
that the built-in files load to the same SI numbers as with the hand-written table it replaced,
the cache, and values with their own unit on the command line (``--set KEY=1.3t``)."""

from __future__ import annotations

import copy
import json
import math
import tomllib
from importlib import resources

import pytest

import excavsim
from cli_run import invoke
from excavsim.files import units
from excavsim.files.units import KINDS, UnitError, convert, factor, to_si
from excavsim.model.machine import Machine, MachineError
from excavsim.study.variation import SweepError, make_plan, parse_grid, parse_random

INCH = 0.0254  # m, exactly
POUND = 0.45359237  # kg, exactly
G0 = 9.80665  # m/s^2, standard gravity (the pound-force)
GALLON = 231 * INCH**3  # US liquid gallon, m^3

# ------------------------------------------------------------------- what the issue asks for
ACCEPTED = [
    ("pressure", "psi", POUND * G0 / INCH**2),
    ("pressure", "bar", 1e5),
    ("pressure", "MPa", 1e6),
    ("length", "in", INCH),
    ("length", "mm", 1e-3),
    ("flow", "gpm", GALLON / 60.0),
    ("flow", "L/min", 1e-3 / 60.0),
    ("stiffness", "MN/m", 1e6),
    ("stiffness", "kN/mm", 1e6),
    ("damping", "N*s/m", 1.0),
    ("damping", "N s/m", 1.0),
    ("damping", "lbf*s/in", POUND * G0 / INCH),
    ("mass", "t", 1000.0),
    ("mass", "lb", POUND),
    ("inertia", "t*m^2", 1000.0),
    ("time", "min", 60.0),
    ("time", "ms", 1e-3),
    ("force", "lbf", POUND * G0),
    ("force", "kN", 1e3),
    ("leakage", "L/(min*bar)", 1e-3 / 60.0 / 1e5),
    ("leakage", "L/min/bar", 1e-3 / 60.0 / 1e5),
    ("angle", "deg", math.pi / 180.0),
    ("angle", "°", math.pi / 180.0),
    ("angular_frequency", "rpm", 2.0 * math.pi / 60.0),
    ("angular_frequency", "Hz", 2.0 * math.pi),
    ("angular_frequency", "kHz", 2000.0 * math.pi),
    ("volume", "in^3", INCH**3),
    ("volume", "cm^3", 1e-6),
    ("voltage", "mV", 1e-3),
    ("per_voltage", "1/V", 1.0),
    ("gain_v_per_m", "V/mm", 1e3),
    ("gain_v_per_m_s", "V/(mm*s)", 1e3),
    ("gain_v_per_pa", "V/bar", 1e-5),
    ("speed_squared", "(m/s)^2", 1.0),
    ("per_second", "1/s", 1.0),
    ("per_second_squared", "1/s^2", 1.0),
    ("dimensionless", "-", 1.0),
    ("dimensionless", "%", 0.01),
]


@pytest.mark.parametrize(("kind", "unit", "si"), ACCEPTED, ids=lambda v: str(v))
def test_the_units_of_the_issue_are_accepted(kind, unit, si):
    assert factor(kind, unit) == pytest.approx(si, rel=1e-15)
    assert to_si(kind, 2.5, unit) == pytest.approx(2.5 * si, rel=1e-15)


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_every_kind_takes_its_examples_and_its_si_unit_is_exactly_1(kind):
    spec = KINDS[kind]
    assert factor(kind, spec.si) == 1.0
    assert spec.examples[0] == spec.si  # messages list the SI unit first
    for unit in spec.examples:
        assert factor(kind, unit) > 0.0


def test_t_is_the_metric_tonne_and_ton_is_not():
    assert factor("mass", "t") == 1000.0
    assert convert("mass", 1.3, "t", "kg") == 1300.0
    assert factor("mass", "ton") == pytest.approx(2000 * POUND, rel=1e-15)  # pint: the short ton


def test_convert_is_rounded_once():
    assert convert("length", 0.1, "in", "m") == 0.00254  # 0.1 * 0.0254 in floats is not
    assert convert("pressure", 200.0, "bar", "MPa") == 20.0
    assert convert("angular_frequency", 0.5, "Hz", "rad/s") == math.pi


# ------------------------------------------------------------------------- the old table
#: The hand-written table units.py replaced: kind -> {spelling: factor to SI}.
OLD_TABLE = {
    "length": {"m": 1.0, "mm": 1e-3, "cm": 1e-2},
    "mass": {"kg": 1.0, "t": 1e3},
    "inertia": {"kg*m^2": 1.0},
    "angle": {"rad": 1.0, "deg": math.pi / 180.0},
    "pressure": {"Pa": 1.0, "kPa": 1e3, "MPa": 1e6, "GPa": 1e9, "bar": 1e5},
    "flow": {"m^3/s": 1.0, "L/min": 1e-3 / 60.0},
    "volume": {"m^3": 1.0, "L": 1e-3, "cm^3": 1e-6},
    "leakage": {"m^3/(s*Pa)": 1.0, "L/(min*bar)": 1e-3 / 60.0 / 1e5},
    "damping": {"N*s/m": 1.0, "kN*s/m": 1e3},
    "stiffness": {"N/m": 1.0, "kN/m": 1e3},
    "force": {"N": 1.0, "kN": 1e3},
    "velocity": {"m/s": 1.0, "mm/s": 1e-3},
    "acceleration": {"m/s^2": 1.0},
    "angular_frequency": {"rad/s": 1.0, "Hz": 2.0 * math.pi},
    "voltage": {"V": 1.0},
    "per_voltage": {"1/V": 1.0},
    "time": {"s": 1.0, "ms": 1e-3},
    "dimensionless": {"-": 1.0},
    "gain_v_per_m": {"V/m": 1.0, "V/mm": 1e3},
    "gain_v_per_m_s": {"V/(m*s)": 1.0, "V/(mm*s)": 1e3},
    "time_squared": {"s^2": 1.0},
    "speed_squared": {"m^2/s^2": 1.0, "(m/s)^2": 1.0},
    "gain_v_per_pa": {"V/Pa": 1.0, "V/MPa": 1e-6, "V/bar": 1e-5},
    "per_second": {"1/s": 1.0},
    "per_second_squared": {"1/s^2": 1.0},
}
#: The old factor computed in floats, 1e-3/60/1e5, is 1 ulp from the true 1/6e9; the new one is
#: the float nearest the true value.
NOT_BITWISE = {("leakage", "L/(min*bar)")}


def test_the_old_tables_spellings_give_the_same_factors():
    assert set(OLD_TABLE) == set(KINDS)
    for kind, table in OLD_TABLE.items():
        for unit, old in table.items():
            new = factor(kind, unit)
            if (kind, unit) in NOT_BITWISE:
                assert new == pytest.approx(old, rel=1e-15, abs=0.0)
                assert new == 1 / 6e9
            else:
                assert new == old, (kind, unit)


def _builtin_texts():
    data = resources.files("excavsim") / "data"
    for folder in ("machines", "scenarios"):
        for f in (data / folder).iterdir():
            if f.name.endswith(".toml"):
                yield f.name, f.read_text(encoding="utf-8")


def _units_in(tree, out):
    if isinstance(tree, dict):
        for key, value in tree.items():
            if key in ("unit", "frequency_unit") and isinstance(value, str):
                out.add(value)
            _units_in(value, out)
    elif isinstance(tree, list):
        for value in tree:
            _units_in(value, out)
    return out


def test_every_unit_the_builtin_files_write_has_its_old_factor_bitwise():
    """Every built-in file therefore loads to the same SI floats as with the old table (the
    reader multiplies each value by the factor once, as before)."""
    used = set()
    for _, text in _builtin_texts():
        _units_in(tomllib.loads(text), used)
    assert used, "the built-in files write units"
    old = {unit: f for table in OLD_TABLE.values() for unit, f in table.items()}
    for unit in sorted(used):
        kinds = [k for k, table in OLD_TABLE.items() if unit in table]
        assert kinds, f"{unit}: not a spelling of the old table"
        for kind in kinds:
            assert (kind, unit) not in NOT_BITWISE
            assert factor(kind, unit) == old[unit], unit


# -------------------------------------------------------------------------------- refusals
WRONG = [
    ("mass", "m", "unit 'm' is a length; a mass is expected (e.g. kg, t, lb)"),
    ("length", "kg", "unit 'kg' is a mass; a length is expected (e.g. m, mm, cm, in)"),
    ("pressure", "N", "unit 'N' is a force; a pressure is expected (e.g. Pa, kPa, MPa, bar, psi)"),
    (
        "leakage",
        "bar/(L/min)",  # the inverse: a flow resistance
        "unit 'bar/(L/min)' is of dimension [mass] / [length]^4 / [time]; a leakage coefficient "
        "(flow per pressure) is expected (e.g. m^3/(s*Pa), L/(min*bar))",
    ),
    ("angle", "-", "unit '-' is a plain number; an angle is expected (e.g. rad, deg)"),
    ("dimensionless", "rad", "unit 'rad' is an angle; a plain number is expected (e.g. -, %)"),
    (
        "angular_frequency",
        "1/s",  # rad/s or cycles per second: it does not say
        "unit '1/s' is an inverse time; an angular frequency is expected (e.g. rad/s, Hz, rpm)",
    ),
    (
        "per_second",
        "rad/s",
        "unit 'rad/s' is an angular frequency; an inverse time is expected (e.g. 1/s)",
    ),
    ("time", "m/s", "unit 'm/s' is a velocity; a time is expected (e.g. s, ms, min)"),
    ("length", "", "unit '' is a plain number; a length is expected (e.g. m, mm, cm, in)"),
]


@pytest.mark.parametrize(("kind", "unit", "message"), WRONG, ids=lambda v: str(v))
def test_a_unit_of_another_dimension_is_refused_in_one_line(kind, unit, message):
    with pytest.raises(UnitError) as info:
        to_si(kind, 1.0, unit)
    assert str(info.value) == message


UNKNOWN = [
    ("length", "blorp", "unknown unit 'blorp'"),
    ("length", "m/", "unknown unit 'm/'"),
    ("mass", "kg kg kg(", "unknown unit 'kg kg kg('"),
    ("length", "degC", "unit 'degC' has an offset or a logarithmic scale"),
    ("dimensionless", "dB", "unit 'dB' has an offset or a logarithmic scale"),
    ("length", "m^13", "unit 'm^13': a power beyond 12"),
    ("length", "m^7*m^7", "unit 'm^7*m^7' has a power beyond 12"),
    ("length", "1e3 m", "unit '1e3 m': a number in a unit can only be a power (m^3, 1/s)"),
    # pint evaluates numbers exactly: these would take it forever, so they are refused first
    ("length", "10**1e9", "unit '10**1e9': a number in a unit can only be a power (m^3, 1/s)"),
    (
        "length",
        "m^12^12^12",
        "unit 'm^12^12^12': a power of a power; write the power as one number",
    ),
]


@pytest.mark.parametrize(("kind", "unit", "start"), UNKNOWN, ids=lambda v: str(v))
def test_an_unknown_unit_is_named_in_one_line(kind, unit, start):
    with pytest.raises(UnitError) as info:
        to_si(kind, 1.0, unit)
    assert str(info.value) == f"{start}; {KINDS[kind].expected}"
    assert "\n" not in str(info.value)


def _paper() -> dict:
    with (resources.files("excavsim") / "data" / "machines" / "paper.toml").open("rb") as f:
        return tomllib.load(f)


def test_a_machine_file_with_a_wrong_unit_names_the_key():
    data = copy.deepcopy(_paper())
    data["boom"]["mass"]["unit"] = "m"
    with pytest.raises(MachineError) as info:
        Machine.from_dict(data, origin="m.toml")
    assert str(info.value) == (
        "m.toml: boom.mass: unit 'm' is a length; a mass is expected (e.g. kg, t, lb)"
    )


def test_a_machine_file_in_other_units_loads_to_the_same_machine():
    data = copy.deepcopy(_paper())
    mass = data["boom"]["mass"]
    mass["value"], mass["unit"] = mass["value"] / 1000.0, "t"
    pressure = data["hydraulics"]["supply_pressure"]
    assert pressure["unit"] == "bar"
    pressure["value"], pressure["unit"] = pressure["value"] / 10.0, "MPa"
    machine = Machine.from_dict(data, origin="m.toml")
    paper = Machine.load("paper")
    assert machine.link_mass[0] == paper.link_mass[0]
    assert machine.supply_pressure == paper.supply_pressure


def test_a_unit_that_is_not_a_text_is_refused():
    data = copy.deepcopy(_paper())
    data["boom"]["mass"]["unit"] = 5
    with pytest.raises(MachineError) as info:
        Machine.from_dict(data, origin="m.toml")
    assert str(info.value) == (
        "m.toml: boom.mass: unit must be a text, a unit of mass, e.g. kg, t, lb; got 5"
    )


# ----------------------------------------------------------------------------------- the cache
def test_each_unit_is_parsed_once_however_often_a_file_is_read():
    """load_scenario runs for every sweep variant: the second load parses no unit again and
    finds every conversion factor in the cache."""
    excavsim.load_scenario("realistic-levelling")
    parsed, factors = units.parsed_units(), units.factor.cache_info()
    for _ in range(3):
        excavsim.load_scenario("realistic-levelling")
    assert units.parsed_units() == parsed
    assert units.factor.cache_info().misses == factors.misses
    assert units.factor.cache_info().hits > factors.hits + 100  # every quantity of the files


_WORKER = """
import pickle, sys
import excavsim
variants = pickle.loads(sys.stdin.buffer.read())
assert "pint" not in sys.modules  # excavsim imports pint on the first unit it reads
variants.build((1300.0,), 0)
print("pint" in sys.modules)
"""


@pytest.mark.parametrize("handed", [True, False], ids=["units-handed-over", "none-handed"])
def test_a_sweep_worker_reads_its_variants_without_pint(handed):
    """A sweep's variants carry the units the parent parsed (units.seed): a worker process builds
    a variant without importing pint (~0.6 s a worker saves); without them too, now that the
    built-in files' units are in files.unit_table (a unit outside it would need pint)."""
    import dataclasses
    import pickle
    import subprocess
    import sys

    plan = make_plan(
        excavsim.load_scenario("paper-levelling"), vary=[parse_grid("machine.boom.mass=1t,2t")]
    )
    variants = plan.variants if handed else dataclasses.replace(plan.variants, units={})
    assert (len(variants.units) > 10) is handed
    done = subprocess.run(
        [sys.executable, "-c", _WORKER],
        input=pickle.dumps(variants),
        capture_output=True,
        check=True,
    )
    assert done.stdout.decode().strip() == "False"


# ------------------------------------------------------------- values with a unit (--set, sweeps)
def test_with_settings_converts_a_value_to_the_files_unit():
    from excavsim.study.variation import with_settings

    base = excavsim.load_scenario("paper-levelling")
    in_t = with_settings(base, ["machine.boom.mass=1.3t"])
    in_kg = with_settings(base, ["machine.boom.mass=1300"])
    assert in_t.machine.link_mass[0] == in_kg.machine.link_mass[0] == 1300.0
    assert in_t.source == in_kg.source.replace("machine.boom.mass=1300", "machine.boom.mass=1.3t")
    spaced = with_settings(base, ["machine.hydraulics.supply_pressure=20 MPa"])
    assert spaced.machine.supply_pressure == 20e6
    hz = with_settings(base, ["environment.stiffness_y.angular_frequency=0.25Hz"])
    assert hz.environment.stiffness[1].angular_frequency == 0.5 * math.pi
    windows = with_settings(base, ["scoring.force=3000ms,7000ms"])
    assert windows.scoring.force == (3.0, 7.0)


@pytest.mark.parametrize(
    ("setting", "message"),
    [
        (
            "machine.boom.link_length=3kg",
            "machine.boom.link_length=3kg: unit 'kg' is a mass; a length is expected "
            "(e.g. m, mm, cm, in)",
        ),
        (
            "machine.boom.mass=2blorp",
            "machine.boom.mass=2blorp: unknown unit 'blorp'; a mass is expected (e.g. kg, t, lb)",
        ),
        (
            "controller.servo.kind=1t",
            "controller.servo.kind=1t: controller.servo.kind takes no unit; give its value "
            "without one",
        ),
        (
            "scoring.force=3s,7000ms",
            "--set scoring.force=3s,7000ms: give every number in the same unit, or all without "
            "one (the file's unit)",
        ),
    ],
)
def test_with_settings_refuses_a_unit_that_does_not_fit(setting, message):
    from excavsim.study.variation import with_settings

    with pytest.raises(SweepError) as info:
        with_settings(excavsim.load_scenario("paper-levelling"), [setting])
    assert str(info.value) == message


def test_sweep_values_with_a_unit_are_recorded_in_the_files_unit():
    base = excavsim.load_scenario("paper-levelling")
    grid = make_plan(base, vary=[parse_grid("machine.boom.mass=1t:1.5t:3")])
    assert grid.values == ((1000.0,), (1250.0,), (1500.0,))
    assert grid.targets[0].unit == "kg"
    assert grid.variant(2).machine.link_mass[0] == 1500.0
    drawn = make_plan(
        base, random=[parse_random("machine.boom.mass=normal:1.2t:0.1t")], samples=4, seed=3
    )
    plain = make_plan(
        base, random=[parse_random("machine.boom.mass=normal:1200:100")], samples=4, seed=3
    )
    assert drawn.values == plain.values
    with pytest.raises(SweepError, match="unit 'bar' is a pressure; a mass is expected"):
        make_plan(base, vary=[parse_grid("machine.boom.mass=1bar:2bar:3")])


def test_a_sinusoids_frequency_key_has_the_frequency_unit():
    from excavsim.study.variation import resolve

    target = resolve(
        excavsim.load_scenario("paper-levelling"), "environment.stiffness_y.angular_frequency"
    )
    assert target.unit == "rad/s"


# ------------------------------------------------------------------------------- the command line
def test_run_set_with_a_unit_is_the_same_run_as_in_the_files_unit(capsys, tmp_path):
    runs = {}
    for label, value in (("t", "1.3t"), ("kg", "1300"), ("default", None)):
        out = tmp_path / label
        args = ["run", "step-arm", "--no-figure", "--set", "timing.duration=0.8", "-o", str(out)]
        if value is not None:
            args += ["--set", f"machine.boom.mass={value}"]
        code, _, err = invoke(capsys, *args)
        assert code == 0, err
        runs[label] = (out / "signals.csv").read_text()
        if value is not None:
            settings = json.loads((out / "metrics.json").read_text())["settings"]
            assert settings == ["timing.duration=0.8", f"machine.boom.mass={value}"]
    assert runs["t"] == runs["kg"]
    assert runs["t"] != runs["default"]  # the boom's mass is 1200 kg in the file


@pytest.mark.parametrize(
    ("setting", "expected"),
    [
        ("machine.boom.link_length=3kg", "a length is expected (e.g. m, mm, cm, in)"),
        ("machine.boom.mass=3m", "a mass is expected (e.g. kg, t, lb)"),
        ("machine.boom.mass=3blorp", "unknown unit 'blorp'"),
    ],
)
def test_run_set_with_a_wrong_unit_exits_2_with_one_line_and_no_files(
    capsys, tmp_path, setting, expected
):
    out = tmp_path / "out"
    code, stdout, err = invoke(capsys, "run", "step-arm", "--set", setting, "-o", str(out))
    assert code == 2
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("excavsim: error: "), err
    assert setting.split("=")[0] in lines[0] and expected in lines[0]
    assert "Traceback" not in err and stdout == ""
    assert not out.exists()


def test_the_docs_table_of_kinds_is_the_code():
    """docs/parts/machine_linkage.md lists every kind with its SI unit and examples."""
    from pathlib import Path

    page = Path(__file__).resolve().parent.parent / "docs" / "parts" / "machine_linkage.md"
    text = page.read_text(encoding="utf-8")
    for kind, spec in KINDS.items():
        examples = ", ".join(f"`{u}`" for u in spec.examples)
        assert f"| {kind} | `{spec.si}` | {examples} |" in text, kind


def test_the_unit_table_is_what_pint_makes_of_each_unit():
    # files.unit_table lets a process read the built-in files without pint: it must be pint's
    from excavsim.files.unit_table import UNITS

    known = units._known()
    assert set(known) == set(UNITS)
    for text, parsed in known.items():
        assert parsed == units._parse(text), text  # _parse always asks pint


def test_the_unit_table_holds_every_unit_the_builtin_files_and_kinds_write():
    import importlib.util
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "scripts" / "unit_table.py"
    spec = importlib.util.spec_from_file_location("unit_table_script", script)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert set(module.texts()) == set(units._known()), "rerun scripts/unit_table.py --write"
    assert {"kg", "bar", "L/min", "deg", "t", "-", "turn"} <= set(units._known())
