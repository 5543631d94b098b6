"""Contact models: the paper's spring-damper (Eq. 24) values, its sinusoidal coefficients,
unilateral clipping, the ContactModel protocol and the numba-compiled law."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from excavsim.model.environment import (
    ContactModel,
    FreeSpace,
    Sinusoid,
    SpringDamper,
    SpringDamperCoefficients,
)

W_PAPER = math.pi / 6.0  # [rad/s] the paper's y-axis variation, sin(pi t / 6)
# Paper Section 4 / docs/basis.md §6.2: k_ex = 1000 N/m, b_ex = 100 N s/m,
# k_ey = 1000 + 1000 sin(pi t / 6) N/m, b_ey = 100 + 100 sin(pi t / 6) N s/m.
PAPER = SpringDamper(
    stiffness=(Sinusoid.constant(1000.0), Sinusoid(1000.0, 1000.0, W_PAPER)),
    damping=(Sinusoid.constant(100.0), Sinusoid(100.0, 100.0, W_PAPER)),
)

planar = st.lists(st.floats(-10.0, 10.0), min_size=2, max_size=2).map(np.array)


def test_sinusoid_values():
    s = Sinusoid(1000.0, 1000.0, W_PAPER)
    assert s(0.0) == 1000.0
    assert s(3.0) == pytest.approx(2000.0)  # sin(pi/2)
    assert s(9.0) == pytest.approx(0.0, abs=1e-9)  # the paper's k_ey vanishes at t = 9 s
    assert s.minimum == 0.0
    c = Sinusoid.constant(42.0)
    assert all(c(t) == 42.0 for t in (0.0, 1.7, 1e4))
    np.testing.assert_array_equal(s.as_array(), [1000.0, 1000.0, W_PAPER])
    with pytest.raises(ValueError, match="finite"):
        Sinusoid(math.nan)


def test_paper_force_values():
    """Hand-computed Eq. (24) at t = 3 s: k = (1000, 2000) N/m, b = (100, 200) N s/m."""
    x, xdot = np.array([4.995, 0.99]), np.array([0.2, -0.2])
    x_env, xdot_env = np.array([5.0, 1.0]), np.array([0.05, -0.1])
    f = PAPER.force(3.0, x, xdot, x_env, xdot_env)
    expected = [1000.0 * -0.005 + 100.0 * 0.15, 2000.0 * -0.01 + 200.0 * -0.1]  # (10, -40) N
    np.testing.assert_allclose(f, expected, rtol=1e-10)
    np.testing.assert_allclose(PAPER.stiffness_at(3.0), [1000.0, 2000.0])
    np.testing.assert_allclose(PAPER.damping_at(3.0), [100.0, 200.0])


def test_steady_penetration_gives_the_desired_force():
    """docs/basis.md §6.1: at rest at X = X_e + F_d / K_e the tip presses with F_d = (-5, -10) N."""
    f_d = np.array([-5.0, -10.0])
    x_env = np.array([5.0, 0.8])
    for t in (0.0, 1.0, 2.0):  # stiffness in y varies: the penetration follows it
        x = x_env + f_d / PAPER.stiffness_at(t)
        np.testing.assert_allclose(
            PAPER.force(t, x, np.zeros(2), x_env, np.zeros(2)), f_d, rtol=1e-12
        )


@given(st.floats(0.0, 20.0), planar, planar, planar, planar)
def test_unilateral_clips_each_axis_to_pushing(t, x, xdot, x_env, xdot_env):
    bilateral = PAPER.force(t, x, xdot, x_env, xdot_env)
    unilateral = SpringDamper(PAPER.stiffness, PAPER.damping, unilateral=True)
    np.testing.assert_array_equal(
        unilateral.force(t, x, xdot, x_env, xdot_env), np.minimum(bilateral, 0.0)
    )


def test_unilateral_releases_a_tip_above_the_surface():
    contact = SpringDamper.constant([2e5, 2e5], [2e4, 2e4], unilateral=True)
    above = contact.force(
        0.0, np.array([5.0, 1.01]), np.zeros(2), np.array([5.0, 1.0]), np.zeros(2)
    )
    assert above[1] == 0.0
    below = contact.force(
        0.0, np.array([5.0, 0.99]), np.zeros(2), np.array([5.0, 1.0]), np.zeros(2)
    )
    assert below[1] == pytest.approx(-2e3)


def test_negative_coefficients_are_rejected():
    with pytest.raises(ValueError, match="stiffness y"):
        SpringDamper((Sinusoid.constant(1.0), Sinusoid(1000.0, 1001.0, 1.0)), PAPER.damping)
    with pytest.raises(ValueError, match="damping"):
        SpringDamper(PAPER.stiffness, (Sinusoid.constant(-1.0), Sinusoid.constant(1.0)))
    with pytest.raises(ValueError, match="two Sinusoid"):
        SpringDamper((Sinusoid.constant(1.0),), PAPER.damping)
    with pytest.raises(ValueError, match="shape"):
        PAPER.force(0.0, np.zeros(3), np.zeros(2), np.zeros(2), np.zeros(2))


def test_models_satisfy_the_protocol():
    assert isinstance(PAPER, ContactModel)
    assert isinstance(FreeSpace(), ContactModel)
    assert not isinstance(object(), ContactModel)
    np.testing.assert_array_equal(
        FreeSpace().force(1.0, np.ones(2), np.ones(2), np.zeros(2), np.zeros(2)), 0.0
    )


def test_coefficients_layout():
    c = PAPER.coefficients()
    assert isinstance(c, SpringDamperCoefficients)
    np.testing.assert_array_equal(c.stiffness, [[1000.0, 1000.0], [0.0, 1000.0], [0.0, W_PAPER]])
    np.testing.assert_array_equal(c.damping, [[100.0, 100.0], [0.0, 100.0], [0.0, W_PAPER]])
    assert c.unilateral is False
    offsets, amplitudes, omegas = c.stiffness  # the per-axis arrays a compiled core packs
    np.testing.assert_array_equal(
        offsets + amplitudes * np.sin(omegas * 2.0), PAPER.stiffness_at(2.0)
    )


def test_the_one_law_equals_eq_24_written_out():
    """spring_damper_force (the compiled core's law) against Eq. (24) written here in numpy."""
    rng = np.random.default_rng(3)
    for unilateral in (False, True):
        model = SpringDamper(PAPER.stiffness, PAPER.damping, unilateral)
        c = model.coefficients()
        for _ in range(20):
            t = float(rng.uniform(0.0, 12.0))
            x, xdot, x_env, xdot_env = rng.normal(size=(4, 2))
            k = c.stiffness[0] + c.stiffness[1] * np.sin(c.stiffness[2] * t)
            b = c.damping[0] + c.damping[1] * np.sin(c.damping[2] * t)
            expected = k * (x - x_env) + b * (xdot - xdot_env)
            if unilateral:
                expected = np.minimum(expected, 0.0)
            np.testing.assert_allclose(
                model.force(t, x, xdot, x_env, xdot_env), expected, rtol=1e-14, atol=1e-12
            )
