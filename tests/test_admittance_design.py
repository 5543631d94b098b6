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
def test_the_design_is_a_triple_root_of_the_ideal_tracking_polynomial(
    omega, stiffness, env_damping
):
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
    np.testing.assert_array_equal(design.reference_stiffness, [1000.0, 1000.0])


def test_the_design_settles_faster_than_the_fastest_triple_root():
    """The triple root is one of the candidates: the design's acceleration constant is at least
    that of the fastest triple root that holds the margins, and a triple root 20 % faster breaks
    a margin on some loop (the candidate is the largest)."""
    s = excavsim.load_scenario("hydraulic-levelling")
    design = ad.design_admittance(s)
    for axis in (0, 1):
        k, b = ad._design_ground(s, axis)

        def holds(placed, axis=axis):
            return all(
                ad.margins(lp).holds(ad.GAIN_MARGIN_DB, ad.PHASE_MARGIN_DEG)
                for lp in ad.loops(s, axis, *placed)
            )

        w, placed = ad._fastest(lambda w, k=k, b=b: ad.triple_pole(w, k, b, PERIOD), holds)
        assert not holds(ad.triple_pole(1.2 * w, k, b, PERIOD))
        triple = ad.acceleration_constant(k, placed[1], placed[2], PERIOD)
        assert design.acceleration[axis] >= triple
    assert design.acceleration[1] > 1.5 * 0.30  # the triple root's y: 0.30 1/s^2 (measured)


@pytest.mark.parametrize(("crossover", "zero", "pole"), [(1.0, 0.5, 8.0), (2.5, 2.5, 2.0)])
@pytest.mark.parametrize(("stiffness", "env_damping"), [(1000.0, 100.0), (2e5, 0.0)])
def test_a_shaped_loop_crosses_over_with_its_zero_and_pole_where_asked(
    crossover, zero, pole, stiffness, env_damping
):
    mass, damping, eta = ad.shaped(crossover, zero, pole, stiffness, env_damping, PERIOD)
    loop = _loop(
        _IdealServo,
        mass=mass,
        damping=damping,
        adaptation_gain=eta,
        stiffness=stiffness,
        env_damping=env_damping,
    )
    w = np.array([crossover])
    ideal = loop.open_loop(w) * np.exp(1j * w * PERIOD)
    assert abs(ideal[0]) == pytest.approx(1.0, rel=1e-12)
    assert eta / PERIOD == pytest.approx(zero, rel=1e-12)  # the adaptive law's zero, s = -r
    assert damping / mass == pytest.approx(pole * crossover, rel=1e-12)


def test_the_acceleration_constant_is_the_loops_low_frequency_limit():
    loop = _loop(_IdealServo)
    w = np.array([1e-5])
    ideal = loop.open_loop(w) * np.exp(1j * w * PERIOD)
    ka = ad.acceleration_constant(loop.stiffness, loop.damping, loop.adaptation_gain, PERIOD)
    assert (ideal * (1j * w) ** 2)[0].real == pytest.approx(ka, rel=1e-4)


def test_the_fastest_search_is_the_scan_of_every_grid_point():
    for limit in (0.05, 0.3, 1.7, 7.0, 49.0, 60.0):
        got = ad._fastest(lambda w: (w,), lambda placed, limit=limit: placed[0] <= limit)
        scan = max(w for w in ad._OMEGAS if w <= limit) if limit >= ad._OMEGAS[0] else None
        assert got is not None and got[0] == scan
    assert ad._fastest(lambda w: (w,), lambda placed: False) is None
    # not placed beyond a speed (a triple root needs B > 0): the last placed one
    got = ad._fastest(lambda w: (w,) if w < 3.0 else None, lambda placed: True)
    assert got is not None and got[0] == max(w for w in ad._OMEGAS if w < 3.0)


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


def test_run_margins_are_the_admittance_as_the_run_uses_it():
    """hydraulic-levelling holds the margins on its own ground, and on a ground 3x stiffer in x
    with its damping kept (M, B and eta fitted to it: M, B scaled by the stiffness' ratio alone
    missed them, GM 5.6 dB / PM 38 deg); 10x stiffer the fitted ideal loop is the same but the
    servos' lag weighs more, and it misses them in x only; the paper architecture has no
    admittance loop."""
    s = excavsim.load_scenario("hydraulic-levelling")
    x, y = ad.run_margins(s)
    assert x.holds(ad.GAIN_MARGIN_DB, ad.PHASE_MARGIN_DEG)
    assert y.holds(ad.GAIN_MARGIN_DB, ad.PHASE_MARGIN_DEG)
    x3, y3 = ad.run_margins(s.with_value("environment.stiffness_x.offset", 3000.0))
    assert x3.holds(ad.GAIN_MARGIN_DB, ad.PHASE_MARGIN_DEG)
    x10, y10 = ad.run_margins(s.with_value("environment.stiffness_x.offset", 10000.0))
    assert not x10.holds(ad.GAIN_MARGIN_DB, ad.PHASE_MARGIN_DEG)
    assert y3 == y10 == y
    assert ad.run_margins(excavsim.load_scenario("paper-levelling-wellposed")) is None
    assert ad.run_margins(excavsim.load_scenario("step-boom")) is None


def test_run_warns_once_about_the_admittance_margins(capsys, tmp_path):
    from cli_run import invoke

    short = ("--set", "path.end_time=2.5", "--set", "timing.duration=3", "--no-figure")
    code, _, err = invoke(capsys, "run", "hydraulic-levelling", *short, "-o", str(tmp_path / "a"))
    assert code in (0, None), err
    assert "Mode A admittance" not in err
    stiff = ("--set", "environment.stiffness_x.offset=10000")
    code, _, err = invoke(
        capsys, "run", "hydraulic-levelling", *short, *stiff, "-o", str(tmp_path / "b")
    )
    assert code in (0, None), err
    warning = [line for line in err.splitlines() if "Mode A admittance" in line]
    assert len(warning) == 1 and warning[0].startswith("excavsim: warning: "), err
    assert "Mode A admittance below GM 6 dB / PM 45 deg on this ground" in warning[0]
    assert " x GM " in warning[0] and " y GM " not in warning[0]
