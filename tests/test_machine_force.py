"""The machine's own contact force on the built-in force tasks, and the servos' margins on every
built-in (issue 9's "done when"; docs/model.md, "The machine's own force")."""

from __future__ import annotations

import pytest

import excavsim
from excavsim.analysis import servo_margins as sm
from excavsim.analysis.scoring import machine_force_error_percent

FORCE_TASKS = ["realistic-levelling", "paper-levelling-wellposed", "hydraulic-levelling"]


@pytest.fixture(scope="module")
def runs():
    out = {}
    for name in FORCE_TASKS:
        s = excavsim.load_scenario(name)
        out[name] = (s, excavsim.simulate(s))
    return out


@pytest.mark.parametrize("name", FORCE_TASKS)
def test_the_machines_force_tracks_the_desired_force(runs, name):
    """|mean error| <= 10 % and RMS error <= 20 % of |F_d| per axis on the force window, the
    rule the paper's claim 1 applies to the reference model."""
    s, r = runs[name]
    assert r.ok
    inside = machine_force_error_percent(r, s.scoring.force)
    for axis in "xy":
        mean, rms = inside[axis]
        assert abs(mean) <= 10.0 and rms <= 20.0, (axis, inside)


@pytest.mark.parametrize("name", FORCE_TASKS)
def test_no_growing_oscillation_after_the_motion(runs, name):
    """The RMS error after the motion is no larger than inside the force window."""
    s, r = runs[name]
    inside = machine_force_error_percent(r, s.scoring.force)
    after = machine_force_error_percent(r, s.scoring.after_motion)
    for axis in "xy":
        assert after[axis][1] <= inside[axis][1], (axis, inside, after)


@pytest.mark.parametrize("name", sorted(excavsim.builtin_scenarios()))
def test_every_builtin_servo_holds_the_margins_along_its_path(name):
    """GM >= 6 dB and PM >= 45 deg at every pose, as `excavsim margins` reports (21 poses here
    for speed; the files' sources quote the 51-pose design)."""
    found = sm.servo_margins(excavsim.load_scenario(name), n_poses=21)
    assert found.holds(), found.violations()


def test_the_machine_has_a_realistic_leak_and_paper_levelling_completes():
    """The machine's cross-piston leak is that of a sealed piston (1e-13 m^3/(s Pa)), not the
    former 3e-11 the old servos leaned on, and the paper's task runs to its end with it."""
    s = excavsim.load_scenario("paper-levelling")
    assert list(s.machine.leakage) == [1e-13] * 3
    r = excavsim.simulate(s)
    assert r.ok and r.stop is None
