"""Dynamic pressure feedback [A] (control.pressure_feedback): the law's sign and filter, the
servo with it, its linear model against the analytic K_ce,eq, and the leakage-1e-13 check."""

from __future__ import annotations

import math

import numpy as np
import pytest

from excavsim.analysis import servo_design as sd
from excavsim.analysis import servo_margins as sm
from excavsim.control import servo
from excavsim.control.pressure_feedback import load_pressure, pressure_feedback_law
from excavsim.model.hydraulics import Direction

DELTA = 0.004


def test_load_pressure_is_the_rod_force_over_the_head_area():
    a1, a2 = 0.02, 0.012
    p1, p2 = 12e6, 5e6
    assert load_pressure(p1, p2, a1, a2) * a1 == pytest.approx(p1 * a1 - p2 * a2, rel=1e-14)


def test_first_tick_is_bumpless_and_the_filter_is_an_exact_first_order_high_pass():
    gain, cutoff = 2e-7, 5.0
    u, low = pressure_feedback_law(10e6, 0.0, False, gain, cutoff, DELTA)
    assert u == 0.0 and low == 10e6  # starts at the first reading
    alpha = 1.0 - math.exp(-cutoff * DELTA)
    step = 1e6  # a pressure rise held from tick 1 on
    us = []
    for _ in range(200):
        u, low = pressure_feedback_law(11e6, low, True, gain, cutoff, DELTA)
        us.append(u)
    us = np.array(us)
    expected = -gain * step * (1.0 - alpha) ** np.arange(1, 201)
    np.testing.assert_allclose(us, expected, rtol=1e-9)
    assert np.all(us < 0.0)  # sign: a pressure rise closes the valve (relieves it)
    assert abs(us[-1]) < 0.02 * abs(us[0])  # a steady pressure is not fed back


def _params(kpf, cutoff=5.0, u_max=10.0):
    return servo.StrokeServoParams(
        [100.0, 160.0, 200.0], [800.0, 2560.0, 3200.0], [0.04, 0.0063, 0.0032],
        math.inf, DELTA, u_max, pressure_feedback_gain=kpf, pressure_feedback_cutoff=cutoff,
    )  # fmt: skip


def test_off_is_bitwise_the_servo_without_it():
    rng = np.random.default_rng(3)
    a, b = _params(0.0), _params(0.0)
    sa, sb = servo.init(a), servo.init(b)
    for _ in range(50):
        e = rng.normal(size=3) * 1e-3
        p = rng.normal(size=3) * 1e6
        ua, sa = servo.step(a, sa, e, np.zeros(3), np.zeros(3), 0.3, p)
        ub, sb = servo.step(b, sb, e, np.zeros(3), np.zeros(3), 0.3)
        assert np.array_equal(ua, ub) and np.array_equal(sa.integral, sb.integral)


def test_the_feedback_is_inside_the_saturation_and_the_anti_windup_sees_it():
    p = _params(1e-6, cutoff=0.0, u_max=1.0)
    state = servo.init(p)
    e = np.full(3, 1e-3)  # positive error: the PI pushes +
    _, state = servo.step(p, state, e, np.zeros(3), np.zeros(3), 0.0, np.zeros(3))
    # a pressure rise of 5 MPa: u_pf = -5 V drives the command into -u_max, against the error's
    # sign, so the integral keeps integrating (the anti-windup holds it only when pushing along)
    u, new = servo.step(p, state, e, np.zeros(3), np.zeros(3), 0.0, np.full(3, 5e6))
    np.testing.assert_array_equal(u, -1.0)
    np.testing.assert_allclose(new.integral, state.integral + e * DELTA)
    # with a pressure drop the command saturates at +u_max with the error's sign: I is held
    u, held = servo.step(p, state, e, np.zeros(3), np.zeros(3), 0.0, np.full(3, -5e6))
    np.testing.assert_array_equal(u, 1.0)
    np.testing.assert_array_equal(held.integral, state.integral)


def _plant(zeta_h=0.0025, omega_v=2e4):
    """A boom-like plant (paper machine, leakage 1e-13) with an ideal (fast) spool."""
    return sm.StrokePlant(
        joint=0, direction=Direction.EXTEND, K_vel=0.031, omega_h=23.0, zeta_h=zeta_h,
        omega_v=omega_v, zeta_v=0.7, M_eq=1.0e5, area_head=0.0173,
    )  # fmt: skip


@pytest.mark.parametrize("gain", [2e-8, 1e-7, 2e-7])
def test_linear_model_matches_the_analytic_equivalent_flow_pressure_coefficient(gain):
    # continuous time (small period), fast spool, cutoff far below omega_h: the sampled model's
    # hydraulic damping equals zeta_h + omega_h K_vel K_pf M_eq / (2 A1) (K_ce -> K_ce + K_pf K_u K_q)
    plant = _plant().with_pressure_feedback(gain, 0.05)
    analytic = plant.equivalent_damping()
    assert analytic > 0.03
    assert sm.hydraulic_damping(plant, 1e-4) == pytest.approx(analytic, rel=0.02)


def test_linear_model_sign_damps_and_the_wrong_sign_destabilises():
    base = sm.hydraulic_damping(_plant(), DELTA)
    assert sm.hydraulic_damping(_plant().with_pressure_feedback(1e-7, 4.0), DELTA) > 10 * base
    assert sm.hydraulic_damping(_plant().with_pressure_feedback(-1e-7, 4.0), DELTA) < 0.0


def test_off_leaves_the_sampled_plant_unchanged():
    p = _plant(zeta_h=0.18, omega_v=60.0)
    a = sm.zero_order_hold(p, DELTA)
    b = sm.zero_order_hold(p.with_pressure_feedback(0.0, 4.0), DELTA)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)


def test_designed_feedback_damps_the_boom_with_a_realistic_leak():
    from excavsim.config.scenario import load_scenario

    s = load_scenario("paper-levelling")
    for j in ("boom", "arm", "bucket"):
        s = s.with_value(f"machine.{j}.leakage", 1e-13)
    poses = sm.task_poses(s, 6)
    plants = [p for i, q in enumerate(poses.q) for p in sm.pose_plants(s.machine, q, "both")[0]]
    cutoff = 4.3
    gain, before, after = sd.design_pressure_feedback(plants, DELTA, cutoff)
    assert before < 0.01 and after >= 0.25 and gain > 0.0
    # and the boom's PI then holds 6 dB / 45 deg at these poses, which it cannot without it
    kp, ki, _ = sd.design_cylinder(
        [p.with_pressure_feedback(gain, cutoff) for p in plants], DELTA
    ) or (math.nan, math.nan, math.nan)
    assert math.isfinite(kp)
    assert sd.design_cylinder(plants, DELTA) is None


def test_with_leakage_1e13_the_boom_step_oscillates_without_and_settles_with_the_feedback():
    """step-boom on the machine file's sealed 1e-13 leak (docs/parts/controllers.md, "Measured"):
    the former gains (docs/basis.md §9.6, no feedback) stop at 2.41 s (boom rod chamber above
    relief); the hand design K_p 199 / K_i 457 on the boom without the feedback holds a 20 mm
    peak-to-peak limit cycle; with K_pf 2e-7 at 4.32 rad/s the error settles (0.15 mm peak to peak
    after 2 s). The built-in file's own design (K_p 110 / K_i 367 with K_pf 3.16e-7 at 21.6 rad/s on
    the boom) completes with a decaying oscillation of about 2 Hz: 0.77 mm peak to peak on
    [2, 2.5] s, 0.22 mm on [2.5, 3] s."""
    import excavsim

    s = excavsim.load_scenario("step-boom")
    assert np.all(s.machine.leakage == 1e-13)
    former = s.replace(
        controller__servo__proportional_gain=np.array([100.0, 160.0, 200.0]),
        controller__servo__integral_gain=np.array([800.0, 2560.0, 3200.0]),
        controller__servo__feedforward_gain=np.array([0.040, 0.0063, 0.0032]),
        controller__servo__pressure_feedback_gain=np.zeros(3),
    )
    designed = former.replace(
        controller__servo__proportional_gain=np.array([199.0, 160.0, 446.0]),
        controller__servo__integral_gain=np.array([457.0, 2560.0, 2570.0]),
        controller__servo__feedforward_gain=np.array([0.07079, 0.0063, 0.01022]),
    )
    with_dpf = designed.replace(
        controller__servo__pressure_feedback_gain=np.array([2e-7, 0.0, 0.0]),
        controller__servo__pressure_feedback_cutoff=4.32,
    )

    def late_error(scenario):
        r = excavsim.simulate(scenario)
        e = r["stroke_ref_boom"] - r["stroke_boom"]
        late = r.t > 2.0
        return r.stop, float(np.ptp(e[late])) if late.any() else math.inf

    stop, _ = late_error(former)  # the former gains: the undamped boom grows to the relief pressure
    assert stop is not None and 2.0 < stop.time < 3.0
    stop, ptp = late_error(designed)  # the designed PI alone: a sustained 20 mm oscillation
    assert stop is None and ptp > 5e-3
    stop, ptp = late_error(with_dpf)  # with the designed feedback: settled
    assert stop is None and ptp < 5e-4
    r = excavsim.simulate(s)  # the built-in: its designed PI and feedback
    assert r.ok, r.stop
    e = r["stroke_ref_boom"] - r["stroke_boom"]
    earlier = float(np.ptp(e[(r.t > 2.0) & (r.t <= 2.5)]))
    later = float(np.ptp(e[r.t > 2.5]))
    assert later < 0.4 * earlier and later < 5e-4  # decays
