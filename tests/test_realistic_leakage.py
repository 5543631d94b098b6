"""Stability that does not lean on a large leak (issue 9): the paper machine's lumped
cross-piston leak (3e-11 m^3/(s Pa), about 20 L/min at 110 bar) is what damps the boom's hydraulic
mode; with a realistic 1e-13 on every joint the task's servo gains leave the valid range, and the
boom's dynamic pressure feedback (control.pressure_feedback, designed by
``excavsim tune --pressure-feedback``) brings the run back to its end."""

from __future__ import annotations

import numpy as np

import excavsim
from excavsim.model.valid_range import StopCause

REALISTIC_LEAK = 1e-13  # [m^3/(s Pa)]


def _leak_tight(name: str):
    s = excavsim.load_scenario(name)
    for joint in ("boom", "arm", "bucket"):
        s = s.with_value(f"machine.{joint}.leakage", REALISTIC_LEAK)
    return s


def test_without_the_large_leak_the_task_gains_leave_the_valid_range():
    r = excavsim.simulate(_leak_tight("paper-levelling"))
    assert r.stop is not None and r.stop.cause is StopCause.RELIEF, r.stop
    assert 5.0 < r.stop.time < 9.0


def test_the_boom_pressure_feedback_completes_paper_levelling_with_a_realistic_leak():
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
