"""Dynamic pressure feedback (DPF) of the stroke servos: active damping of the hydraulic mode [A].

Per cylinder, every control tick k with period delta [s] (docs/parts/controllers.md, "Dynamic
pressure feedback"):

    p_L,k   = p1 - (A2/A1) p2                                 load pressure [Pa] (head p1, rod p2)
    l_k     = l_{k-1} + (1 - exp(-omega_pf delta)) (p_L,k - l_{k-1})   low-passed p_L [Pa]
    u_pf,k  = -K_pf (p_L,k - l_k)                             command term [V]

``l`` starts at the first reading (``l_0 = p_L,0``: the term is 0 on the first tick, a bumpless
start). ``p_L - l`` is the first-order high-pass of p_L with corner omega_pf [rad/s] (exact for a
reading held over the period), so a steady load pressure (holding, a steady contact force) is
not fed back and the servo's static stiffness is unchanged, while the pressure swings of the
hydraulic resonance are. u_pf is added inside the saturation of Eq. (15):
``u = sat(K_p e + K_i I + u_ff + u_pf)``, so the anti-windup rule of
:func:`~excavsim.control.servo.servo_law` sees the total command.

Sign: A1 p_L is the net hydraulic force on the rod (extending positive) and a positive command
extends. A pressure rise (the load resisting an extension, or accelerated by it) makes u_pf < 0,
which closes the meter-in edge and relieves the rise. Above omega_pf the term acts as an added
flow-pressure coefficient ``K_pf K_u K_q`` beside K_ce = K_c + C_tp (the classical result for
valve-controlled cylinders, e.g. Merritt, Hydraulic Control Systems); in the stroke-rate form of
:mod:`excavsim.analysis.servo_margins` it adds ``omega_h K_vel K_pf M_eq / (2 A1)`` to zeta_h.

The law is written once, for one cylinder, as the compiled kernels :func:`load_pressure` and
:func:`pressure_feedback_law`; the Python path (:func:`excavsim.control.servo.step`) and the
compiled loop (``compiled_cascade._servo``) both call them.
"""

from __future__ import annotations

import math

from excavsim.model.kernel import kernel


@kernel
def load_pressure(p_head, p_rod, area_head, area_rod):
    """``p_L = p1 - (A2/A1) p2`` [Pa]: the net rod force over the head area."""
    return p_head - (area_rod / area_head) * p_rod


@kernel
def pressure_feedback_law(load, lowpass, primed, gain, cutoff, delta):
    """``(u_pf [V], l_k [Pa])`` for one cylinder (module docstring).

    ``load`` p_L,k [Pa]; ``lowpass`` l_{k-1} [Pa] (unused before the first tick, ``primed``
    False: l starts at p_L,k); ``gain`` K_pf [V/Pa]; ``cutoff`` omega_pf [rad/s] (0: l stays at
    the first reading); ``delta`` [s].
    """
    if primed:
        alpha = 1.0 - math.exp(-cutoff * delta)
        lowpass = lowpass + alpha * (load - lowpass)
    else:
        lowpass = load
    return -gain * (load - lowpass), lowpass
