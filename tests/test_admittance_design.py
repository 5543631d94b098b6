"""The Mode A admittance design (analysis.admittance_design): the triple root it places, its loop
against the ideal-tracking polynomial and python-control, and the design's margins."""

from __future__ import annotations

import numpy as np
import pytest

import excavsim
from excavsim.analysis import admittance_design as ad
from excavsim.analysis import force_loop
from excavsim.control.impedance import ideal_tracking_polynomial

PERIOD = 0.004


@pytest.mark.parametrize("omega", [0.3, 1.0, 2.5])
@pytest.mark.parametrize(("stiffness", "env_damping"), [(1000.0, 100.0), (2e5, 2e4), (500.0, 0.0)])
def test_the_design_is_a_triple_root_of_the_ideal_tracking_polynomial(omega, stiffness, env_damping):
    mass, damping, eta = ad.triple_pole(omega, stiffness, env_damping, PERIOD)
    roots = np.roots(ideal_tracking_polynomial(mass, damping, eta, PERIOD, stiffness, env_damping))
    # a triple root is ill-conditioned: the roots scatter by about eps^(1/3) around it
    np.testing.assert_allclose(roots, -omega, atol=1e-4 * omega)


def test_no_design_where_the_ground_damping_is_too_large():
    assert ad.triple_pole(40.0, 1000.0, 100.0, PERIOD) is None  # omega B_e / K_e = 4 > 3


class _IdealServo(ad.AdmittanceLoop):
    def servo_response(self, w):
        return np.ones_like(np.asarray(w, dtype=complex))


def _loop(cls=ad.AdmittanceLoop, **kw):
    s = excavsim.load_scenario("hydraulic-levelling")
    plant, kp, ki = ad._servos(s)[0]
    args = dict(
        mass=150.0,
        damping=600.0,
        adaptation_gain=0.0013,
        stiffness=1000.0,
        env_damping=100.0,
        period=PERIOD,
        servo=plant,
        proportional_gain=kp,
        integral_gain=ki,
    )
    args.update(kw)
    return cls(**args)


def test_the_loop_closes_to_the_ideal_tracking_polynomial():
    """With T = 1 and the delay taken out, (1 + L) s^2 (M s + B) is the polynomial of
    control.impedance (1 + L = 0 is the closed loop's characteristic equation)."""
    loop = _loop(_IdealServo)
    w = np.array([0.1, 0.7, 3.0, 20.0])
    s = 1j * w
    ideal = loop.open_loop(w) * np.exp(s * PERIOD)
    lhs = (1.0 + ideal) * s**2 * (loop.mass * s + loop.damping)
    poly = ideal_tracking_polynomial(
        loop.mass, loop.damping, loop.adaptation_gain, PERIOD, loop.stiffness, loop.env_damping
    )
    np.testing.assert_allclose(lhs, np.polyval(poly, s), rtol=1e-12)


def test_the_servo_response_is_unity_at_low_frequency_and_falls_off():
    loop = _loop()
    t = loop.servo_response(np.array([1e-3, 100.0]))
    assert abs(t[0] - 1.0) < 1e-3  # the PI's integral: no steady error
    assert abs(t[1]) < 0.5


def test_margins_agree_with_python_control():
    """The triple-root loop with ideal tracking and the delay as a Pade form: GM and PM as
    python-control's stability_margins."""
    control = pytest.importorskip("control")
    loop = _loop(_IdealServo, mass=58.2, damping=336.0, adaptation_gain=0.00364)
    ours = ad.margins(loop)
    s = control.tf("s")
    r = loop.adaptation_gain / PERIOD
    num, den = control.pade(PERIOD, 5)
    big = (
        (loop.stiffness + loop.env_damping * s)
        * (s + r)
        / (s**2 * (loop.mass * s + loop.damping))
        * control.tf(num, den)
    )
    gm, pm, _, _ = control.margin(big)
    assert ours.phase_margin_deg == pytest.approx(pm, abs=0.2)
    assert ours.gain_margin_db == pytest.approx(20 * np.log10(gm), abs=0.2)


def test_the_designed_admittance_holds_the_margins_on_every_loop():
    s = excavsim.load_scenario("hydraulic-levelling")
    design = ad.design_admittance(s)
    assert design.adaptation_gain > 0 and np.all(design.mass > 0) and np.all(design.damping > 0)
    for axis in (0, 1):
        loops = ad.loops(s, axis, design.mass[axis], design.damping[axis], design.adaptation_gain)
        assert len(loops) >= 12  # 3 poses x boom/arm x directions x ground ends
        for lp in loops:
            assert ad.margins(lp).holds(ad.GAIN_MARGIN_DB, ad.PHASE_MARGIN_DEG)
        # the next omega_f on the grid would break a margin: the design is the largest
        w = design.omega[axis] * 1.2
        k = [ke for ke, _ in force_loop.ground_extremes(s, axis)]
        b = [be for _, be in force_loop.ground_extremes(s, axis)]
        kd = float(np.sqrt(min(k) * max(k)))
        placed = ad.triple_pole(w, kd, max(b) * kd / max(k), PERIOD)
        assert placed is not None
        assert not all(
            ad.margins(lp).holds(ad.GAIN_MARGIN_DB, ad.PHASE_MARGIN_DEG)
            for lp in ad.loops(s, axis, *placed)
        )


def test_response_margins_is_the_outer_loops_calculation():
    plant = force_loop.ForceLoopPlant(
        mass=600.0,
        damping=2400.0,
        stiffness=2e5,
        env_damping=2e4,
        adaptation_gain=0.2,
        period=PERIOD,
        servo_bandwidth=8.0,
    )
    a = force_loop.margins(plant, 2.0)
    b = force_loop.response_margins(lambda w: plant.open_loop(2.0, w), PERIOD)
    assert a == b
