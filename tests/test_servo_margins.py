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

# The built-ins before commit 337a006: the machine's lumped cross-piston leak 3e-11 m^3/(s Pa)
# (docs/basis.md §9.4) and the servo gains of docs/basis.md §9.6, no pressure feedback.
LUMPED_LEAK = 3e-11
FORMER_SERVO = {
    "controller__servo__proportional_gain": np.array([100.0, 160.0, 200.0]),
    "controller__servo__integral_gain": np.array([800.0, 2560.0, 3200.0]),
    "controller__servo__feedforward_gain": np.array([0.040, 0.0063, 0.0032]),
    "controller__servo__pressure_feedback_gain": np.zeros(3),
}


def former(scenario):
    """``scenario`` in the configuration before commit 337a006 (lumped leak, former gains)."""
    for joint in ("boom", "arm", "bucket"):
        scenario = scenario.with_value(f"machine.{joint}.leakage", LUMPED_LEAK)
    return scenario.replace(**FORMER_SERVO)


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


@pytest.fixture(scope="module")
def lumped_levelling(levelling):
    return former(levelling)


def _python_control_plant(control, g, plant: sm.StrokePlant, delta: float):
    """python-control's sampled plant: c2d ZOH of G(s) (hydraulics.transfer_function), with the
    dynamic pressure feedback closed around it when ``plant.pf_gain`` != 0, built from its law
    (control.pressure_feedback) alone: p_L = (M_eq / A1) x_p'' (x_p'' = C A^2 x of G's realisation,
    its relative degree being 5) sampled with the stroke, through the filter's high-pass
    (1 - alpha)(z - 1) / (z - (1 - alpha)), alpha = 1 - exp(-omega_pf delta), fed back by -K_pf."""
    if plant.pf_gain == 0.0:
        return control.c2d(g, delta, "zoh")
    realised = control.tf2ss(g)
    a, b, c = realised.A, realised.B, realised.C
    both = control.ss(
        a, b, np.vstack([c, plant.M_eq / plant.area_head * c @ a @ a]), np.zeros((2, 1))
    )
    sampled = control.c2d(both, delta, "zoh")
    alpha = 1.0 - math.exp(-plant.pf_cutoff * delta)
    z = control.tf([1.0, 0.0], [1.0], delta)
    high_pass = control.tf2ss((1.0 - alpha) * (z - 1.0) / (z - (1.0 - alpha)))
    pick_pressure = control.ss([], [], [], [[0.0, 1.0]], delta)
    return control.feedback(sampled, plant.pf_gain * high_pass * pick_pressure)[0, 0]


@pytest.mark.parametrize("config", ["built-in", "lumped"])
@pytest.mark.parametrize("joint", [0, 1, 2])
def test_margins_equal_python_control(levelling, lumped_levelling, joint, config):
    """At the path's end the margins of the scenario's gains (and of half K_p, a fifth K_i) equal
    python-control's: the built-in realistic-levelling (designed gains, the pressure feedback of
    boom and arm closed in both models) and the former configuration (lumped leak 3e-11, the former
    gains, no feedback)."""
    control = pytest.importorskip("control")
    s = levelling if config == "built-in" else lumped_levelling
    sv = s.controller.servo
    assert (sv.pressure_feedback_gain[joint] > 0.0) == (config == "built-in" and joint < 2)
    q = sm.task_poses(s, 5).q[-1]
    delta = s.timing.control_period
    kp = float(sv.proportional_gain[joint])
    ki = float(sv.integral_gain[joint])
    for kp_, ki_ in ((kp, ki), (0.5 * kp, 0.2 * ki)):
        plant = sm.stroke_plant(s.machine, joint, q, Direction.EXTEND).with_pressure_feedback(
            sv.pressure_feedback_gain[joint], sv.pressure_feedback_cutoff
        )
        g = hydraulics.transfer_function(s.machine, joint, q, Direction.EXTEND)
        gd = _python_control_plant(control, g, plant, delta)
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


def test_levelling_arm_has_little_margin_at_the_end_of_the_path(lumped_levelling):
    """The measurement of issue 9, in the configuration it was made in (lumped leak 3e-11, the
    former gains K_p 160 / K_i 2560 on the arm): GM about 0.8 dB and PM about 8 deg at the tip
    (4.5, 0) m."""
    found = sm.servo_margins(lumped_levelling)
    i, m = found.worst(1)
    assert np.allclose(found.poses.tip[i], [4.5, 0.0], atol=0.05)
    assert m.stable and 0.3 < m.gain_margin_db < 1.2 and 5 < m.phase_margin_deg < 12
    assert not found.holds()
    assert any(v.startswith("arm ") for v in found.violations())
    assert found.poses.q.shape == (51, 3)
    np.testing.assert_allclose(found.poses.tip[[0, -1]], lumped_levelling.path.points, atol=1e-9)


def test_designed_levelling_servos_hold_the_margins_along_the_path(levelling):
    """The built-in realistic-levelling (sealed leak 1e-13, gains and feedback designed by
    ``excavsim tune --pressure-feedback``): every servo keeps 6 dB / 45 deg at all 51 poses; the
    arm is still the tightest at the path's end, at the design's limit: GM 6.08 dB, PM 46.5 deg."""
    found = sm.servo_margins(levelling)
    assert found.holds() and found.violations() == []
    i, m = found.worst(1)
    assert np.allclose(found.poses.tip[i], [4.5, 0.0], atol=0.05)
    assert m.stable and 6.0 <= m.gain_margin_db < 6.3 and 45.0 <= m.phase_margin_deg < 48.0
    # the same gains without the feedback: the boom and arm loops are unstable
    bare = sm.margins_at(
        levelling.machine,
        found.poses,
        levelling.controller.servo.proportional_gain,
        levelling.controller.servo.integral_gain,
        levelling.timing.control_period,
    )
    for j in (0, 1):
        assert not bare.worst(j)[1].stable


@pytest.mark.parametrize(
    ("config", "predicted", "still_decays_db"),
    [("built-in", (8.8, 9.8), 4.0), ("lumped", (5.0, 7.0), 6.0)],
)
def test_gain_margin_bounds_the_simulated_onset_of_oscillation(config, predicted, still_decays_db):
    """The arm holding after a 2 mm step (linear PI, free space): K_p and K_i of the arm scaled by
    the predicted gain-margin factor times 10^(dB/20).

    The linearisation (spool at null, K_c = 0, K_vel of the extending edge, the smoothed Coulomb
    friction left out) predicts the onset conservatively; the oscillation about null alternates
    edges. Former configuration (lumped leak 3e-11, former gains, no feedback): predicted GM 6.0 dB;
    the holding arm has its spool ~10 % open to feed the leakage (hydraulics.holding_state), whose
    flow-pressure gain K_c damps the loop: decaying up to +6 dB above the prediction, a sustained
    saturated oscillation (about 27 mm peak to peak) from +8 dB. Built-in step-arm (sealed leak
    1e-13, its designed gains and the arm's pressure feedback 7.94e-8 V/Pa at 21.7 rad/s): predicted
    GM 9.3 dB; the holding spool is nearly closed (3e-4), and the prediction is tighter: decaying up
    to +4 dB, sustained from +6 dB (1.3 mm) and about 25 mm from +8 dB. So the prediction is a lower
    bound of the onset, tight to within 8 dB at the hold; below it (-3 dB) the loop decays."""
    s = excavsim.load_scenario("step-arm")
    if config == "lumped":
        s = former(s)
    s = s.replace(
        controller__servo__kind=ServoKind.PI, stroke_step__size=0.002, timing__duration=6.0
    )
    gm = sm.servo_margins(s).margins[0][1].gain_margin_db
    assert predicted[0] < gm < predicted[1]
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
    early, late = swing(still_decays_db)
    assert late < 0.5 * early  # how conservative it is
    early, late = swing(8.0)
    assert late > 0.01 and late > 0.5 * early  # sustained large oscillation


def test_a_stroke_step_has_one_pose_and_the_step_direction():
    s = excavsim.load_scenario("step-boom")
    poses = sm.task_poses(s)
    assert poses.q.shape == (1, 3)
    assert list(poses.directions[0]) == ["extend", "both", "both"]
    rows = sm.servo_margins(s).rows()
    assert len(rows) == 3 and {r["cylinder"] for r in rows} == {"boom", "arm", "bucket"}


@pytest.mark.parametrize("config", ["built-in", "lumped"])
def test_both_directions_is_never_better_than_the_path(levelling, lumped_levelling, config):
    """``"both"`` takes at every pose the worse of the two edges in the order the checks and the
    design use (``_shortfall``: the larger relative shortfall of GM against 6 dB or PM against
    45 deg), so at no pose is it better than the direction of travel. (Not by GM alone: with the
    built-in gains the retracting arm at the path's end has the larger GM, 7.6 against 6.1 dB, at a
    smaller PM, 40 against 46.5 deg.)"""
    s = levelling if config == "built-in" else lumped_levelling
    path = sm.servo_margins(s, n_poses=5)
    both = sm.servo_margins(s, n_poses=5, direction="both")
    worse = 0
    for i in range(5):
        for j in range(3):
            assert sm._shortfall(both.margins[i][j]) >= sm._shortfall(path.margins[i][j]) - 1e-12
            worse += sm._shortfall(both.margins[i][j]) > sm._shortfall(path.margins[i][j]) + 1e-9
    assert worse >= 3  # the other edge is the worse one at some poses (measured 13 and 5 of 15)
    with pytest.raises(ValueError, match="direction"):
        sm.servo_margins(levelling, direction="up")
