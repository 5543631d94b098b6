"""The hydraulic laws of one cylinder, written once: the valve (Eq. 6 before linearising, docs/basis.md
§1.3), the chambers (Eq. 7, §1.2), the spool (Eqs. 5, 10) and the cylinder force with friction
(Eq. 9, §1.5); and the one law that couples the cylinders, the flow-limited pump with flow
sharing [A] (docs/parts/hydraulics_environment.md, "Supply").

Scalar kernels (:mod:`excavsim.model.kernel`, inlined into their callers): the compiled plant core
evaluates them in its derivative, and the numpy functions of :mod:`excavsim.model.hydraulics`
evaluate them too (through numba's dispatcher, or element-wise on arrays through ``py_func`` where
a law is plain arithmetic).
"""

from __future__ import annotations

import math

import numpy as np

from excavsim.model.kernel import inline_kernel


@inline_kernel
def orifice_law(dp, p_lin):
    """f(dp) = dp / sqrt(|dp| + p_lin) [sqrt(Pa)]: the smooth signed square root of the metering
    edges (docs/basis.md §1.3); element-wise on arrays through ``py_func``."""
    return dp / np.sqrt(np.abs(dp) + p_lin)


@inline_kernel
def valve_flow_law(spool, kv, ratio, ps, pt, p1, p2, p_lin):
    """Port flows (q1 into the head, q2 out of the rod) [m^3/s] of a critical-centre four-way valve
    at the saturated spool ``spool`` in [-1, 1]: supply to head and rod to tank when positive, the
    reverse when negative; the edge to tank (meter-out) has ``ratio`` times the coefficient ``kv``."""
    if spool >= 0.0:
        q1 = kv * spool * orifice_law(ps - p1, p_lin)
        q2 = ratio * kv * spool * orifice_law(p2 - pt, p_lin)
    else:
        q1 = ratio * kv * spool * orifice_law(p1 - pt, p_lin)
        q2 = kv * spool * orifice_law(ps - p2, p_lin)
    return q1, q2


@inline_kernel
def meter_in_flow_law(spool, q1, q2):
    """Flow one valve draws from the supply [m^3/s]: through the meter-in edge, into the head (q1)
    when ``spool >= 0``, into the rod (-q2) otherwise; negative where the chamber is above supply
    (back-flow)."""
    return q1 if spool >= 0.0 else -q2


@inline_kernel
def flow_sharing_law(pump_flow, demand):
    """Factor [-] that scales every valve's meter-in flow: 1 while the ``demand`` (the sum of the
    valves' positive meter-in flows at p_s [m^3/s]) is within the pump's rated flow ``pump_flow``
    Q_max [m^3/s], Q_max / demand above it (flow sharing); ``pump_flow = 0`` is no limit."""
    if pump_flow > 0.0 and demand > pump_flow:
        return pump_flow / demand
    return 1.0


@inline_kernel
def shared_flow_law(spool, q1, q2, factor):
    """The port flows (q1, q2) of :func:`valve_flow_law` with the meter-in flow scaled by the
    flow-sharing ``factor`` (a back-flow into the supply, and the meter-out edge, unchanged)."""
    if factor != 1.0:
        if spool >= 0.0:
            if q1 > 0.0:
                q1 = q1 * factor
        elif q2 < 0.0:
            q2 = q2 * factor
    return q1, q2


@inline_kernel
def chamber_volume_law(v01, v02, a1, a2, stroke_max, x_p):
    """Oil volumes V1 = V01 + A1 x_p and V2 = V02 + A2 (S - x_p) [m^3] (element-wise via py_func)."""
    return v01 + a1 * x_p, v02 + a2 * (stroke_max - x_p)


@inline_kernel
def pressure_rate_law(beta, v1, v2, a1, a2, leakage, p_min, xp_dot, p1, p2, q1, q2):
    """Eq. (7), two chambers: (p1', p2') [Pa/s] with the cross-piston leak C_tp (p1 - p2); a rate
    is zero where its pressure is at or below ``p_min`` and still falling (the cavitation floor)."""
    leak = leakage * (p1 - p2)
    dp1 = beta / v1 * (q1 - a1 * xp_dot - leak)  # head chamber
    dp2 = beta / v2 * (-q2 + a2 * xp_dot + leak)  # rod chamber
    if p1 <= p_min and dp1 < 0.0:
        dp1 = 0.0
    if p2 <= p_min and dp2 < 0.0:
        dp2 = 0.0
    return dp1, dp2


@inline_kernel
def spool_acceleration_law(omega, zeta, gain, u, spool, spool_rate):
    """Eq. (10) with K_u = K_a K_v (Eq. 5): x_v'' = w^2 (K_u u - x_v) - 2 zeta w x_v' [1/s^2]
    (element-wise via py_func)."""
    return omega * omega * (gain * u - spool) - 2.0 * zeta * omega * spool_rate


@inline_kernel
def smooth_sign(z):
    """tanh(z) through one exp (twice as fast as libm's tanh in the core; within ~1e-16)."""
    if z > 20.0:
        return 1.0
    if z < -20.0:
        return -1.0
    return 1.0 - 2.0 / (math.exp(2.0 * z) + 1.0)


@inline_kernel
def cylinder_force_law(p1, p2, a1, a2, viscous, coulomb, inverse_friction_velocity, xp_dot):
    """Eq. (9) with K_s = 0: F = p1 A1 - p2 A2 - B_p x_p' - F_c tanh(x_p' / v_s) [N]."""
    return (
        p1 * a1
        - p2 * a2
        - viscous * xp_dot
        - coulomb * smooth_sign(xp_dot * inverse_friction_velocity)
    )
