"""Stability that does not lean on a large leak (issue 9): the paper machine's former lumped
cross-piston leak (3e-11 m^3/(s Pa), about 20 L/min at 110 bar) was what damped the boom's
hydraulic mode; with the realistic 1e-13 the machine file now has on every joint, the former task
gains (docs/basis.md §9.6) leave the valid range, the boom's dynamic pressure feedback
(control.pressure_feedback) brings the run back to its end, and so do the built-in file's gains
designed by ``excavsim tune --pressure-feedback``."""

from __future__ import annotations

import numpy as np

import excavsim
from excavsim.model.valid_range import StopCause

REALISTIC_LEAK = 1e-13  # [m^3/(s Pa)]


def _leak_tight(name: str):
    """The built-in ``name`` with the realistic leak (the machine file's own since commit 337a006)
    and the former servo gains: K_p 100, 160, 200, K_i 800, 2560, 3200, no pressure feedback."""
    s = excavsim.load_scenario(name)
    for joint in ("boom", "arm", "bucket"):
        s = s.with_value(f"machine.{joint}.leakage", REALISTIC_LEAK)
    return s.replace(
        controller__servo__proportional_gain=np.array([100.0, 160.0, 200.0]),
        controller__servo__integral_gain=np.array([800.0, 2560.0, 3200.0]),
        controller__servo__feedforward_gain=np.array([0.040, 0.0063, 0.0032]),
        controller__servo__pressure_feedback_gain=np.zeros(3),
    )


def test_the_machine_file_has_the_realistic_leak():
    assert np.all(excavsim.load_scenario("paper-levelling").machine.leakage == REALISTIC_LEAK)


def test_without_the_large_leak_the_task_gains_leave_the_valid_range():
    """The former gains on the leak-tight machine: paper-levelling stops at 7.004 s, the arm's rod
    chamber above relief (docs/parts/hydraulics_environment.md)."""
    r = excavsim.simulate(_leak_tight("paper-levelling"))
    assert r.stop is not None and r.stop.cause is StopCause.RELIEF, r.stop
    assert 5.0 < r.stop.time < 9.0


def test_the_boom_pressure_feedback_completes_paper_levelling_with_a_realistic_leak():
    """The former gains with the boom's feedback alone (K_pf 2e-7 V/Pa at 4.32 rad/s): complete,
    the machine force within 10 % (mean) / 20 % (RMS) of |F_d| on [2, 8] s (measured 0.0 / -1.9 %
    mean, 7.4 / 5.1 % RMS, x / y)."""
    s = _leak_tight("paper-levelling").replace(
        controller__servo__pressure_feedback_gain=np.array([2.0e-7, 0.0, 0.0]),
        controller__servo__pressure_feedback_cutoff=4.32,
    )
    r = excavsim.simulate(s)
    assert r.ok, r.stop
    m = r.metrics()["force"]["machine"]["scoring"]
    fd = np.abs(s.desired_force)
    assert np.all(np.abs(m["mean_error_N"]) < 0.1 * fd) and np.all(
        np.asarray(m["rms_error_N"]) < 0.2 * fd
    ), m


def test_the_designed_built_in_completes_paper_levelling():
    """The built-in paper-levelling (realistic leak, gains and feedback on boom and arm designed by
    ``excavsim tune --pressure-feedback``): complete; its slower servos (boom / arm crossovers 4.7 /
    6.6 rad/s) leave a larger machine force error than the former gains with the boom's feedback:
    measured mean -10.5 / -10.1 %, RMS 12.6 / 12.6 % of |F_d| (x / y) on [2, 8] s."""
    s = excavsim.load_scenario("paper-levelling")
    assert np.all(s.controller.servo.pressure_feedback_gain[:2] > 0.0)
    r = excavsim.simulate(s)
    assert r.ok, r.stop
    m = r.metrics()["force"]["machine"]["scoring"]
    fd = np.abs(s.desired_force)
    mean, rms = np.abs(m["mean_error_N"]) / fd, np.asarray(m["rms_error_N"]) / fd
    assert np.all(mean > 0.08) and np.all(mean < 0.12), m
    assert np.all(rms < 0.15), m
