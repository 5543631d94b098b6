"""Scenario files: the built-ins in SI, one test per validation rule, and the editing API.

Invalid variants are built from the shipped ``paper-levelling.toml`` and ``step-arm.toml``: parsed
with :mod:`tomllib`, edited as a dict and passed to :meth:`Scenario.from_dict` (or written to
``tmp_path`` where the TOML text itself is the point: ``inf``/``nan``, relative machine paths).
Each error test checks that the message is one line, starts with where it came from, names the
dotted key and says what is allowed.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from excavsim.analysis.scoring import FULL_WINDOWS, Windows, windows_for
from excavsim.config import scenario as scenario_module
from excavsim.config.scenario import (
    Architecture,
    ContourSpec,
    PathKind,
    Scenario,
    ScenarioError,
    ServoKind,
    builtin_scenarios,
    builtin_source,
    load_scenario,
)
from excavsim.control.trajectory import LinePath, PolylinePath
from excavsim.files.units import KINDS
from excavsim.model import kinematics, linkage
from excavsim.model.environment import Sinusoid, SpringDamper
from excavsim.model.machine import Machine

FOLDER = Path(str(resources.files("excavsim") / "data" / "scenarios"))
MACHINE_TOML = Path(str(resources.files("excavsim") / "data" / "machines" / "paper.toml"))
ORIGIN = "variant.toml"
BUILTINS = [
    "fixed-ground-levelling",
    "hydraulic-levelling",
    "paper-levelling",
    "paper-levelling-wellposed",
    "realistic-levelling",
    "realistic-levelling-medium-20t",
    "realistic-levelling-mini-5t",
    "step-arm",
    "step-boom",
]
W = math.pi / 6.0  # [rad/s] the paper's k_ey frequency


def _parsed(name: str) -> dict:
    with (FOLDER / f"{name}.toml").open("rb") as f:
        return tomllib.load(f)


_DATA = {name: _parsed(name) for name in BUILTINS}


@pytest.fixture(scope="module")
def paper() -> Scenario:
    return load_scenario("paper-levelling")


@pytest.fixture(scope="module")
def machine() -> Machine:
    return Machine.load("paper")


@pytest.fixture
def data() -> dict:
    """A fresh, editable copy of the parsed paper-levelling.toml."""
    return copy.deepcopy(_DATA["paper-levelling"])


@pytest.fixture
def step() -> dict:
    """A fresh, editable copy of the parsed step-arm.toml."""
    return copy.deepcopy(_DATA["step-arm"])


def _one_line(message: str, origin: str | None) -> str:
    assert "\n" not in message, message
    if origin is not None:
        assert message.startswith(f"{origin}: "), message
    return message


def error_of(data: dict) -> str:
    """The one-line ScenarioError message that ``data`` produces."""
    with pytest.raises(ScenarioError) as info:
        Scenario.from_dict(data, origin=ORIGIN, folder=FOLDER)
    return _one_line(str(info.value), ORIGIN)


def build(data: dict) -> Scenario:
    return Scenario.from_dict(data, origin=ORIGIN, folder=FOLDER)


def q(value, unit, **extra) -> dict:
    """A quantity table."""
    return {"value": value, "unit": unit, **extra}


# ------------------------------------------------------------------------------------ built-ins
def test_builtin_scenarios_lists_the_shipped_files():
    assert builtin_scenarios() == BUILTINS


@pytest.mark.parametrize("name", BUILTINS)
def test_every_builtin_loads_and_is_named_after_its_file(name):
    s = load_scenario(name)
    assert s.name == name
    assert s.source == builtin_source(name) == (FOLDER / f"{name}.toml").read_text("utf-8")
    assert s.description


@pytest.mark.parametrize("name", BUILTINS)
def test_every_builtin_value_gives_its_source(name):
    """Each quantity of a built-in carries a source (the reason for its value)."""
    missing = []

    def walk(table, where):
        for key, value in table.items():
            here = f"{where}.{key}" if where else key
            if isinstance(value, dict) and "unit" in value:
                if not value.get("source"):
                    missing.append(here)
            elif isinstance(value, dict):
                walk(value, here)

    walk(_DATA[name], "")
    assert missing == []
    assert load_scenario(name).sources  # kept on the object


def test_paper_levelling_is_section_4_in_si(paper):
    """Section 4 of the paper in SI. The paper gives no stroke-servo gains: the file's are those
    ``excavsim tune --pressure-feedback`` designed on this path for the sealed-piston machine
    (GM >= 6 dB, PM >= 45 deg; commit 337a006), dynamic pressure feedback on boom and arm."""
    assert paper.machine.name == "paper"
    assert (paper.timing.duration, paper.timing.control_period) == (10.0, 0.004)
    assert paper.timing.plant_step == pytest.approx(5e-4, rel=1e-15)
    assert paper.timing.substeps == 8
    assert paper.path.kind is PathKind.LINE
    np.testing.assert_array_equal(paper.path.points, [[6.0, 1.5], [4.5, 0.0]])
    assert (paper.path.start_time, paper.path.end_time) == (0.5, 8.5)
    assert paper.path.orientation == pytest.approx(-math.pi / 2, rel=1e-15)
    assert paper.stroke_step is None
    env = paper.environment
    assert env.enabled and not env.unilateral
    np.testing.assert_array_equal(env.offset, [0.0, 0.0])
    assert env.stiffness == (Sinusoid(1000.0, 0.0, 0.0), Sinusoid(1000.0, 1000.0, W))
    assert env.damping == (Sinusoid(100.0, 0.0, 0.0), Sinusoid(100.0, 100.0, W))
    np.testing.assert_array_equal(paper.desired_force, [-5.0, -10.0])
    c = paper.controller
    assert c.architecture is Architecture.PAPER
    np.testing.assert_array_equal(c.impedance.mass, [10.0, 10.0])
    np.testing.assert_array_equal(c.impedance.damping, [300.0, 300.0])
    assert c.impedance.adaptation_gain == 0.2
    assert (c.reference_model.orientation_kp, c.reference_model.orientation_kd) == (25.0, 10.0)
    assert c.reference_model.inertia_estimate_scale == 0.3
    assert c.servo.kind is ServoKind.NPI
    np.testing.assert_array_equal(c.servo.proportional_gain, [110.0, 84.1, 446.0])
    np.testing.assert_array_equal(c.servo.integral_gain, [367.0, 367.0, 2570.0])
    np.testing.assert_array_equal(c.servo.feedforward_gain, [0.08815, 0.0438, 0.01022])
    np.testing.assert_array_equal(c.servo.pressure_feedback_gain, [3.16e-7, 7.94e-8, 0.0])
    assert c.servo.pressure_feedback_cutoff == 21.6
    for key in ("proportional_gain", "integral_gain", "pressure_feedback_gain"):
        assert paper.sources[f"controller.servo.{key}"].startswith("[A] excavsim tune")
    assert c.servo.leak_constant == 0.05
    assert not c.force_feedback.enabled  # the paper's controller: no outer force loop
    assert c.contour.enabled
    np.testing.assert_array_equal(c.contour.weights, [0.2, 0.3])
    assert not c.tde_feedforward.enabled
    assert c.tde_feedforward.inertia_estimate_scale == 0.3


def _differences(a: dict, b: dict, where: str = "") -> set[str]:
    """Dotted keys whose values differ between two parsed files (sources ignored)."""
    out = set()
    for key in set(a) | set(b):
        here = f"{where}.{key}" if where else key
        va, vb = a.get(key), b.get(key)
        if isinstance(va, dict) and isinstance(vb, dict):
            sub = _differences(va, vb, here)
            out |= {k for k in sub if not k.endswith(".source")}
        elif va != vb:
            out.add(here)
    return out


def test_wellposed_differs_from_paper_in_the_y_sine_amplitudes_and_the_force_loop():
    """The well-posed variant changes the y sine amplitudes, closes the outer force loop
    ([controller.force_feedback], absent from paper-levelling.toml) and leaves contour
    compensation off (it costs the machine's force there); the servos are the same gains, which
    it designs afresh for another path at set-up (``design``)."""
    assert _differences(_DATA["paper-levelling"], _DATA["paper-levelling-wellposed"]) == {
        "name",
        "description",
        "controller.servo.design",
        "environment.stiffness_y.amplitude",
        "environment.damping_y.amplitude",
        "controller.force_feedback",
        "controller.contour.enabled",
    }
    assert not load_scenario("paper-levelling-wellposed").controller.contour.enabled
    assert _DATA["paper-levelling-wellposed"]["controller"]["force_feedback"] == {"enabled": True}
    assert load_scenario("paper-levelling-wellposed").controller.force_feedback.enabled
    env = load_scenario("paper-levelling-wellposed").environment
    assert env.stiffness[1] == Sinusoid(1000.0, 500.0, W)
    assert env.damping[1] == Sinusoid(100.0, 50.0, W)
    assert env.stiffness[1].minimum == 500.0  # never loses its stiffness


def test_hydraulic_levelling_is_wellposed_with_the_mode_a_gains():
    """hydraulic-levelling is the well-posed task in Mode A: the admittance (M, B, eta) that
    ``excavsim tune`` designed around the same servos (with the ground it is designed for as
    ``reference_stiffness``), no outer force loop (the well-posed file's
    [controller.force_feedback] is absent) and no contour compensation."""
    assert _differences(_DATA["paper-levelling-wellposed"], _DATA["hydraulic-levelling"]) == {
        "name",
        "description",
        "controller.architecture",
        "controller.impedance.mass.value",
        "controller.impedance.damping.value",
        "controller.impedance.adaptation_gain.value",
        "controller.force_feedback",
        "controller.contour.enabled",
    }
    s = load_scenario("hydraulic-levelling")
    c = s.controller
    assert c.architecture is Architecture.HYDRAULIC
    np.testing.assert_array_equal(c.impedance.mass, [21.0, 55.2])
    np.testing.assert_array_equal(c.impedance.damping, [526.0, 832.0])
    assert c.impedance.adaptation_gain == 0.00335
    np.testing.assert_array_equal(c.impedance.reference_stiffness, [1000.0, 1000.0])
    assert s.sources["controller.impedance.adaptation_gain"].startswith("[A] excavsim tune")
    assert not c.force_feedback.enabled


def test_realistic_levelling_scales_the_impedance_with_the_stiffness(paper):
    s = load_scenario("realistic-levelling")
    env = s.environment
    assert env.stiffness == (Sinusoid(2e5, 0.0, 0.0), Sinusoid(2e5, 1e5, W))  # +-50 % sine
    for k, b in zip(env.stiffness, env.damping, strict=True):  # B_e = 0.1 s K_e
        assert (b.offset, b.amplitude, b.angular_frequency) == pytest.approx(
            (0.1 * k.offset, 0.1 * k.amplitude, k.angular_frequency), rel=1e-15
        )
    np.testing.assert_array_equal(s.desired_force, [-1000.0, -2000.0])
    factor = env.stiffness[0].offset / paper.environment.stiffness[0].offset
    assert factor == 200.0
    imp, ref = s.controller.impedance, paper.controller.impedance
    np.testing.assert_allclose(imp.mass, factor * ref.mass, rtol=1e-15)  # 2000 kg
    np.testing.assert_allclose(imp.damping, factor * ref.damping, rtol=1e-15)  # 60000 N s/m
    assert imp.adaptation_gain == ref.adaptation_gain
    assert s.controller.architecture is Architecture.PAPER
    # the same rest penetration F_d / K_e as the paper: (-5, -10) mm
    k_s = np.array([k.offset for k in env.stiffness])
    k_p = np.array([k.offset for k in paper.environment.stiffness])
    np.testing.assert_allclose(s.desired_force / k_s, paper.desired_force / k_p, rtol=1e-15)


@pytest.mark.parametrize(("name", "joint"), [("step-boom", 0), ("step-arm", 1)])
def test_step_scenarios_are_a_20_mm_step_in_free_space(name, joint, machine):
    s = load_scenario(name)
    assert s.path.kind is PathKind.STROKE_STEP
    assert s.path.points.shape == (0, 2)
    assert s.timing.duration == 3.0
    st_ = s.stroke_step
    assert (st_.joint, st_.size, st_.time) == (joint, pytest.approx(0.020, rel=1e-15), 0.5)
    np.testing.assert_allclose(st_.pose, np.radians([40.89, -38.38, -92.51]), rtol=1e-15)
    assert s.path.orientation == pytest.approx(float(np.sum(st_.pose)), rel=1e-15)
    assert not s.environment.enabled and s.contact() is None
    assert s.path_object() is None
    assert s.controller.servo.kind is ServoKind.NPI
    np.testing.assert_array_equal(s.desired_force, [0.0, 0.0])
    # the pose is the levelling task's start, and the step stays inside the stroke
    q0 = kinematics.inverse(machine, 6.0, 1.5, -math.pi / 2)
    np.testing.assert_allclose(st_.pose, q0, atol=1e-4)
    target = linkage.stroke(machine, st_.pose)[joint] + st_.size
    assert 0.0 < target < machine.stroke_max[joint]


def test_linear_pi_comparison_is_one_value_away():
    npi = load_scenario("step-arm")
    pi = npi.with_value("controller.servo.kind", "pi")
    assert pi.controller.servo.kind is ServoKind.PI
    for name in ("proportional_gain", "integral_gain", "feedforward_gain"):
        np.testing.assert_array_equal(
            getattr(pi.controller.servo, name), getattr(npi.controller.servo, name)
        )


def test_scenario_is_immutable(paper):
    with pytest.raises(AttributeError):
        paper.name = "other"
    with pytest.raises(ValueError):
        paper.desired_force[0] = 1.0
    with pytest.raises(ValueError):
        paper.path.points[0, 0] = 1.0
    with pytest.raises(TypeError):
        paper.sources["timing.duration"] = "changed"


@pytest.mark.parametrize("as_type", [str, Path], ids=["str", "Path"])
def test_load_by_path_equals_load_by_name(paper, tmp_path, as_type):
    path = tmp_path / "copy.toml"
    path.write_text(paper.source, encoding="utf-8")
    loaded = load_scenario(as_type(path))
    assert loaded.name == paper.name and loaded.source == paper.source
    np.testing.assert_array_equal(loaded.path.points, paper.path.points)


def test_machine_path_is_relative_to_the_scenario_file(tmp_path):
    (tmp_path / "machines").mkdir()
    text = MACHINE_TOML.read_text("utf-8").replace("value = 1200, unit", "value = 1300, unit", 1)
    (tmp_path / "machines" / "heavy.toml").write_text(text, encoding="utf-8")
    scen = builtin_source("paper-levelling").replace(
        'machine = "paper"', 'machine = "machines/heavy.toml"'
    )
    (tmp_path / "s.toml").write_text(scen, encoding="utf-8")
    s = load_scenario(tmp_path / "s.toml")
    assert s.machine.link_mass[0] == 1300.0


def test_units_are_interchangeable(paper, data):
    """The same scenario written in other accepted units loads to the same SI values."""
    data["timing"]["duration"] = q(10000, "ms")
    data["path"]["points"] = q([[600, 150], [450, 0]], "cm")
    data["path"]["orientation"] = q(-math.pi / 2, "rad")
    data["force"]["desired"] = q([-0.005, -0.01], "kN")
    data["environment"]["stiffness_y"] = {
        "offset": 1,
        "amplitude": 1,
        "angular_frequency": 1 / 12,
        "unit": "kN/m",
        "frequency_unit": "Hz",
    }
    data["controller"]["servo"]["proportional_gain"] = q([0.11, 0.0841, 0.446], "V/mm")
    data["controller"]["servo"]["integral_gain"] = q([0.367, 0.367, 2.57], "V/(mm*s)")
    data["controller"]["servo"]["pressure_feedback_gain"] = q([0.0316, 0.00794, 0.0], "V/bar")
    data["controller"]["servo"]["pressure_feedback_cutoff"] = q(21.6 / (2 * math.pi), "Hz")
    data["controller"]["servo"]["leak_constant"] = q(0.05, "(m/s)^2")
    other = build(data)
    assert other.timing.duration == paper.timing.duration
    np.testing.assert_allclose(other.path.points, paper.path.points, rtol=1e-15)
    assert other.path.orientation == paper.path.orientation
    np.testing.assert_allclose(other.desired_force, paper.desired_force, rtol=1e-15)
    k = other.environment.stiffness[1]
    assert (k.offset, k.amplitude) == (1000.0, 1000.0)
    assert k.angular_frequency == pytest.approx(W, rel=1e-15)
    for name in ("proportional_gain", "integral_gain", "pressure_feedback_gain"):
        np.testing.assert_allclose(
            getattr(other.controller.servo, name),
            getattr(paper.controller.servo, name),
            rtol=1e-15,
        )
    assert other.controller.servo.pressure_feedback_cutoff == pytest.approx(21.6, rel=1e-15)
    assert other.controller.servo.leak_constant == 0.05


@pytest.mark.parametrize(
    ("kind", "si"),
    [
        ("gain_v_per_m", "V/m"),
        ("gain_v_per_m_s", "V/(m*s)"),
        ("time_squared", "s^2"),
        ("speed_squared", "m^2/s^2"),
        ("per_second", "1/s"),
        ("per_second_squared", "1/s^2"),
    ],
)
def test_controller_unit_kinds_have_their_si_spelling(kind, si):
    assert KINDS[kind].si == si


# ------------------------------------------------------------------------------ objects for a run
def test_path_object_is_the_line_with_its_time_law(paper):
    path = paper.path_object()
    assert isinstance(path, LinePath)
    np.testing.assert_array_equal(path.position(0.0), [6.0, 1.5])
    np.testing.assert_array_equal(path.position(9.0), [4.5, 0.0])
    assert (path.t0, path.t1, path.orientation) == (0.5, 8.5, paper.path.orientation)
    assert path.peak_speed() == pytest.approx(1.875 * math.hypot(1.5, 1.5) / 8.0, rel=1e-14)


def test_polyline_path_object(data):
    data["path"]["kind"] = "polyline"
    data["path"]["points"] = q([[6.0, 1.5], [5.0, 0.5], [4.5, 0.5]], "m")
    path = build(data).path_object()
    assert isinstance(path, PolylinePath)
    np.testing.assert_array_equal(path.vertices, [[6.0, 1.5], [5.0, 0.5], [4.5, 0.5]])
    np.testing.assert_array_equal(path.position(8.5), [4.5, 0.5])


def test_contact_is_the_spring_damper_of_the_file(paper):
    contact = paper.contact()
    assert isinstance(contact, SpringDamper)
    assert contact.stiffness == paper.environment.stiffness and not contact.unilateral
    t, x, xd = 3.0, np.array([5.0, 0.9]), np.array([0.1, -0.2])
    xe, xde = np.array([5.01, 0.92]), np.array([0.0, 0.0])
    k = np.array([1000.0, 1000.0 + 1000.0 * math.sin(W * t)])
    b = np.array([100.0, 100.0 + 100.0 * math.sin(W * t)])
    np.testing.assert_allclose(contact.force(t, x, xd, xe, xde), k * (x - xe) + b * (xd - xde))


def test_unilateral_contact(data):
    data["environment"]["unilateral"] = True
    assert build(data).contact().unilateral


def test_environment_disabled_needs_only_enabled(data):
    data["environment"] = {"enabled": False}
    del data["force"]
    s = build(data)
    assert s.contact() is None
    np.testing.assert_array_equal(s.desired_force, [0.0, 0.0])


# ---------------------------------------------------------------------------- missing / unknown
@pytest.mark.parametrize("section", ["timing", "path", "environment", "controller", "force"])
def test_missing_section(data, section):
    del data[section]
    assert error_of(data).endswith(f"{section}: missing section; add a [{section}] table")


@pytest.mark.parametrize(
    "section", ["impedance", "reference_model", "servo", "contour", "tde_feedforward"]
)
def test_missing_controller_section(data, section):
    del data["controller"][section]
    assert error_of(data).endswith(
        f"controller.{section}: missing section; add a [controller.{section}] table"
    )


def test_missing_stroke_step_section(step):
    del step["stroke_step"]
    assert error_of(step).endswith("stroke_step: missing section; add a [stroke_step] table")


@pytest.mark.parametrize(
    ("keys", "expected"),
    [
        (("timing", "duration"), "timing.duration: missing; give { value = ..., unit = "),
        (("path", "points"), "path.points: missing; give"),
        (("path", "start_time"), "path.start_time: missing; give"),
        (("path", "orientation"), "path.orientation: missing; give"),
        (("environment", "unilateral"), "environment.unilateral: missing; give true or false"),
        (("environment", "offset"), "environment.offset: missing; give"),
        (("environment", "stiffness_y"), "environment.stiffness_y: missing; give { offset = "),
        (("force", "desired"), "force.desired: missing; give"),
        (("controller", "architecture"), "controller.architecture: missing; give one of paper"),
        (("controller", "impedance", "mass"), "controller.impedance.mass: missing; give"),
        (
            ("controller", "reference_model", "orientation_kp"),
            "controller.reference_model.orientation_kp: missing; give",
        ),
        (("controller", "servo", "kind"), "controller.servo.kind: missing; give one of npi, pi"),
        (("controller", "servo", "leak_constant"), "controller.servo.leak_constant: missing"),
        (("controller", "contour", "enabled"), "controller.contour.enabled: missing; give true"),
        (
            ("controller", "tde_feedforward", "inertia_estimate_scale"),
            "controller.tde_feedforward.inertia_estimate_scale: missing",
        ),
    ],
)
def test_missing_key(data, keys, expected):
    node = data
    for k in keys[:-1]:
        node = node[k]
    del node[keys[-1]]
    assert expected in error_of(data)


def test_missing_key_names_the_allowed_units(data):
    del data["controller"]["servo"]["integral_gain"]
    assert error_of(data).endswith(
        'controller.servo.integral_gain: missing; give { value = ..., unit = "..." } with a unit '
        "of voltage per length and time, e.g. V/(m*s), V/(mm*s)"
    )


@pytest.mark.parametrize("key", ["joint", "size", "time", "pose"])
def test_missing_stroke_step_key(step, key):
    del step["stroke_step"][key]
    assert f"stroke_step.{key}: missing" in error_of(step)


@pytest.mark.parametrize("key", ["name", "machine"])
def test_missing_top_level_text(data, key):
    del data[key]
    assert f"{key}: missing" in error_of(data)


@pytest.mark.parametrize("part", ["value", "unit"])
def test_missing_part_of_a_value(data, part):
    del data["timing"]["plant_step"][part]
    assert f"timing.plant_step: missing {part}; give {part} = " in error_of(data)


def test_source_is_optional_in_user_files(data):
    del data["timing"]["duration"]["source"]
    del data["environment"]["stiffness_x"]["source"]
    s = build(data)
    assert "timing.duration" not in s.sources and "timing.control_period" in s.sources


@pytest.mark.parametrize("part", ["offset", "amplitude", "angular_frequency", "unit"])
def test_missing_part_of_a_sinusoid(data, part):
    del data["environment"]["damping_x"][part]
    assert f"environment.damping_x: missing {part}; give {{ offset = " in error_of(data)


@pytest.mark.parametrize(
    ("keys", "allowed"),
    [
        (
            (),
            "controller, description, environment, force, force_sensor, machine, machine_overrides",
        ),
        (("timing",), "atol, control_period, duration, integrator, plant_step, rtol"),
        (("path",), "end_time, kind, orientation, points, start_time"),
        (("environment",), "damping_x, damping_y, enabled, kind, offset, stiffness_x, stiffness_y"),
        (("environment", "stiffness_x"), "amplitude, angular_frequency, frequency_unit, offset"),
        (("force",), "desired"),
        (("controller",), "architecture, contour, force_feedback, impedance, reference_model"),
        (("controller", "impedance"), "adaptation_gain, damping, mass"),
        (("controller", "reference_model"), "inertia_estimate_scale, orientation_kd"),
        (("controller", "servo"), "feedforward_gain, integral_gain, kind, leak_constant"),
        (("controller", "contour"), "enabled, weights"),
        (("controller", "tde_feedforward"), "enabled, inertia_estimate_scale"),
    ],
)
def test_unknown_key(data, keys, allowed):
    node = data
    for k in keys:
        node = node[k]
    node["colour"] = "yellow"
    where = ".".join((*keys, "colour"))
    msg = error_of(data)
    assert f"{where}: unknown key; allowed: " in msg and allowed in msg


def test_unknown_key_in_stroke_step(step):
    step["stroke_step"]["colour"] = "yellow"
    assert error_of(step).endswith(
        "stroke_step.colour: unknown key; allowed: joint, pose, size, time"
    )


def test_unknown_entry_in_a_value(data):
    data["timing"]["duration"]["tolerance"] = 1
    assert error_of(data).endswith(
        "timing.duration: unknown entry 'tolerance'; allowed: value, unit, source"
    )


def test_stroke_step_table_only_with_a_stroke_step(data, step):
    data["stroke_step"] = step["stroke_step"]
    assert error_of(data).endswith(
        'stroke_step: only used with path.kind = "stroke-step"; remove the [stroke_step] table'
    )


def test_path_keys_unused_with_a_stroke_step(step, data):
    step["path"]["points"] = data["path"]["points"]
    assert 'path.points: not used with kind = "stroke-step"' in error_of(step)


# -------------------------------------------------------------------------------------- types
@pytest.mark.parametrize("value", ["10", True, [10]], ids=["text", "bool", "list"])
def test_value_not_a_number(data, value):
    data["timing"]["duration"]["value"] = value
    assert f"timing.duration: value must be a number, got {value!r}" in error_of(data)


def test_value_not_a_table(data):
    data["timing"]["duration"] = 10
    assert 'timing.duration: must be a table { value = ..., unit = "..." }' in error_of(data)


def test_section_not_a_table(data):
    data["timing"] = 10
    assert error_of(data).endswith("timing: must be a table [timing], got 10")


@pytest.mark.parametrize("value", ["yes", 1])
def test_flag_not_a_bool(data, value):
    data["controller"]["contour"]["enabled"] = value
    assert error_of(data).endswith(
        f"controller.contour.enabled: must be true or false, got {value!r}"
    )


def test_name_must_be_a_text(data):
    data["name"] = ""
    assert "name: missing or empty; give a text" in error_of(data)


def test_description_must_be_a_text(data):
    data["description"] = 3
    assert error_of(data).endswith("description: must be a text, got 3")


def test_machine_must_be_a_text(data):
    data["machine"] = 3
    assert "machine: must be a non-empty text" in error_of(data)


def test_vector_value_not_a_list(data):
    data["controller"]["impedance"]["mass"]["value"] = 10
    assert error_of(data).endswith(
        "controller.impedance.mass: value must be a list of 2 numbers (x, y), got 10"
    )


def test_vector_element_not_a_number(data):
    data["controller"]["servo"]["integral_gain"]["value"] = [800, "fast", 3200]
    assert "controller.servo.integral_gain: value (arm) must be a number, got 'fast'" in error_of(
        data
    )


def test_point_not_a_pair(data):
    data["path"]["points"]["value"] = [[6.0, 1.5], [4.5]]
    assert error_of(data).endswith("path.points: point 2 must be [x, y] (2 numbers), got [4.5]")


def test_points_not_a_list(data):
    data["path"]["points"]["value"] = 6.0
    assert "path.points: value must be a list of [x, y] points, got 6.0" in error_of(data)


def test_wrong_unit(data):
    data["timing"]["duration"]["unit"] = "m"
    assert error_of(data).endswith(
        "timing.duration: unit 'm' is a length; a time is expected (e.g. s, ms, min)"
    )


def test_wrong_unit_of_a_sinusoid(data):
    data["environment"]["stiffness_x"]["unit"] = "N"
    assert "environment.stiffness_x: unit 'N' is a force; a stiffness is expected" in error_of(data)


# ------------------------------------------------------------------------------------- enums
@pytest.mark.parametrize(
    ("keys", "allowed"),
    [
        (("path", "kind"), "line, polyline, stroke-step"),
        (("controller", "architecture"), "paper, hydraulic"),
        (("controller", "servo", "kind"), "npi, pi"),
    ],
)
@pytest.mark.parametrize("value", ["other", 3])
def test_unknown_enum_value_lists_the_allowed(data, keys, allowed, value):
    node = data
    for k in keys[:-1]:
        node = node[k]
    node[keys[-1]] = value
    assert error_of(data).endswith(f"{'.'.join(keys)}: unknown value {value!r}; allowed: {allowed}")


def test_unknown_stroke_step_joint(step):
    step["stroke_step"]["joint"] = "stick"
    assert error_of(step).endswith(
        "stroke_step.joint: unknown value 'stick'; allowed: boom, arm, bucket"
    )


# --------------------------------------------------------------------------------- non-finite
@pytest.mark.parametrize("token", ["inf", "-inf", "nan"])
@pytest.mark.parametrize(
    ("line", "replacement", "where", "what"),
    [
        ("duration = { value = 10,", "duration = { value = {t},", "timing.duration", "value"),
        (
            "desired = { value = [-5, -10],",
            "desired = { value = [-5, {t}],",
            "force.desired",
            "value (y)",
        ),
        (
            "points = { value = [[6.0, 1.5],",
            "points = { value = [[{t}, 1.5],",
            "path.points",
            "point 1 x",
        ),
        (
            "stiffness_x = { offset = 1000,",
            "stiffness_x = { offset = {t},",
            "environment.stiffness_x",
            "offset",
        ),
    ],
)
def test_non_finite_numbers(tmp_path, token, line, replacement, where, what):
    text = builtin_source("paper-levelling")
    assert text.count(line) == 1
    path = tmp_path / "variant.toml"
    path.write_text(text.replace(line, replacement.replace("{t}", token)), encoding="utf-8")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    msg = _one_line(str(info.value), str(path))
    assert f"{where}: {what} must be finite, got " in msg


def test_not_toml(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("name = [", encoding="utf-8")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert _one_line(str(info.value), None).startswith(
        f"scenario file {path}: not valid TOML (UTF-8 text): "
    )


def test_missing_file(tmp_path):
    with pytest.raises(ScenarioError) as info:
        load_scenario(tmp_path / "none.toml")
    assert "no such file" in _one_line(str(info.value), None)


def test_unknown_builtin():
    with pytest.raises(ScenarioError) as info:
        builtin_source("paper-digging")
    msg = _one_line(str(info.value), "scenario 'paper-digging'")
    assert msg.endswith(f"not a file and not a built-in; built-ins: {', '.join(BUILTINS)}")
    with pytest.raises(ScenarioError):
        load_scenario("paper-digging")


# ------------------------------------------------------------------------------ vector lengths
@pytest.mark.parametrize(
    ("keys", "value", "expected"),
    [
        (("controller", "impedance", "mass"), [10, 10, 10], "a list of 2 numbers (x, y), got 3"),
        (
            ("controller", "servo", "proportional_gain"),
            [100, 160],
            "a list of 3 numbers (boom, arm, bucket), got 2",
        ),
        (("controller", "contour", "weights"), [0.2], "a list of 2 numbers (W1, W2), got 1"),
        (("force", "desired"), [-5, -10, 0], "a list of 2 numbers (x, y), got 3"),
        (("environment", "offset"), [0], "a list of 2 numbers (x, y), got 1"),
    ],
)
def test_wrong_vector_length(data, keys, value, expected):
    node = data
    for k in keys:
        node = node[k]
    node["value"] = value
    assert f"{'.'.join(keys)}: value must be {expected}" in error_of(data)


def test_wrong_pose_length(step):
    step["stroke_step"]["pose"]["value"] = [40.89, -38.38]
    assert "stroke_step.pose: value must be a list of 3 numbers (boom, arm, bucket), got 2" in (
        error_of(step)
    )


# ------------------------------------------------------------------------------------- signs
@pytest.mark.parametrize(
    ("keys", "value", "unit"),
    [
        (("timing", "duration"), 0, "s"),
        (("timing", "control_period"), -4, "ms"),
        (("timing", "plant_step"), 0, "ms"),
        (("controller", "reference_model", "orientation_kp"), 0, "1/s^2"),
        (("controller", "reference_model", "orientation_kd"), -10, "1/s"),
        (("controller", "reference_model", "inertia_estimate_scale"), 0, "-"),
        (("controller", "servo", "leak_constant"), 0, "m^2/s^2"),
        (("controller", "tde_feedforward", "inertia_estimate_scale"), -0.3, "-"),
    ],
)
def test_must_be_positive(data, keys, value, unit):
    node = data
    for k in keys:
        node = node[k]
    node["value"] = value
    assert error_of(data).endswith(f"{'.'.join(keys)}: must be positive (> 0), got {value} {unit}")


@pytest.mark.parametrize(
    ("keys", "value", "label"),
    [
        (("controller", "impedance", "mass"), [10, 0], "y"),
        (("controller", "impedance", "damping"), [-300, 300], "x"),
        (("controller", "servo", "proportional_gain"), [100, 0, 200], "arm"),
        (("controller", "servo", "integral_gain"), [800, 2560, -1], "bucket"),
    ],
)
def test_vector_must_be_positive(data, keys, value, label):
    node = data
    for k in keys:
        node = node[k]
    node["value"] = value
    msg = error_of(data)
    assert f"{'.'.join(keys)}: must be positive (> 0), got {value!r}" in msg
    assert msg.endswith(f"({label})")


@pytest.mark.parametrize(
    ("keys", "value"),
    [
        (("controller", "impedance", "adaptation_gain"), -0.1),
        (("controller", "contour", "weights"), [0.2, -0.3]),
        (("controller", "servo", "feedforward_gain"), [0.04, -0.0063, 0.0032]),
    ],
)
def test_must_not_be_negative(data, keys, value):
    node = data
    for k in keys:
        node = node[k]
    node["value"] = value
    assert f"{'.'.join(keys)}: must not be negative (>= 0), got {value!r}" in error_of(data)


def test_zero_gains_where_allowed(data):
    data["controller"]["impedance"]["adaptation_gain"]["value"] = 0
    data["controller"]["contour"]["weights"]["value"] = [0, 0]
    data["controller"]["servo"]["feedforward_gain"]["value"] = [0, 0, 0]
    s = build(data)
    assert s.controller.impedance.adaptation_gain == 0.0


def test_stiffness_offset_must_be_positive(data):
    data["environment"]["stiffness_x"]["offset"] = 0
    assert error_of(data).endswith(
        "environment.stiffness_x: offset must be positive (> 0), got offset 0 N/m"
    )


def test_damping_offset_must_not_be_negative(data):
    data["environment"]["damping_x"]["offset"] = -1
    assert "environment.damping_x: offset must not be negative (>= 0), got offset -1" in error_of(
        data
    )


@pytest.mark.parametrize("key", ["stiffness_y", "damping_y"])
def test_sinusoid_must_stay_non_negative(data, key):
    data["environment"][key]["amplitude"] = 1.5 * data["environment"][key]["offset"]
    msg = error_of(data)
    assert f"environment.{key}: the " in msg and "must stay >= 0: need |amplitude| <= offset" in msg


def test_paper_stiffness_touching_zero_is_allowed(paper):
    assert paper.environment.stiffness[1].minimum == 0.0  # k_ey(9 s) = 0, as in the paper


def test_angular_frequency_must_not_be_negative(data):
    data["environment"]["stiffness_y"]["angular_frequency"] = -1
    assert error_of(data).endswith(
        "environment.stiffness_y: angular_frequency must not be negative (>= 0), got -1 rad/s"
    )


# ------------------------------------------------------------------------------------- timing
def test_control_period_must_be_a_whole_multiple_of_the_plant_step(data):
    data["timing"]["control_period"] = q(4.2, "ms")
    assert error_of(data).endswith(
        "timing.control_period: must be a whole multiple (1, 2, ...) of timing.plant_step "
        "(0.5 ms), got 4.2 ms = 8.4 plant steps"
    )


def test_plant_step_longer_than_the_control_period(data):
    data["timing"]["plant_step"] = q(8, "ms")
    assert "got 4 ms = 0.5 plant steps" in error_of(data)


def test_whole_multiple_tolerates_rounding(data):
    data["timing"]["control_period"] = q(0.003, "s")
    data["timing"]["plant_step"] = q(0.001, "s")  # 0.003 / 0.001 = 2.9999999999999996
    assert build(data).timing.substeps == 3


def test_control_period_longer_than_the_run(data):
    data["timing"]["duration"] = q(2, "ms")
    data["path"]["start_time"] = q(0, "s")
    data["path"]["end_time"] = q(1, "ms")
    assert error_of(data).endswith(
        "timing.control_period: must not exceed timing.duration (0.002 s), got 0.004 s"
    )


@pytest.mark.parametrize("end", [0.5, 0.4])
def test_end_time_must_be_after_start_time(data, end):
    data["path"]["end_time"]["value"] = end
    assert error_of(data).endswith(
        f"path.end_time: must be after path.start_time (0.5 s), got {end:g} s"
    )


def test_start_time_must_not_be_negative(data):
    data["path"]["start_time"]["value"] = -0.5
    assert error_of(data).endswith("path.start_time: must not be negative (>= 0), got -0.5 s")


def test_end_time_must_not_be_after_the_run(data):
    data["path"]["end_time"]["value"] = 12
    assert error_of(data).endswith(
        "path.end_time: must not be after the run's end, timing.duration (10 s), got 12 s"
    )


def test_stroke_step_time_must_be_before_the_run_ends(step):
    step["stroke_step"]["time"]["value"] = 3
    assert error_of(step).endswith(
        "stroke_step.time: must be before the run's end, timing.duration (3 s), got 3 s"
    )


# -------------------------------------------------------------------------------------- path
@pytest.mark.parametrize("points", [[], [[6.0, 1.5]]], ids=["none", "one"])
@pytest.mark.parametrize("kind", ["line", "polyline"])
def test_path_needs_two_points(data, points, kind):
    data["path"]["kind"] = kind
    data["path"]["points"]["value"] = points
    assert error_of(data).endswith(
        f"path.points: a path needs at least 2 points, got {len(points)}"
    )


def test_line_has_exactly_two_points(data):
    data["path"]["points"]["value"] = [[6.0, 1.5], [5.0, 0.5], [4.5, 0.0]]
    assert error_of(data).endswith(
        'path.points: a line has exactly 2 points (start, end), got 3; use kind = "polyline"'
    )


def test_path_points_must_differ(data):
    data["path"]["kind"] = "polyline"
    data["path"]["points"]["value"] = [[6.0, 1.5], [5.0, 0.5], [5.0, 0.5]]
    assert error_of(data).endswith(
        "path.points: points 2 and 3 coincide at (5, 0.5) m; a segment needs two different points"
    )


# ------------------------------------------------------------------------- reach of the task
def test_path_point_out_of_reach(data):
    data["path"]["points"]["value"] = [[6.0, 1.5], [12.0, 0.0]]
    msg = error_of(data)
    assert (
        "path.points: the reference path at (12.000, 0.000) m (vertex 2, bucket angle -90 deg)"
        in (msg)
    )
    assert "cannot be reached: " in msg and "outside the boom-arm reach 2.075 .. 7.125 m" in msg


@pytest.mark.parametrize(
    ("point", "joint", "angle", "declared"),
    [
        ((2.0, -3.0), "boom", "-12.33", "[-3, 80]"),
        ((3.0, -2.0), "arm", "-142.35", "[-140, -10]"),
        ((4.0, -4.0), "bucket", "13.73", "[-169, -10]"),
    ],
)
def test_path_point_needs_a_joint_angle_outside_its_range(data, point, joint, angle, declared):
    data["path"]["points"]["value"] = [[6.0, 1.5], list(point)]
    msg = error_of(data)
    assert f"the reference path at ({point[0]:.3f}, {point[1]:.3f}) m (vertex 2" in msg
    assert msg.endswith(
        f"needs {joint} angle {angle} deg, outside the declared range {declared} deg"
    )


def test_segment_is_sampled_between_good_vertices(data, machine):
    a, b = [2.5, 0.5], [5.0, -3.5]
    for x, y in (a, b):  # both vertices alone are fine
        assert scenario_module._reach_problem(machine, x, y, -math.pi / 2) == ""
    data["path"]["points"]["value"] = [a, b]
    msg = error_of(data)
    assert "(segment 1-2, " in msg and "% along" in msg
    assert "needs bucket angle" in msg and "outside the declared range [-169, -10] deg" in msg


def test_path_stroke_outside_the_cylinder(data, monkeypatch):
    """Unreachable with a valid machine (its check keeps strokes in [0, S] over the joint ranges);
    the check is still there, for a geometry the machine check would miss."""

    def stroke(machine, q):
        return np.array([0.6, 0.24, 0.9])

    monkeypatch.setattr(scenario_module.linkage, "stroke", stroke)
    # the vectorised pre-check would pass the real geometry; send every point to the worded check
    monkeypatch.setattr(scenario_module, "_all_reachable", lambda *args: False)
    monkeypatch.setattr(scenario_module, "_REACHABLE", set())  # nor the remembered passes
    assert error_of(data).endswith("needs bucket stroke 900.0 mm, outside [0, 875] mm")


def test_environment_offset_out_of_reach(data):
    data["environment"]["offset"]["value"] = [3.0, 0.0]
    msg = error_of(data)
    assert (
        "path.points: the environment surface (path + environment.offset) at (9.000, 1.500) m"
        in msg
    )


def test_force_loop_penetration_out_of_reach(data):
    data["force"]["desired"]["value"] = [3000, 0]  # F_d / K_e = 3 m
    msg = error_of(data)
    assert "path.points: the force loop's rest position (path + environment.offset + F_d/K_e" in msg
    assert "at (9.000, 1.500) m (vertex 1" in msg


def test_free_space_path_is_checked_without_shifts(data):
    data["environment"] = {"enabled": False}
    data["force"]["desired"]["value"] = [0, -3000]  # no environment: no penetration
    assert build(data).environment.enabled is False


# -------------------------------------------------------------------------------- stroke step
def test_stroke_step_pose_outside_a_joint_range(step):
    step["stroke_step"]["pose"]["value"] = [40.89, -150.0, -92.51]
    assert error_of(step).endswith(
        "stroke_step.pose: arm angle -150.00 deg is outside the declared range [-140, -10] deg "
        "of machine 'paper'"
    )


@pytest.mark.parametrize(("size", "end"), [(1000, "1243.3"), (-300, "-56.7")])
def test_stroke_step_leaves_the_stroke(step, size, end):
    step["stroke_step"]["size"]["value"] = size
    assert error_of(step).endswith(
        f"stroke_step.size: the arm step {size} mm from stroke 243.3 mm ends at {end} mm, "
        "outside [0, 1130] mm"
    )


def test_stroke_step_leaving_the_joint_range(step, monkeypatch):
    """A stroke inside [0, S] whose angle is outside the declared range is also refused."""

    def joint_angle(machine, x_p):
        raise ValueError("arm cylinder stroke 263.3 mm: gives -141.00 deg, outside the range")

    monkeypatch.setattr(scenario_module.linkage, "joint_angle", joint_angle)
    assert "stroke_step.size: the arm step 20 mm from stroke 243.3 mm ends at 263.3 mm: arm" in (
        error_of(step)
    )


def test_stroke_step_size_must_not_be_zero(step):
    step["stroke_step"]["size"]["value"] = 0
    assert "stroke_step.size: must not be zero" in error_of(step)


def test_stroke_step_retracting(step):
    step["stroke_step"]["size"]["value"] = -20
    assert build(step).stroke_step.size == pytest.approx(-0.02, rel=1e-15)


# ------------------------------------------------------------------------------------ machine
def test_unknown_machine(data):
    data["machine"] = "cat-320"
    msg = error_of(data)
    assert (
        "machine: 'cat-320' is not a built-in machine (medium-20t, mini-5t, paper) nor a file"
        in msg
    )


def test_missing_machine_file(data):
    data["machine"] = "nowhere/m.toml"
    assert "machine: machine file " in error_of(data) and "no such file" in error_of(data)


def test_invalid_machine_file_message_is_passed_through(data, tmp_path):
    text = MACHINE_TOML.read_text("utf-8").replace("value = 1200, unit", "value = -1200, unit", 1)
    (tmp_path / "bad.toml").write_text(text, encoding="utf-8")
    data["machine"] = "bad.toml"
    with pytest.raises(ScenarioError) as info:
        Scenario.from_dict(data, origin=ORIGIN, folder=tmp_path)
    msg = _one_line(str(info.value), ORIGIN)
    assert msg.endswith(
        f"machine: {tmp_path / 'bad.toml'}: boom.mass: must be positive (> 0), got -1200 kg"
    )


def test_machine_file_not_toml(data, tmp_path):
    (tmp_path / "bad.toml").write_text("[boom", encoding="utf-8")
    data["machine"] = "bad.toml"
    with pytest.raises(ScenarioError) as info:
        Scenario.from_dict(data, origin=ORIGIN, folder=tmp_path)
    msg = _one_line(str(info.value), ORIGIN)
    assert f"machine: machine file {tmp_path / 'bad.toml'}: not valid TOML" in msg


def test_machine_overrides(data):
    data["machine_overrides"] = {"boom": {"mass": q(1.3, "t")}, "arm": {"linkage": {}}}
    s = build(data)
    assert s.machine.link_mass[0] == 1300.0
    assert s.machine.sources["boom.mass"] == "set by the scenario's machine_overrides.boom.mass"


def test_machine_override_of_an_unknown_key(data):
    data["machine_overrides"] = {"boom": {"colour": q(1, "-")}}
    assert "machine_overrides.boom.colour: not a table or value of machine file" in error_of(data)


def test_machine_override_invalid_value_is_a_machine_error(data):
    data["machine_overrides"] = {"arm": {"rod_diameter": q(120, "mm")}}
    assert error_of(data).endswith(
        "arm.rod_diameter: must be smaller than head_diameter (116 mm), got 120 mm"
    )


# ---------------------------------------------------------------------------- scoring windows
def _todays_rule(s: Scenario):
    """The windows every run was scored on before [scoring] existed (the rule, written out)."""
    start, end, duration = s.path.start_time, s.path.end_time, s.timing.duration
    return Windows(
        tracking=(start + 0.5, min(end, duration)),
        force=(2.0, min(8.0, duration)),
        after_motion=(min(end, duration), duration),
    )


@pytest.mark.parametrize("name", BUILTINS)
def test_default_windows_are_todays_for_every_builtin(name):
    s = load_scenario(name)
    assert "scoring" not in _DATA[name]  # the built-ins take the defaults
    if s.path.kind is PathKind.STROKE_STEP:
        assert s.scoring is None  # a step is scored on no window
    else:
        assert s.scoring == _todays_rule(s)
    assert windows_for(s) == s.scoring


def test_default_windows_of_the_paper_are_the_fixed_windows(paper):
    assert paper.scoring == Windows((1.0, 8.5), (2.0, 8.0), (8.5, 10.0)) == FULL_WINDOWS


def test_default_windows_follow_the_timing(paper):
    s = paper.replace(timing__duration=6.0, path__end_time=5.0)
    assert s.scoring == Windows((1.0, 5.0), (2.0, 6.0), (5.0, 6.0))


def test_scoring_section_sets_windows_and_leaves_the_rest_by_the_rule(data):
    data["scoring"] = {"force": q([3000, 7000], "ms"), "tracking": q([1.5, 8], "s", source="x")}
    s = build(data)
    assert s.scoring == Windows(tracking=(1.5, 8.0), force=(3.0, 7.0), after_motion=(8.5, 10.0))
    assert s.sources["scoring.tracking"] == "x"
    data["scoring"] = {}
    assert build(data).scoring == FULL_WINDOWS


def test_a_window_may_span_the_whole_run(data):
    data["scoring"] = {"after_motion": q([0, 10], "s")}
    assert build(data).scoring.after_motion == (0.0, 10.0)


@pytest.mark.parametrize(
    ("scoring", "expected"),
    [
        ({"force": q([7, 3], "s")}, "scoring.force: start must be before end, got [7, 3] s"),
        ({"force": q([3, 3], "s")}, "scoring.force: start must be before end, got [3, 3] s"),
        (
            {"tracking": q([1, 12000], "ms")},
            "scoring.tracking: must lie within the run, [0, timing.duration] = [0, 10] s, got "
            "[1, 12000] ms",
        ),
        (
            {"after_motion": q([-1, 10], "s")},
            "scoring.after_motion: must not be negative (>= 0), got [-1, 10] s (start)",
        ),
        ({"force": q([2, math.inf], "s")}, "scoring.force: value (end) must be finite, got inf"),
        ({"force": q([math.nan, 8], "s")}, "scoring.force: value (start) must be finite, got nan"),
        (
            {"force": q([2, 5, 8], "s")},
            "scoring.force: value must be a list of 2 numbers (start, end), got 3: [2, 5, 8]",
        ),
        (
            {"force": q(2, "s")},
            "scoring.force: value must be a list of 2 numbers (start, end), got 2",
        ),
        ({"force": [2, 8]}, 'scoring.force: must be a table { value = ..., unit = "..." }'),
        (
            {"force": q([2, 8], "Hz")},
            "scoring.force: unit 'Hz' is an inverse time; a time is expected",
        ),
        (
            {"contour": q([1, 8], "s")},
            "scoring.contour: unknown key; allowed: after_motion, force, tracking",
        ),
    ],
    ids=[
        "reversed",
        "empty",
        "after-the-run",
        "negative",
        "infinite",
        "nan",
        "three-numbers",
        "a-number",
        "not-a-quantity",
        "unit",
        "unknown-window",
    ],
)
def test_bad_scoring_window(data, scoring, expected):
    data["scoring"] = scoring
    assert expected in error_of(data)


def test_scoring_must_be_a_table(data):
    data["scoring"] = 3
    assert error_of(data).endswith("scoring: must be a table [scoring], got 3")


def test_scoring_is_refused_with_a_stroke_step(step):
    step["scoring"] = {"force": q([1, 2], "s")}
    assert error_of(step).endswith(
        'scoring: not used with path.kind = "stroke-step" (a step is scored by its settling '
        "times and overshoot, on no window); remove the [scoring] table"
    )
    step["scoring"] = {}
    assert "scoring: not used with" in error_of(step)


def test_a_shorter_run_must_still_hold_the_given_windows(paper):
    s = paper.with_value("scoring.force", [2, 8])
    with pytest.raises(ScenarioError) as info:
        s.replace(timing__duration=6.0, path__end_time=5.0)
    assert "scoring.force: must lie within the run, [0, timing.duration] = [0, 6] s" in (
        _one_line(str(info.value), None)
    )


def test_with_value_adds_a_scoring_window_in_seconds(paper):
    s = paper.with_value("scoring.force", [3, 7])
    assert s.scoring == Windows(tracking=(1.0, 8.5), force=(3.0, 7.0), after_motion=(8.5, 10.0))
    assert s.sources["scoring.force"] == "set by Scenario.with_value (was the default [2, 8] s)"
    assert paper.scoring == FULL_WINDOWS  # unchanged
    again = Scenario.from_dict(tomllib.loads(s.source), folder=FOLDER)
    assert again.scoring == s.scoring
    # once in the file, the window is a quantity like any other: its unit can change
    t = s.with_value("scoring.force", (2.5, 7.5)).with_value("scoring.tracking", np.array([1, 8]))
    assert t.scoring == Windows(tracking=(1.0, 8.0), force=(2.5, 7.5), after_motion=(8.5, 10.0))
    assert t.with_value("scoring.force.unit", "ms").scoring.force == (0.0025, 0.0075)


def test_with_value_of_a_scoring_window_is_validated(paper):
    with pytest.raises(ScenarioError) as info:
        paper.with_value("scoring.tracking", [9, 12])
    assert _one_line(str(info.value), None) == (
        "scenario 'paper-levelling' (with scoring.tracking = [9, 12]): scoring.tracking: must lie "
        "within the run, [0, timing.duration] = [0, 10] s, got [9, 12] s"
    )
    with pytest.raises(ScenarioError) as info:
        load_scenario("step-arm").with_value("scoring.force", [1, 2])
    assert "scoring: not used with path.kind" in _one_line(str(info.value), None)
    with pytest.raises(ScenarioError) as info:
        paper.with_value("scoring.contour", [1, 2])
    assert "scoring.contour: unknown key; keys of the file: name," in str(info.value)


def test_replace_scoring_in_si_and_back_to_the_defaults(paper):
    s = paper.replace(scoring__force=(3.0, 7.0))
    assert s.scoring.force == (3.0, 7.0) and s.scoring.tracking == (1.0, 8.5)
    assert tomllib.loads(s.source)["scoring"]["force"]["value"] == [3.0, 7.0]
    s = paper.replace(scoring=Windows((1.5, 8.0), (2.5, 7.5), (8.0, 9.5)))
    assert s.scoring == Windows((1.5, 8.0), (2.5, 7.5), (8.0, 9.5))
    back = s.replace(scoring=None)
    assert back.scoring == FULL_WINDOWS and "scoring" not in tomllib.loads(back.source)


# ---------------------------------------------------------------------------------- with_value
def test_with_value_sets_a_quantity_in_the_files_unit(paper):
    s = paper.with_value("controller.contour.weights", [0.4, 0.6])
    np.testing.assert_array_equal(s.controller.contour.weights, [0.4, 0.6])
    np.testing.assert_array_equal(paper.controller.contour.weights, [0.2, 0.3])  # unchanged
    s = paper.with_value("timing.control_period", 2)  # the file gives ms
    assert s.timing.control_period == 0.002 and s.timing.substeps == 4


def test_with_value_sets_a_sinusoid_part_a_switch_and_a_unit(paper):
    s = paper.with_value("environment.stiffness_y.amplitude", 500)
    assert s.environment.stiffness[1] == Sinusoid(1000.0, 500.0, W)
    s = paper.with_value("controller.servo.kind", ServoKind.PI)
    assert s.controller.servo.kind is ServoKind.PI
    s = paper.with_value("controller.contour.enabled", False)
    assert not s.controller.contour.enabled
    s = paper.with_value("controller.impedance.mass.unit", "t")
    np.testing.assert_array_equal(s.controller.impedance.mass, [10000.0, 10000.0])


def test_with_value_of_a_machine_value(paper):
    s = paper.with_value("machine.boom.mass", 1300)
    assert s.machine.link_mass[0] == 1300.0 and paper.machine.link_mass[0] == 1200.0
    s = s.with_value("machine.boom.linkage.pin_b", 1640)  # the machine file gives mm
    assert s.machine.triangle_pin_b[0] == pytest.approx(1.64, rel=1e-15)
    s = s.with_value("machine.hydraulics.supply_pressure", 200)  # bar
    assert s.machine.supply_pressure == 20e6
    assert s.machine.link_mass[0] == 1300.0  # the earlier edit is kept


def test_with_value_source_reproduces_the_copy(paper):
    s = (
        paper.with_value("machine.boom.mass", 1300)
        .with_value("environment.stiffness_y.amplitude", 500)
        .with_value("controller.servo.kind", "pi")
    )
    assert s.source.startswith(
        f"# Scenario read from {FOLDER / 'paper-levelling.toml'}, then changed in code:\n"
        "#   with machine.boom.mass = 1300\n"
        "#   with environment.stiffness_y.amplitude = 500\n"
        "#   with controller.servo.kind = 'pi'\n"
    )
    again = Scenario.from_dict(tomllib.loads(s.source), folder=FOLDER)
    assert again.machine.link_mass[0] == 1300.0
    assert again.environment.stiffness == s.environment.stiffness
    assert again.controller.servo.kind is ServoKind.PI
    # the reason of a changed value says what it was
    assert s.sources["environment.stiffness_y"] == "set by Scenario.with_value (amplitude was 1000)"
    # an unchanged value keeps its reason: the gains excavsim tune designed
    assert s.sources["controller.servo.proportional_gain"].startswith("[A] excavsim tune")


def test_with_value_unknown_key(paper):
    with pytest.raises(ScenarioError) as info:
        paper.with_value("controller.contour.weight", [0.4, 0.6])
    assert _one_line(str(info.value), "scenario 'paper-levelling' (with_value)").endswith(
        "controller.contour.weight: unknown key; keys of controller.contour: enabled, weights"
    )


def test_with_value_unknown_top_level_key(paper):
    with pytest.raises(ScenarioError) as info:
        paper.with_value("stroke_step.size", 20)
    assert "stroke_step.size: unknown key; keys of the file: name, description, machine" in (
        _one_line(str(info.value), "scenario 'paper-levelling' (with_value)")
    )


def test_with_value_on_a_table(paper):
    with pytest.raises(ScenarioError) as info:
        paper.with_value("environment.stiffness_y", 500)
    assert _one_line(str(info.value), None).endswith(
        "environment.stiffness_y: is a table; set one of its keys: offset, amplitude, "
        "angular_frequency, unit, source"
    )


def test_with_value_unknown_machine_key(paper):
    with pytest.raises(ScenarioError) as info:
        paper.with_value("machine.boom.weight", 1300)
    msg = _one_line(str(info.value), "scenario 'paper-levelling' (with_value)")
    assert "machine.boom.weight: unknown key; keys of machine.boom: link_length, mass" in msg


def test_with_value_machine_table_is_not_a_value(paper):
    with pytest.raises(ScenarioError) as info:
        paper.with_value("machine.boom.linkage", 1)
    assert "machine.boom.linkage: not a value of machine file" in _one_line(str(info.value), None)


def test_with_value_invalid_value_is_validated_like_a_file(paper):
    with pytest.raises(ScenarioError) as info:
        paper.with_value("timing.duration", -1)
    assert _one_line(str(info.value), None) == (
        "scenario 'paper-levelling' (with timing.duration = -1): timing.duration: must be "
        "positive (> 0), got -1 s"
    )
    with pytest.raises(ScenarioError) as info:
        paper.with_value("machine.boom.mass", 0)
    assert "machine: " in str(info.value) and "boom.mass: must be positive (> 0)" in str(info.value)


def test_with_value_key_must_be_text(paper):
    with pytest.raises(ScenarioError) as info:
        paper.with_value("", 1)
    assert "the key must be a dotted text" in _one_line(str(info.value), None)


# ------------------------------------------------------------------------------------ replace
def test_replace_contour_disabled_and_pi(paper):
    s = paper.replace(controller__contour__enabled=False, controller__servo__kind=ServoKind.PI)
    assert not s.controller.contour.enabled and s.controller.servo.kind is ServoKind.PI
    assert paper.controller.contour.enabled and paper.controller.servo.kind is ServoKind.NPI
    again = Scenario.from_dict(tomllib.loads(s.source), folder=FOLDER)
    assert not again.controller.contour.enabled and again.controller.servo.kind is ServoKind.PI


def test_replace_values_are_si(paper):
    s = paper.replace(
        timing__duration=9.0,
        path__orientation=-1.5,
        desired_force=[-1.0, -2.0],
        controller__contour=ContourSpec(True, np.array([0.5, 0.5])),
        environment__stiffness=(Sinusoid(2000.0), Sinusoid(2000.0, 500.0, 1.0)),
    )
    assert s.timing.duration == 9.0 and s.path.orientation == -1.5
    np.testing.assert_array_equal(s.desired_force, [-1.0, -2.0])
    np.testing.assert_array_equal(s.controller.contour.weights, [0.5, 0.5])
    assert s.environment.stiffness[1] == Sinusoid(2000.0, 500.0, 1.0)
    assert s.environment.damping == paper.environment.damping
    assert s.sources["timing.duration"] == "set by Scenario.replace (was 10 s)"


def test_replace_stroke_step(paper):
    step = load_scenario("step-arm")
    s = step.replace(stroke_step__joint=0, stroke_step__size=-0.01)
    assert (s.stroke_step.joint, s.stroke_step.size) == (0, -0.01)


def test_replace_is_validated_like_a_file(paper):
    with pytest.raises(ScenarioError) as info:
        paper.replace(path__end_time=11.0)
    assert _one_line(str(info.value), None).endswith(
        "path.end_time: must not be after the run's end, timing.duration (10 s), got 11 s"
    )
    with pytest.raises(ScenarioError) as info:
        paper.replace(controller__impedance__mass=[10.0, 10.0, 10.0])
    assert "ImpedanceSpec.mass: must have shape (2,), got shape (3,)" in str(info.value)


@pytest.mark.parametrize("name", BUILTINS)
@pytest.mark.parametrize(
    "field",
    ["timing", "path", "stroke_step", "environment", "desired_force", "controller", "scoring"],
)
def test_replace_with_the_same_value_gives_the_same_scenario(name, field):
    """Every field can be written back to the file: replacing it by itself changes nothing."""
    s = load_scenario(name)
    again = s.replace(**{field: getattr(s, field)})
    fields = ("timing", "path", "stroke_step", "environment", "desired_force", "controller")
    for f in (*fields, "scoring"):
        _assert_same(getattr(again, f), getattr(s, f), f)


def _assert_same(a, b, where):
    if dataclasses.is_dataclass(a) and not isinstance(a, Sinusoid):
        for f in dataclasses.fields(a):
            _assert_same(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, np.ndarray):
        np.testing.assert_allclose(a, b, rtol=1e-15, err_msg=where)
    else:
        assert a == b, where


def test_replace_unknown_field(paper):
    with pytest.raises(ScenarioError) as info:
        paper.replace(controller__servo__gain=1.0)
    assert _one_line(str(info.value), "scenario 'paper-levelling' (replace)").endswith(
        "controller__servo__gain: unknown field; fields: kind, proportional_gain, integral_gain, "
        "feedforward_gain, leak_constant, pressure_feedback_gain, pressure_feedback_cutoff, design"
    )


def test_replace_given_twice(paper):
    with pytest.raises(ScenarioError) as info:
        paper.replace(controller__contour__enabled=False, controller__contour=None)
    assert "controller__contour: given twice" in str(info.value)


def test_replace_machine_by_name_only(paper, machine):
    assert paper.replace(machine="paper").machine.link_mass[0] == 1200.0
    with pytest.raises(ScenarioError) as info:
        paper.replace(machine=machine)
    assert "machine: give a machine name or file path" in _one_line(str(info.value), None)


# ------------------------------------------------------------------------------- TOML writing
@pytest.mark.parametrize("name", BUILTINS)
def test_rendered_text_parses_back_to_the_same_file(name):
    data = _DATA[name]
    assert tomllib.loads(scenario_module._render_toml(data)) == data


_scalars = (
    st.booleans()
    | st.integers(-(2**63), 2**63 - 1)
    | st.floats(allow_nan=False)
    | st.text(max_size=8)
)
_values = st.recursive(
    _scalars,
    lambda inner: (
        st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=5), inner, max_size=3)
    ),
    max_leaves=8,
)


@settings(max_examples=60, deadline=None)
@given(st.dictionaries(st.text(min_size=1, max_size=6), _values, max_size=4))
def test_rendered_text_parses_back_for_any_table(data):
    assert tomllib.loads(scenario_module._render_toml(data)) == data


def test_source_of_a_dict_is_rendered_when_asked_and_reads_back(data):
    s = Scenario.from_dict(copy.deepcopy(data), folder=FOLDER)
    assert s._source_text is None  # nothing rendered until asked
    text = s.source
    assert s.source is text  # rendered once
    again = Scenario.from_dict(tomllib.loads(text), folder=FOLDER)
    assert again.source == text
    assert again.timing == s.timing and repr(again.controller) == repr(s.controller)
    np.testing.assert_array_equal(again.path.points, s.path.points)


def test_reach_samples_and_their_labels_line_up():
    points = np.array([[1.0, -1.0], [1.0 + 0.26, -1.0], [1.3, -0.9]])
    samples = scenario_module._samples(points)
    labels = scenario_module._sample_labels(points)
    assert len(samples) == len(labels)
    np.testing.assert_array_equal(samples[:3], points)
    assert labels[:3] == ["vertex 1", "vertex 2", "vertex 3"]
    k = labels.index("segment 1-2, 50 % along")
    np.testing.assert_allclose(samples[k], [1.13, -1.0], atol=1e-15)
    # every sample lies on its segment, spaced at most _SAMPLE_SPACING apart
    seg = samples[3 : 3 + sum(lab.startswith("segment 1-2") for lab in labels)]
    assert np.all(np.diff(seg[:, 0]) <= scenario_module._SAMPLE_SPACING + 1e-15)


def test_reach_check_remembers_only_passing_geometries(data):
    Scenario.from_dict(copy.deepcopy(data), folder=FOLDER)  # passes, remembered
    # the same path and geometry with a narrower boom range: checked again, and refused
    data.setdefault("machine_overrides", {})["boom"] = {
        "joint_max": {"value": 35.0, "unit": "deg", "source": "test"}
    }
    for _ in range(2):
        with pytest.raises(ScenarioError, match="path.points"):
            Scenario.from_dict(copy.deepcopy(data), folder=FOLDER)
