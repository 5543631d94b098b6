"""The compiled plant core: the 18-state derivative and fixed-step RK4, in scalar numba code.

The laws are the model modules' kernels, inlined here with the numbers packed in ``P``: the rigid
body of Eq. (3) (:mod:`~excavsim.model.dynamics`: mass matrix, velocity products, gravity, the
symmetric solve), the cylinder linkages (:mod:`~excavsim.model.linkage`: triangle law, four-bar
closure), the tip pose and Jacobian (:mod:`~excavsim.model.kinematics`), the hydraulics
(:mod:`~excavsim.model.hydraulic_laws`) and the contact (:mod:`~excavsim.model.environment`).
What this module adds is their composition into the derivative and its integration;
:func:`excavsim.model.plant.derivative` composes the same laws through the numpy functions
(readable, and open to contact models written in Python), and ``tests/test_plant.py`` holds the
two compositions equal (1e-10 over a 2-s run with a varying command).

Where the speed comes from (docs/model.md lists what was tried and did not help):

* parameters arrive as one flat float64 array ``P`` (laid out by
  :data:`~excavsim.model.plant_params.PLANT_PARAMS`) read through the named offsets below (a
  tuple of arrays costs reference counting on every access, which measured ~2x slower);
* the kernels are compiled without numba's reference-counting runtime (``_nrt=False``: they never
  allocate; with it every call of ``derivative`` made eight atomic incref/decref calls on its array
  arguments, ~27 % of the run time);
* the only trigonometry is sin/cos of the three absolute link angles, every other angle function
  follows by identities; within an RK4 step only the step's start calls libm, the stages rotate
  those sines by their small angle increment (:func:`_sincos_near`);
* the contact's time-varying coefficients are evaluated once per distinct time of a step
  (:func:`contact_coefficients`).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from excavsim.model import dynamics, kinematics, linkage
from excavsim.model.environment import (
    CONTACT,
    contact_coefficients,
    contact_law,
    spring_damper_block,
)
from excavsim.model.hydraulic_laws import (
    chamber_volume_law,
    cylinder_force_law,
    flow_sharing_law,
    meter_in_flow_law,
    pressure_rate_law,
    shared_flow_law,
    spool_acceleration_law,
    valve_flow_law,
)
from excavsim.model.kernel import inline_kernel, kernel
from excavsim.model.plant_params import PLANT_PARAMS
from excavsim.model.plant_state import PLANT_STATE

STATE_SIZE = PLANT_STATE.size  # the 18 floats of model.plant_state

# Status codes of a run that leaves the model's valid range (translated by plant.stop_from_status).
OK = 0
NON_FINITE = 1
END_STOP_LOW = 2
END_STOP_HIGH = 3
RELIEF_HEAD = 4
RELIEF_ROD = 5
UNREACHABLE = 6  # the controller commanded a tip pose out of reach (closed loop)

# Offsets into the flat machine-parameter array P, declared by plant_params.PLANT_PARAMS (per
# cylinder quantities take 3 slots, boom and arm triangle ones 2); module-level integers, so numba
# compiles them as constants.
LINK_LENGTH = PLANT_PARAMS.offset("link_length")
AREA_HEAD = PLANT_PARAMS.offset("area_head")
AREA_ROD = PLANT_PARAMS.offset("area_rod")
STROKE_MAX = PLANT_PARAMS.offset("stroke_max")
LENGTH_MIN = PLANT_PARAMS.offset("cylinder_length_min")
V01 = PLANT_PARAMS.offset("dead_volume_head")
V02 = PLANT_PARAMS.offset("dead_volume_rod")
LEAKAGE = PLANT_PARAMS.offset("leakage")
VISCOUS = PLANT_PARAMS.offset("viscous_friction")
COULOMB = PLANT_PARAMS.offset("coulomb_friction")
VALVE_COEFF = PLANT_PARAMS.offset("valve_coefficient")
OMEGA_V = PLANT_PARAMS.offset("spool_natural_frequency")
ZETA_V = PLANT_PARAMS.offset("spool_damping")
VALVE_GAIN = PLANT_PARAMS.offset("valve_gain")
BETA = PLANT_PARAMS.offset("bulk_modulus")
P_SUPPLY = PLANT_PARAMS.offset("supply_pressure")
P_TANK = PLANT_PARAMS.offset("tank_pressure")
P_RELIEF = PLANT_PARAMS.offset("relief_pressure")
P_LIN = PLANT_PARAMS.offset("orifice_smoothing_pressure")
P_MIN = PLANT_PARAMS.offset("minimum_pressure")
TRI_SIGMA = PLANT_PARAMS.offset("triangle_direction")
TRI_COS_PHI = PLANT_PARAMS.offset("triangle_cos_pin_angle")
TRI_SIN_PHI = PLANT_PARAMS.offset("triangle_sin_pin_angle")
FB_BASE = PLANT_PARAMS.offset("fourbar_base")  # u, v
FB_ROCKER = PLANT_PARAMS.offset("fourbar_rocker_pivot")  # u, v
FB_CRANK = PLANT_PARAMS.offset("fourbar_crank_length")
FB_COS_PHIK = PLANT_PARAMS.offset("fourbar_cos_crank_angle")
FB_SIN_PHIK = PLANT_PARAMS.offset("fourbar_sin_crank_angle")
END_LOW = PLANT_PARAMS.offset("end_stop_low")
END_HIGH = PLANT_PARAMS.offset("end_stop_high")
END_LOW_IS_ZERO = PLANT_PARAMS.offset("end_stop_low_is_zero")
# derived once per machine (docs/basis.md §2 shorthand), so the derivative does not recompute them
RB_D = PLANT_PARAMS.offset("inertia_diagonal")  # d1, d2, d3
RB_K = PLANT_PARAMS.offset("inertia_coupling")  # k_a, k_b, k_c
RB_G = PLANT_PARAMS.offset("gravity_coefficient")
TRI_A2B2 = PLANT_PARAMS.offset("triangle_a2_plus_b2")
TRI_2AB = PLANT_PARAMS.offset("triangle_2ab")
FB_DIFF2 = PLANT_PARAMS.offset("fourbar_length_difference2")  # l_MN^2 - l_KN^2
FB_LMN2 = PLANT_PARAMS.offset("fourbar_rocker_length2")  # l_MN^2
INV_FRICTION_VELOCITY = PLANT_PARAMS.offset("inverse_friction_velocity")
METER_OUT_RATIO = PLANT_PARAMS.offset("meter_out_ratio")
PUMP_FLOW = PLANT_PARAMS.offset("pump_flow")
N_PARAMS = PLANT_PARAMS.size

# Offsets into the plant state x (model.plant_state.PLANT_STATE), 3 slots each.
X_THETA = PLANT_STATE.offset("theta")
X_THETA_DOT = PLANT_STATE.offset("theta_dot")
X_P_HEAD = PLANT_STATE.offset("p_head")
X_P_ROD = PLANT_STATE.offset("p_rod")
X_SPOOL = PLANT_STATE.offset("spool")
X_SPOOL_RATE = PLANT_STATE.offset("spool_rate")

# Offsets into the flat contact array E, declared by environment.CONTACT (spring-damper of Eq. 24,
# k(t) = k0 + k1 sin(w t) per axis, then the kind and the fixed ground's numbers).
C_ACTIVE = CONTACT.offset("active")
C_UNILATERAL = CONTACT.offset("unilateral")
C_K0 = CONTACT.offset("stiffness_offset")  # 2 slots: x, y
C_K1 = CONTACT.offset("stiffness_amplitude")
C_KW = CONTACT.offset("stiffness_frequency")
C_B0 = CONTACT.offset("damping_offset")
C_B1 = CONTACT.offset("damping_amplitude")
C_BW = CONTACT.offset("damping_frequency")
C_KIND = CONTACT.offset("kind")  # KIND_SPRING_DAMPER or KIND_FIXED_GROUND
N_CONTACT = CONTACT.size


def contact_params(
    stiffness: tuple[np.ndarray, np.ndarray, np.ndarray],
    damping: tuple[np.ndarray, np.ndarray, np.ndarray],
    unilateral: bool,
) -> np.ndarray:
    """Pack a spring-damper contact: per axis (offset, amplitude, omega) of stiffness, damping."""
    return spring_damper_block(stiffness, damping, unilateral)


def free_space() -> np.ndarray:
    """No contact: the environment force is zero."""
    return np.zeros(N_CONTACT)


# the drivers that allocate their scratch arrays (with numba's runtime); the inner kernels are
# model.kernel's (no allocation, no runtime)
_jit = nb.njit(cache=True, nogil=True, error_model="numpy")


@kernel
def bucket_length_and_arm(P, cos_t3, sin_t3):
    """Bucket cylinder length L3 [m] and moment arm r3 [m/rad] (:func:`linkage.fourbar_law`).

    Takes cos and sin of theta3 (the caller has them from the absolute angles).
    """
    return linkage.fourbar_law(
        P[LINK_LENGTH + 1], P[FB_CRANK], P[FB_COS_PHIK], P[FB_SIN_PHIK], P[FB_ROCKER],
        P[FB_ROCKER + 1], P[FB_BASE], P[FB_BASE + 1], P[FB_DIFF2], P[FB_LMN2], cos_t3, sin_t3,
    )  # fmt: skip


@inline_kernel
def rigid_body_terms(P, s1, co1, s2, co2, s3, co3, w1, w2, w3):
    """The terms of Eq. (3) at a state: D (D11, D12, D13, D22, D23, D33) [kg m^2], h (3) and G (3)
    [N m] (model.dynamics' laws), from sin/cos of the absolute link angles and the joint rates."""
    # relative-angle terms from the absolute ones: theta2 = phi2 - phi1, theta3 = phi3 - phi2
    cq2 = co2 * co1 + s2 * s1
    sq2 = s2 * co1 - co2 * s1
    cq3 = co3 * co2 + s3 * s2
    sq3 = s3 * co2 - co3 * s2
    cq23 = co3 * co1 + s3 * s1
    sq23 = s3 * co1 - co3 * s1
    # d_i, k_a, k_b, k_c and g_i precomputed in P
    d1, d2, d3 = P[RB_D], P[RB_D + 1], P[RB_D + 2]
    ka, kb, kc = P[RB_K], P[RB_K + 1], P[RB_K + 2]
    D11, D12, D13, D22, D23, D33 = dynamics.mass_matrix_law(d1, d2, d3, ka, kb, kc, cq2, cq3, cq23)
    h1, h2, h3 = dynamics.velocity_products_law(ka, kb, kc, sq2, sq3, sq23, w1, w2, w3)
    G1, G2, G3 = dynamics.gravity_law(P[RB_G], P[RB_G + 1], P[RB_G + 2], co1, co2, co3)
    return D11, D12, D13, D22, D23, D33, h1, h2, h3, G1, G2, G3


@inline_kernel
def rigid_acceleration(
    P, E, s1, co1, s2, co2, s3, co3, w1, w2, w3, tau1, tau2, tau3, kx, ky, bx, by, xe, xed
):
    """Joint accelerations of Eq. (3), D qdd = tau - h - G - J_xy^T F_e, from sines/cosines.

    ``s_i, co_i`` are sin/cos of the absolute link angles phi_i; ``w`` the joint rates; ``tau`` the
    joint torques [N m]; the contact (if active in ``E``, coefficients ``k, b`` at this time) acts
    at the tip. Returns (3 floats).
    """
    l1, l2, l3 = P[LINK_LENGTH], P[LINK_LENGTH + 1], P[LINK_LENGTH + 2]
    D11, D12, D13, D22, D23, D33, h1, h2, h3, G1, G2, G3 = rigid_body_terms(
        P, s1, co1, s2, co2, s3, co3, w1, w2, w3
    )
    # environment (Eq. 24 or the fixed ground): tau_e = J_xy^T F_e enters with a minus sign
    if E[C_ACTIVE] != 0.0:
        j11, j12, j13, j21, j22, j23 = kinematics.tip_jacobian_law(
            l1, l2, l3, s1, co1, s2, co2, s3, co3
        )
        tip_x, tip_y = kinematics.tip_position_law(l1, l2, l3, s1, co1, s2, co2, s3, co3)
        vx = j11 * w1 + j12 * w2 + j13 * w3
        vy = j21 * w1 + j22 * w2 + j23 * w3
        fx, fy = contact_law(E, kx, ky, bx, by, tip_x, tip_y, vx, vy, xe, xed)
        tau1 -= j11 * fx + j21 * fy
        tau2 -= j12 * fx + j22 * fy
        tau3 -= j13 * fx + j23 * fy
    # joint accelerations: D qdd = tau - h - G
    return dynamics.solve_symmetric3(
        D11, D12, D13, D22, D23, D33, tau1 - h1 - G1, tau2 - h2 - G2, tau3 - h3 - G3
    )


@inline_kernel
def _triangle(P, i, cos_theta, sin_theta):
    """Length L [m] and moment arm r [m/rad] of triangle cylinder i (0 boom, 1 arm)."""
    return linkage.triangle_law(
        P[TRI_A2B2 + i], P[TRI_2AB + i], P[TRI_SIGMA + i], P[TRI_COS_PHI + i], P[TRI_SIN_PHI + i],
        cos_theta, sin_theta,
    )  # fmt: skip


@inline_kernel
def _valve_flows(P, i, x):
    """Port flows (q1 into the head, q2 out of the rod) [m^3/s] of valve i at state ``x``, at the
    supply pressure p_s (before flow sharing): the critical-centre four-way valve, spool saturated
    at +-1 (docs/basis.md §1.3)."""
    return valve_flow_law(
        min(max(x[X_SPOOL + i], -1.0), 1.0), P[VALVE_COEFF + i], P[METER_OUT_RATIO + i],
        P[P_SUPPLY], P[P_TANK], x[X_P_HEAD + i], x[X_P_ROD + i], P[P_LIN],
    )  # fmt: skip


@inline_kernel
def supply_demand(P, x):
    """The flow the three valves demand from the supply at p_s [m^3/s]: the sum of their positive
    meter-in flows (:func:`meter_in_flow_law`)."""
    demand = 0.0
    for i in range(3):
        q1, q2 = _valve_flows(P, i, x)
        demand += max(meter_in_flow_law(x[X_SPOOL + i], q1, q2), 0.0)
    return demand


@inline_kernel
def flow_share(P, x):
    """The flow-sharing factor of state ``x`` (:func:`flow_sharing_law`); exactly 1 without a
    pump flow limit (``pump_flow`` = 0), which then costs nothing."""
    if P[PUMP_FLOW] == 0.0:
        return 1.0
    return flow_sharing_law(P[PUMP_FLOW], supply_demand(P, x))


@inline_kernel
def _cylinder(P, i, length, xpd, x, u, dx, share):
    """Valve, chambers and spool of cylinder i: writes their rates into ``dx``, returns the force.

    ``length`` is the pin-to-pin length [m], ``xpd`` the stroke rate [m/s], ``share`` the
    flow-sharing factor of the meter-in flows (:func:`flow_share`); returns the cylinder force [N]
    (Eq. 9 with K_s = 0).
    """
    xp = length - P[LENGTH_MIN + i]
    p1 = x[X_P_HEAD + i]
    p2 = x[X_P_ROD + i]
    xv = x[X_SPOOL + i]
    a1 = P[AREA_HEAD + i]
    a2 = P[AREA_ROD + i]
    # critical-centre four-way valve, spool saturated at +-1 (docs/basis.md §1.3), its meter-in
    # flow scaled when the pump cannot deliver the demand (flow sharing)
    q1, q2 = _valve_flows(P, i, x)
    q1, q2 = shared_flow_law(xv, q1, q2, share)
    v1, v2 = chamber_volume_law(P[V01 + i], P[V02 + i], a1, a2, P[STROKE_MAX + i], xp)
    dx[X_P_HEAD + i], dx[X_P_ROD + i] = pressure_rate_law(
        P[BETA], v1, v2, a1, a2, P[LEAKAGE + i], P[P_MIN], xpd, p1, p2, q1, q2
    )  # Eq. (7)
    # spool, Eq. (10) with K_u = K_a K_v (Eq. 5)
    dx[X_SPOOL + i] = x[X_SPOOL_RATE + i]
    dx[X_SPOOL_RATE + i] = spool_acceleration_law(
        P[OMEGA_V + i], P[ZETA_V + i], P[VALVE_GAIN + i], u[i], xv, x[X_SPOOL_RATE + i]
    )
    # cylinder force (Eq. 9, K_s = 0); the joint torque is r F (virtual work)
    return cylinder_force_law(
        p1, p2, a1, a2, P[VISCOUS + i], P[COULOMB + i], P[INV_FRICTION_VELOCITY + i], xpd
    )


@kernel
def derivative(P, E, x, u, t, xe, xed, dx):
    """Write dx/dt of the 18-state plant (layout: plant_state.PLANT_STATE) into ``dx``.

    ``P`` machine parameters, ``E`` contact parameters (flat arrays laid out by PLANT_PARAMS and
    CONTACT); ``u`` (3,) valve commands [V]; ``xe``, ``xed`` (2,) environment position and
    velocity [m, m/s] at time ``t``. Allocation-free.
    """
    kx, ky, bx, by = contact_coefficients(E, t)
    ph1, ph2, ph3 = absolute_angles(x)
    s1, co1 = math.sin(ph1), math.cos(ph1)
    s2, co2 = math.sin(ph2), math.cos(ph2)
    s3, co3 = math.sin(ph3), math.cos(ph3)
    derivative_with(P, E, kx, ky, bx, by, s1, co1, s2, co2, s3, co3, x, u, xe, xed, dx)


@inline_kernel
def absolute_angles(x):
    """The absolute link angles phi_1 = theta1, phi_2 = theta1 + theta2, phi_3 = phi_2 + theta3."""
    ph2 = x[X_THETA] + x[X_THETA + 1]
    return x[X_THETA], ph2, ph2 + x[X_THETA + 2]


# Below this angle step the sine and cosine of a nearby angle come from a rotation (see _sincos_near)
_SMALL_ANGLE = 1e-2


@inline_kernel
def _sincos_near(angle, base, sin_base, cos_base):
    """(sin, cos) of ``angle`` from those of a nearby ``base`` angle: the rotation by
    d = angle - base with sin d, cos d from their Taylor series, whose first omitted terms are
    below 3e-24 for |d| <= 1e-2 (an RK4 stage moves a joint ~1e-4 rad), so the result agrees with
    libm to a few ulp at a fifth of its cost; farther away, libm."""
    d = angle - base
    if abs(d) > _SMALL_ANGLE:
        return math.sin(angle), math.cos(angle)
    d2 = d * d
    sin_d = d * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0 * (1.0 - d2 / 42.0)))
    cos_d = 1.0 - d2 / 2.0 * (1.0 - d2 / 12.0 * (1.0 - d2 / 30.0 * (1.0 - d2 / 56.0)))
    return sin_base * cos_d + cos_base * sin_d, cos_base * cos_d - sin_base * sin_d


@kernel
def derivative_with(P, E, kx, ky, bx, by, s1, co1, s2, co2, s3, co3, x, u, xe, xed, dx):
    """:func:`derivative` with the contact coefficients (:func:`contact_coefficients`) and the
    sines and cosines of the absolute link angles (:func:`absolute_angles`) already evaluated."""
    w1, w2, w3 = x[X_THETA_DOT], x[X_THETA_DOT + 1], x[X_THETA_DOT + 2]
    # relative-angle terms from the absolute ones: theta2 = phi2 - phi1, theta3 = phi3 - phi2
    cq2 = co2 * co1 + s2 * s1
    sq2 = s2 * co1 - co2 * s1
    cq3 = co3 * co2 + s3 * s2
    sq3 = s3 * co2 - co3 * s2
    # boom and arm triangles: psi = sigma theta + phi expanded, so no further trigonometry
    len_0, r0 = _triangle(P, 0, co1, s1)
    len_1, r1 = _triangle(P, 1, cq2, sq2)
    len_2, r2 = bucket_length_and_arm(P, cq3, sq3)
    share = flow_share(P, x)  # the pump's flow limit couples the three valves
    tau1 = r0 * _cylinder(P, 0, len_0, r0 * w1, x, u, dx, share)
    tau2 = r1 * _cylinder(P, 1, len_1, r1 * w2, x, u, dx, share)
    tau3 = r2 * _cylinder(P, 2, len_2, r2 * w3, x, u, dx, share)
    a1, a2, a3 = rigid_acceleration(
        P, E, s1, co1, s2, co2, s3, co3, w1, w2, w3, tau1, tau2, tau3, kx, ky, bx, by, xe, xed
    )
    dx[X_THETA] = w1
    dx[X_THETA + 1] = w2
    dx[X_THETA + 2] = w3
    dx[X_THETA_DOT] = a1
    dx[X_THETA_DOT + 1] = a2
    dx[X_THETA_DOT + 2] = a3


@kernel
def check_state(P, x):
    """Return (status, index) for a state: OK, non-finite, end stop or relief (module codes)."""
    total = 0.0
    for k in range(STATE_SIZE):
        total += x[k]
    if not math.isfinite(total):  # a NaN or an infinity anywhere makes the sum non-finite
        for k in range(STATE_SIZE):
            if not math.isfinite(x[k]):
                return NON_FINITE, k
    for i in range(3):
        low_is_zero = P[END_LOW_IS_ZERO + i] != 0.0
        if x[X_THETA + i] < P[END_LOW + i]:
            return (END_STOP_LOW if low_is_zero else END_STOP_HIGH), i
        if x[X_THETA + i] > P[END_HIGH + i]:
            return (END_STOP_HIGH if low_is_zero else END_STOP_LOW), i
        if x[X_P_HEAD + i] > P[P_RELIEF]:
            return RELIEF_HEAD, i
        if x[X_P_ROD + i] > P[P_RELIEF]:
            return RELIEF_ROD, i
    return OK, -1


@kernel
def rk4_advance(P, E, x, u, t0, h, n_sub, xe0, xed, work):
    """Advance ``x`` in place by ``n_sub`` RK4 steps of ``h`` with the command ``u`` held.

    The environment moves linearly within the interval: X_e(t) = xe0 + xed (t - t0). ``work`` is a
    (6, 18) scratch buffer. Returns (status, index, steps done); stops at the first substep whose
    state leaves the valid range.
    """
    k1 = work[0]
    k2 = work[1]
    k3 = work[2]
    k4 = work[3]
    tmp = work[4]
    xe = work[5]  # (2 used) a whole row keeps the C layout the kernels are compiled for
    for step in range(n_sub):
        t = t0 + step * h
        # the contact coefficients at the step's three distinct times (stages 2 and 3 share one)
        kx0, ky0, bx0, by0 = contact_coefficients(E, t)
        kxm, kym, bxm, bym = contact_coefficients(E, t + 0.5 * h)
        kx1, ky1, bx1, by1 = contact_coefficients(E, t + h)
        # libm's sines and cosines at the step's start; the stages rotate them (_sincos_near)
        b1, b2, b3 = absolute_angles(x)
        sb1, cb1 = math.sin(b1), math.cos(b1)
        sb2, cb2 = math.sin(b2), math.cos(b2)
        sb3, cb3 = math.sin(b3), math.cos(b3)
        for j in range(2):
            xe[j] = xe0[j] + xed[j] * (t - t0)
        derivative_with(P, E, kx0, ky0, bx0, by0, sb1, cb1, sb2, cb2, sb3, cb3, x, u, xe, xed, k1)
        for k in range(STATE_SIZE):
            tmp[k] = x[k] + 0.5 * h * k1[k]
        for j in range(2):
            xe[j] = xe0[j] + xed[j] * (t + 0.5 * h - t0)
        a1, a2, a3 = absolute_angles(tmp)
        s1, c1 = _sincos_near(a1, b1, sb1, cb1)
        s2, c2 = _sincos_near(a2, b2, sb2, cb2)
        s3, c3 = _sincos_near(a3, b3, sb3, cb3)
        derivative_with(P, E, kxm, kym, bxm, bym, s1, c1, s2, c2, s3, c3, tmp, u, xe, xed, k2)
        for k in range(STATE_SIZE):
            tmp[k] = x[k] + 0.5 * h * k2[k]
        a1, a2, a3 = absolute_angles(tmp)
        s1, c1 = _sincos_near(a1, b1, sb1, cb1)
        s2, c2 = _sincos_near(a2, b2, sb2, cb2)
        s3, c3 = _sincos_near(a3, b3, sb3, cb3)
        derivative_with(P, E, kxm, kym, bxm, bym, s1, c1, s2, c2, s3, c3, tmp, u, xe, xed, k3)
        for k in range(STATE_SIZE):
            tmp[k] = x[k] + h * k3[k]
        for j in range(2):
            xe[j] = xe0[j] + xed[j] * (t + h - t0)
        a1, a2, a3 = absolute_angles(tmp)
        s1, c1 = _sincos_near(a1, b1, sb1, cb1)
        s2, c2 = _sincos_near(a2, b2, sb2, cb2)
        s3, c3 = _sincos_near(a3, b3, sb3, cb3)
        derivative_with(P, E, kx1, ky1, bx1, by1, s1, c1, s2, c2, s3, c3, tmp, u, xe, xed, k4)
        for k in range(STATE_SIZE):
            x[k] += h / 6.0 * (k1[k] + 2.0 * k2[k] + 2.0 * k3[k] + k4[k])
        status, where = check_state(P, x)
        if status != OK:
            return status, where, step + 1
    return OK, -1, n_sub


@kernel
def store_row(table, k, row):
    """``table[k, :] = row`` without the temporary copy of numba's slice assignment (needs the NRT)."""
    for j in range(row.shape[0]):
        table[k, j] = row[j]


@_jit
def run_open_loop(P, E, x0, commands, xe, xed, t0, h, n_sub, states):
    """Open-loop run: hold ``commands[k]`` (3,) for tick k of ``n_sub`` RK4 steps of ``h``.

    ``xe``, ``xed``: (N, 2) environment position/velocity at each tick start. Writes the state at
    every tick boundary into ``states`` (N+1, 18). Returns (status, index, ticks completed,
    substeps in the last tick).
    """
    return _open_loop_ticks(
        P, E, x0.copy(), commands, xe, xed, t0, h, n_sub, states, np.zeros((6, STATE_SIZE))
    )


@kernel
def _open_loop_ticks(P, E, x, commands, xe, xed, t0, h, n_sub, states, work):
    # the tick loop of run_open_loop, on its scratch arrays (no allocation, no reference counts)
    store_row(states, 0, x)
    n_ticks = commands.shape[0]
    for k in range(n_ticks):
        status, where, done = rk4_advance(
            P, E, x, commands[k], t0 + k * n_sub * h, h, n_sub, xe[k], xed[k], work
        )
        store_row(states, k + 1, x)
        if status != OK:
            return status, where, k + 1, done
    return OK, -1, n_ticks, n_sub


@kernel
def cylinder_geometry(P, q, out_length, out_arm):
    """Cylinder lengths L (3,) [m] and moment arms r (3,) [m/rad] at joint angles ``q``."""
    ph2 = q[0] + q[1]
    ph3 = ph2 + q[2]
    s1, co1 = math.sin(q[0]), math.cos(q[0])
    s2, co2 = math.sin(ph2), math.cos(ph2)
    s3, co3 = math.sin(ph3), math.cos(ph3)
    out_length[0], out_arm[0] = _triangle(P, 0, co1, s1)
    out_length[1], out_arm[1] = _triangle(P, 1, co2 * co1 + s2 * s1, s2 * co1 - co2 * s1)
    out_length[2], out_arm[2] = bucket_length_and_arm(P, co3 * co2 + s3 * s2, s3 * co2 - co3 * s2)


@kernel
def moment_arm_derivative(P, q, out):
    """dr/dtheta (3,) [m/rad^2] at joint angles ``q``: :func:`linkage.triangle_arm_rate` for the
    triangles, :func:`linkage.fourbar_arm_rate` for the bucket."""
    ph2 = q[0] + q[1]
    s1, co1 = math.sin(q[0]), math.cos(q[0])
    s2, co2 = math.sin(ph2), math.cos(ph2)
    trig = ((co1, s1), (co2 * co1 + s2 * s1, s2 * co1 - co2 * s1))
    for i in range(2):
        ln, r = _triangle(P, i, trig[i][0], trig[i][1])
        out[i] = linkage.triangle_arm_rate(P[TRI_A2B2 + i], ln, r)
    out[2] = linkage.fourbar_arm_rate(
        P[LINK_LENGTH + 1], P[FB_CRANK], P[FB_COS_PHIK], P[FB_SIN_PHIK], P[FB_ROCKER],
        P[FB_ROCKER + 1], P[FB_BASE], P[FB_BASE + 1], P[FB_DIFF2], P[FB_LMN2], q[2],
        linkage.FD_STEP,
    )  # fmt: skip


@inline_kernel
def _tip_state(P, x):
    """Tip pose and velocity (x, y, gamma, xdot, ydot) of plant state ``x`` (Eq. 2 and J qdot)."""
    return kinematics.tip_state(P[LINK_LENGTH : LINK_LENGTH + 3], x)


@_jit
def plant_outputs(P, states, strokes, stroke_rates, tip, tip_rate):
    """Strokes, stroke rates, tip pose (x, y, gamma) and tip velocity for a record of states (N, 18)."""
    length = np.empty(3)
    arm = np.empty(3)
    for k in range(states.shape[0]):
        x = states[k]
        finite = True
        for j in range(STATE_SIZE):
            if not math.isfinite(x[j]):
                finite = False
        if not finite:
            strokes[k, :] = np.nan
            stroke_rates[k, :] = np.nan
            tip[k, :] = np.nan
            tip_rate[k, :] = np.nan
            continue
        tip[k, 0], tip[k, 1], tip[k, 2], tip_rate[k, 0], tip_rate[k, 1] = measure(
            P, x, length, arm, strokes[k], stroke_rates[k]
        )


@kernel
def measure(P, x, length, arm, strokes, stroke_rates):
    """Strokes and stroke rates (3,) of plant state ``x`` into ``strokes`` and ``stroke_rates``
    (``length``, ``arm`` (3,) scratch); returns the tip pose and velocity (x, y, gamma, xdot, ydot).
    """
    cylinder_geometry(P, x, length, arm)
    for i in range(3):
        strokes[i] = length[i] - P[LENGTH_MIN + i]
        stroke_rates[i] = arm[i] * x[X_THETA_DOT + i]
    return _tip_state(P, x)


@kernel
def supply_outputs(P, states, flow, share):
    """For a record of states (N, 18): the flow the supply delivers [m^3/s] (the valves' positive
    meter-in flows after flow sharing, min(demand, Q_max)) and the flow-sharing factor [-], into
    ``flow`` and ``share`` (N,)."""
    for k in range(states.shape[0]):
        x = states[k]
        demand = supply_demand(P, x)
        factor = flow_share(P, x)
        flow[k] = demand * factor
        share[k] = factor


@kernel
def contact_force(P, E, x, t, xe, xed, out):
    """Contact force (2,) of the tip on the environment at state ``x`` (Eq. 24 or the fixed
    ground, :func:`contact_law`), into ``out``."""
    out[0] = 0.0
    out[1] = 0.0
    if E[C_ACTIVE] == 0.0:
        return
    tip_x, tip_y, _, vx, vy = _tip_state(P, x)
    kx, ky, bx, by = contact_coefficients(E, t)
    out[0], out[1] = contact_law(E, kx, ky, bx, by, tip_x, tip_y, vx, vy, xe, xed)
