"""The stroke servos' sampled loops and their margins (excavsim.analysis.servo_margins).

Checked against: a textbook loop with closed-form margins, python-control (c2d ZOH of
hydraulics.transfer_function, stability_margins, closed-loop poles), and the nonlinear closed-loop
simulation (the gain at which a holding arm starts to oscillate).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import excavsim
from excavsim.analysis import servo_margins as sm
from excavsim.config.scenario import ServoKind
from excavsim.model import hydraulics
from excavsim.model.hydraulics import Direction


def integrator(k_vel: float) -> sm.StrokePlant:
    """A plant that is K_vel / s to well within 1e-4 below 100 rad/s (spool and oil very fast)."""
    return sm.StrokePlant(0, Direction.EXTEND, k_vel, 2e5, 0.7, 2e5, 0.7, 1.0)


def test_textbook_sampled_integrator_under_p_control():
    # L(z) = K delta / (z - 1) with K = K_p K_vel: the pole 1 - K delta leaves the unit circle at
    # K delta = 2, so GM = 2 / (K delta); |L| = 1 where 2 sin(w delta / 2) = K delta, and the
    # phase of 1/(z - 1) is -(pi/2 + w delta / 2), so PM = 90 deg - w delta / 2.
    delta, k_vel, kp = 0.004, 0.05, 1000.0
    k = kp * k_vel
    m = sm.loop_margins(integrator(k_vel), kp, 0.0, delta)
    assert m.stable
    # the "very fast" spool and oil still lag by 2 x 2 zeta / omega = 14 us, 0.35 % of delta,
    # which moves |L| at z = -1 by about 0.7 % (0.06 dB)
    assert m.gain_margin_db == pytest.approx(20 * math.log10(2 / (k * delta)), abs=0.1)
    w_c = 2 / delta * math.asin(k * delta / 2)
    assert m.crossover == pytest.approx(w_c, rel=1e-3)
    assert m.phase_margin_deg == pytest.approx(90 - math.degrees(w_c * delta / 2), abs=0.05)
    assert m.phase_crossover == pytest.approx(math.pi / delta, rel=1e-6)  # z = -1
    assert sm.is_stable(integrator(k_vel), 0.99 * 2 / (k_vel * delta), 0.0, delta)
    assert not sm.is_stable(integrator(k_vel), 1.01 * 2 / (k_vel * delta), 0.0, delta)


def test_continuous_limit_of_a_slow_loop():
    # A loop far below the sampling rate: PI + integrator, L = K (s + w_i) / s^2 in continuous
    # time; PM = atan(w_c / w_i) with w_c^2 = K sqrt(w_c^2 + w_i^2), less w_c delta / 2 of the hold.
    delta, k_vel, kp, ki = 1e-4, 0.05, 100.0, 250.0
    m = sm.loop_margins(integrator(k_vel), kp, ki, delta)
    k, wi = kp * k_vel, ki / kp
    w_c = math.sqrt(k**2 / 2 + math.sqrt(k**4 / 4 + k**2 * wi**2))
    assert m.crossover == pytest.approx(w_c, rel=1e-3)
    expected = math.degrees(math.atan(w_c / wi) - w_c * delta / 2)
    assert m.phase_margin_deg == pytest.approx(expected, abs=0.1)


def test_zero_order_hold_is_exact_for_the_double_integrator_part():
    plant = integrator(0.05)
    ad, bd, c = sm.zero_order_hold(plant, 0.004)
    assert np.all(np.isfinite(ad)) and np.all(np.isfinite(bd))
    assert np.max(np.abs(np.linalg.eigvals(ad))) == pytest.approx(1.0, abs=1e-12)  # the stroke


@pytest.fixture(scope="module")
def levelling():
    return excavsim.load_scenario("realistic-levelling")


@pytest.mark.parametrize("joint", [0, 1, 2])
def test_margins_equal_python_control(levelling, joint):
    control = pytest.importorskip("control")
    q = sm.task_poses(levelling, 5).q[-1]
    delta = levelling.timing.control_period
    kp = float(levelling.controller.servo.proportional_gain[joint])
    ki = float(levelling.controller.servo.integral_gain[joint])
    for kp_, ki_ in ((kp, ki), (0.5 * kp, 0.2 * ki)):
        plant = sm.stroke_plant(levelling.machine, joint, q, Direction.EXTEND)
        g = hydraulics.transfer_function(levelling.machine, joint, q, Direction.EXTEND)
        gd = control.c2d(g, delta, "zoh")
        z = control.tf([1.0, 0.0], [1.0], delta)
        loop = (kp_ + ki_ * delta * z / (z - 1)) * gd
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            gm, pms, _, wpc, wgc, _ = control.stability_margins(loop, returnall=True)
        ours = sm.loop_margins(plant, kp_, ki_, delta)
        upper = [x for x in np.atleast_1d(gm) if 1.0 < x < 1e6]
        assert ours.gain_margin_db == pytest.approx(20 * math.log10(min(upper)), abs=0.01)
        pm = np.atleast_1d(pms)[np.argmin(np.abs(pms))]
        assert ours.phase_margin_deg == pytest.approx(pm, abs=0.05)
        assert ours.crossover == pytest.approx(min(np.atleast_1d(wgc)), rel=1e-3)
        poles = control.poles(control.feedback(loop, 1))
        assert ours.stable == bool(np.max(np.abs(poles)) < 1.0)
        # the discretisation itself: the same frequency response
        w = np.array([0.5, 5.0, 30.0, 300.0])
        theirs = np.array([complex(gd(np.exp(1j * x * delta))) for x in w])
        np.testing.assert_allclose(sm.plant_response(plant, delta, w), theirs, rtol=1e-6)


def test_levelling_arm_has_little_margin_at_the_end_of_the_path(levelling):
    # the measurement of issue 9: GM about 0.8 dB and PM about 8 deg at the tip (4.5, 0) m
    found = sm.servo_margins(levelling)
    i, m = found.worst(1)
    assert np.allclose(found.poses.tip[i], [4.5, 0.0], atol=0.05)
    assert m.stable and 0.3 < m.gain_margin_db < 1.2 and 5 < m.phase_margin_deg < 12
    assert not found.holds()
    assert any(v.startswith("arm ") for v in found.violations())
    assert found.poses.q.shape == (51, 3)
    np.testing.assert_allclose(found.poses.tip[[0, -1]], levelling.path.points, atol=1e-9)


def test_gain_margin_bounds_the_simulated_onset_of_oscillation():
    """The arm holding after a 2 mm step (linear PI, free space): K_p and K_i of the arm scaled by
    the predicted gain-margin factor times 10^(dB/20).

    The linearisation (spool at null, K_c = 0, K_vel of the extending edge) predicts the onset
    conservatively: the holding arm has its spool ~10 % open to feed the leakage (hydraulics.
    holding_state), whose flow-pressure gain K_c damps the loop, and the oscillation about null
    alternates edges. Measured: decaying up to +6 dB above the prediction, a sustained saturated
    oscillation (about 30 mm peak to peak) from +8 dB. So the prediction is a lower bound of the
    onset, tight to within 8 dB at the hold; below it (-3 dB) the loop decays."""
    s = excavsim.load_scenario("step-arm")
    s = s.replace(
        controller__servo__kind=ServoKind.PI, stroke_step__size=0.002, timing__duration=6.0
    )
    gm = sm.servo_margins(s).margins[0][1].gain_margin_db
    assert 5.0 < gm < 7.0
    kp0 = s.controller.servo.proportional_gain
    ki0 = s.controller.servo.integral_gain

    def swing(extra_db: float) -> tuple[float, float]:
        k = 10 ** ((gm + extra_db) / 20)
        kp, ki = kp0.copy(), ki0.copy()
        kp[1] *= k
        ki[1] *= k
        r = excavsim.simulate(
            s.replace(controller__servo__proportional_gain=kp, controller__servo__integral_gain=ki)
        )
        x, t = r.signals["stroke_arm"], r.t
        return float(np.ptp(x[(t > 2) & (t < 3)])), float(np.ptp(x[t > t[-1] - 1]))

    early, late = swing(-3.0)
    assert late < 0.05 * early  # decays
    early, late = swing(0.0)
    assert late < 0.5 * early  # the prediction is on the safe side: still decays
    early, late = swing(8.0)
    assert late > 0.01 and late > 0.5 * early  # sustained large oscillation


def test_a_stroke_step_has_one_pose_and_the_step_direction():
    s = excavsim.load_scenario("step-boom")
    poses = sm.task_poses(s)
    assert poses.q.shape == (1, 3)
    assert list(poses.directions[0]) == ["extend", "both", "both"]
    rows = sm.servo_margins(s).rows()
    assert len(rows) == 3 and {r["cylinder"] for r in rows} == {"boom", "arm", "bucket"}


def test_both_directions_is_never_better_than_the_path(levelling):
    path = sm.servo_margins(levelling, n_poses=5)
    both = sm.servo_margins(levelling, n_poses=5, direction="both")
    for j in range(3):
        assert (
            both.column(j, "gain_margin_db").min() <= path.column(j, "gain_margin_db").min() + 1e-9
        )
    with pytest.raises(ValueError, match="direction"):
        sm.servo_margins(levelling, direction="up")
