"""The target impedance follows the ground (``[controller.impedance] reference_stiffness``).

M, B and eta given for one ground are fitted to another so that the force loop's polynomial
keeps its roots (M and B scaled by the stiffness's ratio, eta kept, when the ground's damping
scales with it); where no fit exists, M and B scale by the larger of the stiffness's and the
damping's ratios; where the ground vanishes at some time, only up (docs/parts/controllers.md,
"The impedance on other grounds")."""

from __future__ import annotations

import numpy as np
import pytest

import excavsim
from excavsim.analysis import force_loop
from excavsim.analysis.scoring import machine_force_error_percent
from excavsim.config.scenario import ScenarioError
from excavsim.control.impedance import (
    ground_scaled,
    ideal_tracking_polynomial,
    matched_to_ground,
)


@pytest.mark.parametrize("factor", [1 / 3, 3.0, 10.0])
def test_scaling_keeps_the_force_loops_roots(factor):
    """Every coefficient of M s^3 + (B + B_e) s^2 + (K_e + r B_e) s + r K_e scales by the same
    factor when M, B, K_e and B_e do: the roots are the same (an analytic identity)."""
    mass, damping, ke, be = np.array([10.0]), np.array([300.0]), 1000.0, 100.0
    m2, b2 = ground_scaled(mass, damping, ke, ke * factor)
    before = np.roots(ideal_tracking_polynomial(mass[0], damping[0], 0.2, 0.004, ke, be))
    after = np.roots(ideal_tracking_polynomial(m2[0], b2[0], 0.2, 0.004, ke * factor, be * factor))
    np.testing.assert_allclose(np.sort_complex(after), np.sort_complex(before), rtol=1e-9)
    np.testing.assert_allclose([m2[0], b2[0]], [10.0 * factor, 300.0 * factor], rtol=1e-15)


def test_on_its_own_ground_the_files_values_are_used_exactly():
    for name in (
        "paper-levelling",
        "paper-levelling-wellposed",
        "realistic-levelling",
        "hydraulic-levelling",
    ):
        s = excavsim.load_scenario(name)
        assert s.controller.impedance.reference_stiffness is not None
        mass, damping, _ = force_loop.impedance_for_ground(s)
        assert np.array_equal(mass, s.controller.impedance.mass)
        assert np.array_equal(damping, s.controller.impedance.damping)


def test_a_ground_with_the_references_damping_ratio_scales_m_and_b_keeping_eta():
    s = excavsim.load_scenario("paper-levelling-wellposed")
    for name, f in (("x", 3.0), ("y", 5.0)):
        s = s.with_value(f"environment.stiffness_{name}.offset", 1000.0 * f)
        s = s.with_value(f"environment.damping_{name}.offset", 100.0 * f)
    s = s.with_value("environment.stiffness_y.amplitude", 2500.0)
    s = s.with_value("environment.damping_y.amplitude", 250.0)
    mass, damping, eta = force_loop.impedance_for_ground(s)
    np.testing.assert_allclose(mass, [30.0, 50.0], rtol=1e-15)
    np.testing.assert_allclose(damping, [900.0, 1500.0], rtol=1e-15)
    np.testing.assert_array_equal(eta, [0.2, 0.2])


@pytest.mark.parametrize("ke, be", [(3000.0, 100.0), (1e4, 100.0), (5000.0, 300.0), (2e5, 100.0)])
def test_a_ground_stiffened_with_its_damping_kept_keeps_the_loops_roots(ke, be):
    """M, B and eta are fitted so that the ideal-tracking polynomial on the run's ground has
    the reference ground's roots (an analytic identity); fixed eta would leave the loop the
    damping eta B_e / delta of the reference ground only."""
    period = 0.004
    found = matched_to_ground(10.0, 300.0, 0.2, period, 1000.0, 100.0, ke, be)
    assert found is not None
    m, b, eta = found
    assert m > 0 and b > 0 and 0 < eta < 0.2
    before = np.roots(ideal_tracking_polynomial(10.0, 300.0, 0.2, period, 1000.0, 100.0))
    after = np.roots(ideal_tracking_polynomial(m, b, eta, period, ke, be))
    np.testing.assert_allclose(np.sort_complex(after), np.sort_complex(before), rtol=1e-9)


def test_no_fit_for_a_ground_far_more_damped_than_stiff():
    """B_e / K_e at or above c1 / c0 of the reference (0.12 s here): no positive M keeps c0 and
    c1; the ratio rule is used instead."""
    assert matched_to_ground(10.0, 300.0, 0.2, 0.004, 1000.0, 100.0, 1000.0 / 3, 100.0) is None
    assert matched_to_ground(10.0, 300.0, 0.2, 0.004, 1000.0, 100.0, 1000.0, 120.0) is None
    assert matched_to_ground(10.0, 300.0, 0.2, 0.004, 1000.0, 100.0, 0.0, 100.0) is None


def test_a_stiffer_ground_is_fitted_per_axis_by_its_own_mean_ground():
    s = excavsim.load_scenario("paper-levelling-wellposed")
    s = s.with_value("environment.stiffness_x.offset", 3000.0)
    s = s.with_value("environment.stiffness_y.offset", 5000.0)
    mass, damping, eta = force_loop.impedance_for_ground(s)
    for axis, ke in enumerate((3000.0, 5000.0)):
        want = matched_to_ground(10.0, 300.0, 0.2, 0.004, 1000.0, 100.0, ke, 100.0)
        assert (mass[axis], damping[axis], eta[axis]) == want


def test_a_machine_on_a_ground_stiffened_with_its_damping_kept_holds_the_force():
    """paper-levelling-wellposed with K_e x 3, B_e as it is: with M and B x 3 and eta kept the
    force loop oscillates (y RMS 394 % of F_d); fitted, inside 10 % / 20 %."""
    s = excavsim.load_scenario("paper-levelling-wellposed")
    s = s.with_value("environment.stiffness_x.offset", 3000.0)
    s = s.with_value("environment.stiffness_y.offset", 3000.0)
    s = s.with_value("environment.stiffness_y.amplitude", 1500.0)
    _assert_on_target(s)


def test_a_softer_ground_scales_the_impedance_down():
    s = excavsim.load_scenario("paper-levelling-wellposed")
    s = s.with_value("environment.stiffness_x.offset", 300.0)
    s = s.with_value("environment.damping_x.offset", 30.0)
    mass, damping, _ = force_loop.impedance_for_ground(s)
    np.testing.assert_allclose(mass, [3.0, 10.0], rtol=1e-15)
    np.testing.assert_allclose(damping, [90.0, 300.0], rtol=1e-15)


def test_a_softer_ground_with_its_damping_kept_scales_by_the_damping():
    """K_e / 3 with B_e kept: the damping's ratio (1) is the larger, so M and B stay; scaled by
    the stiffness alone the loop's gain B_e / M would triple (measured: x RMS 1330 % on
    realistic-levelling). With B_e / 3 as well both ratios are 1/3."""
    s = excavsim.load_scenario("realistic-levelling")
    soft = s.with_value("environment.stiffness_x.offset", 2e5 / 3)
    mass, damping, _ = force_loop.impedance_for_ground(soft)
    np.testing.assert_array_equal(mass, s.controller.impedance.mass)
    np.testing.assert_array_equal(damping, s.controller.impedance.damping)
    soft = soft.with_value("environment.damping_x.offset", 2e4 / 3)
    mass, _, _ = force_loop.impedance_for_ground(soft)
    np.testing.assert_allclose(mass, [2000.0 / 3, 2000.0], rtol=1e-15)
    stiffer_damping = s.with_value("environment.damping_y.offset", 6e4)
    mass, _, _ = force_loop.impedance_for_ground(stiffer_damping)
    np.testing.assert_allclose(mass, [2000.0, 6000.0], rtol=1e-15)


def test_a_reference_damping_needs_a_reference_stiffness():
    s = excavsim.load_scenario("realistic-levelling")
    with pytest.raises(ScenarioError, match="reference_damping") as info:
        s.replace(controller__impedance__reference_stiffness=None)
    assert "\n" not in str(info.value)


def test_where_the_ground_vanishes_a_softer_one_keeps_the_given_impedance():
    """paper-levelling's k_ey = 1000 (1 + sin) N/m reaches 0: its y axis is scaled only up; its
    x axis (1000 N/m throughout) follows the ground both ways."""
    s = excavsim.load_scenario("paper-levelling")
    assert force_loop.least_stiffness(s, 1) == 0.0 < force_loop.least_stiffness(s, 0)
    s = s.with_value("environment.stiffness_x.offset", 500.0)
    s = s.with_value("environment.stiffness_y.amplitude", 500.0)
    s = s.with_value("environment.stiffness_y.offset", 500.0)
    for name in "xy":
        s = s.with_value(f"environment.damping_{name}.amplitude", 50.0 if name == "y" else 0.0)
        s = s.with_value(f"environment.damping_{name}.offset", 50.0)
    mass, damping, _ = force_loop.impedance_for_ground(s)
    np.testing.assert_allclose(mass, [5.0, 10.0], rtol=1e-15)
    np.testing.assert_allclose(damping, [150.0, 300.0], rtol=1e-15)
    s = s.with_value("environment.stiffness_y.offset", 3000.0)  # no longer vanishing: fitted
    mass, _, _ = force_loop.impedance_for_ground(s)
    want = matched_to_ground(10.0, 300.0, 0.2, 0.004, 1000.0, 100.0, 3000.0, 50.0)
    assert want is not None
    np.testing.assert_allclose(mass, [5.0, want[0]], rtol=1e-15)


def test_a_ground_thirty_times_softer_keeps_the_machines_force_on_target():
    """Measured on realistic-levelling: with M and B fixed a ground 30x softer (K_e 6.7e3 N/m,
    the rest penetration 15 and 30 cm) leaves the machine's force off F_d (x RMS 52 %, y 33 %);
    scaled it stays inside 10 % mean / 20 % RMS."""
    _assert_on_target(_ground_scaled(excavsim.load_scenario("realistic-levelling"), 1 / 30))


def test_without_a_reference_the_impedance_is_as_given():
    s = excavsim.load_scenario("hydraulic-levelling")
    s = s.replace(
        controller__impedance__reference_stiffness=None,
        controller__impedance__reference_damping=None,
    )
    s3 = s.with_value("environment.stiffness_x.offset", 3000.0)
    mass, _, _ = force_loop.impedance_for_ground(s3)
    assert np.array_equal(mass, s.controller.impedance.mass)


@pytest.mark.parametrize("factor", [1 / 3, 3.0])
def test_the_hydraulic_architecture_scales_both_ways(factor):
    """Mode A's admittance follows the ground as the paper architecture's impedance does."""
    s = excavsim.load_scenario("hydraulic-levelling")
    ref = np.asarray(s.controller.impedance.reference_stiffness)
    s = s.with_value("environment.stiffness_x.offset", factor * ref[0])
    s = s.with_value("environment.damping_x.offset", factor * s.environment.damping[0].offset)
    mass, damping, _ = force_loop.impedance_for_ground(s)
    imp = s.controller.impedance
    np.testing.assert_allclose(mass, [imp.mass[0] * factor, imp.mass[1]], rtol=1e-15)
    np.testing.assert_allclose(damping, [imp.damping[0] * factor, imp.damping[1]], rtol=1e-15)


@pytest.mark.parametrize("value", [0.0, -1000.0])
def test_a_reference_stiffness_must_be_positive(value):
    s = excavsim.load_scenario("paper-levelling-wellposed")
    with pytest.raises(ScenarioError, match="reference_stiffness") as info:
        s.with_value("controller.impedance.reference_stiffness", [value, 1000.0])
    assert "\n" not in str(info.value)


def test_a_ground_three_times_stiffer_keeps_the_machines_force_on_target():
    """Measured: with M and B fixed, this ground (K_e and B_e x 3) stops the run at 6.8 s on
    relief pressure; scaled, the machine's force stays inside 10 % mean / 20 % RMS of F_d."""
    _assert_on_target(_ground_scaled(excavsim.load_scenario("paper-levelling-wellposed"), 3.0))


def _ground_scaled(s, factor: float):
    """``s`` on its ground with K_e and B_e (offsets and amplitudes) times ``factor``, set in an
    order that keeps every step valid (|amplitude| <= offset)."""
    env = s.environment
    for axis, name in enumerate("xy"):
        for law, what in ((env.stiffness[axis], "stiffness"), (env.damping[axis], "damping")):
            parts = [("offset", law.offset), ("amplitude", law.amplitude)]
            for part, value in parts if factor >= 1.0 else parts[::-1]:
                s = s.with_value(f"environment.{what}_{name}.{part}", value * factor)
    return s


def _assert_on_target(s) -> None:
    """The run completes with the machine's force inside 10 % mean / 20 % RMS of |F_d|."""
    r = excavsim.simulate(s)
    assert r.ok, r.stop
    inside = machine_force_error_percent(r, s.scoring.force)
    for axis in "xy":
        mean, rms = inside[axis]
        assert abs(mean) <= 10.0 and rms <= 20.0, (axis, inside)
