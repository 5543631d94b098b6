"""Valves, spools and cylinders of the three joints: the nonlinear model and its linearised view.

Paper Eqs. (5)-(14) as read by docs/basis.md §1. The simulation uses the nonlinear two-chamber
model: a critical-centre four-way valve with a smooth square-root orifice feeds the head chamber
(p1, area A1) and drains the rod chamber (p2, area A2) of each cylinder; the chambers obey
continuity with the compressibility beta and the cross-piston leakage C_tp (p1 - p2). The paper's
linear transfer functions (Eqs. 11-14) are provided for analysis and gain design only, with the
natural frequency of the two-chamber model.

Every function works element-wise on arrays of shape (3,) ordered (boom, arm, bucket), the order of
the per-joint fields of :class:`~excavsim.model.machine.Machine`; leading batch axes broadcast.

Corrections of the paper [C] and assumptions [A] (see ``docs/parts/hydraulics_environment.md``):

- [C] Eq. (8): A1 and A2 are areas, not diameters; C_tp = C_ip + C_ep / 2.
- [C] Eq. (11): the denominator is K_c + C_tp + (V_e / 4 beta) s.
- [A] The spring term K_s of Eq. (9) is zero (no elastic element acts on the rod).
- [A] K_u = K_a K_v folds the amplifier of Eq. (5) into the spool gain of Eq. (10); the spool
  position is normalised so that |x_v| = 1 is the full opening, saturated inside the valve.
- [A] The static hold: with leakage, the null-spool pressures of docs/basis.md §4.6 are not an
  equilibrium. :func:`holding_state` gives the true one, with the small spool opening that feeds
  the leakage (see its docstring).
- [C] The DC gain of G(s): the numerator K_q K_u / A_p of docs/basis.md §1.6, with the
  metering-edge gain K_q, does not give its own steady velocity gain K_q K_u / A1; G(s) here uses
  the load-flow gain K_qL = K_q A_p / A_in (A_in the meter-in area) so that s G(s) -> K_vel as
  s -> 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from excavsim.model import dynamics, linkage
from excavsim.model.hydraulic_laws import (
    chamber_volume_law,
    cylinder_force_law,
    flow_sharing_law,
    meter_in_flow_law,
    orifice_law,
    pressure_rate_law,
    shared_flow_law,
    spool_acceleration_law,
    valve_flow_law,
)
from excavsim.model.joints import JOINTS

if TYPE_CHECKING:  # a type only: the machine module imports the model
    from excavsim.model.machine import Machine

if TYPE_CHECKING:  # python-control is imported where a transfer function is built (slow import)
    import control


class Direction(StrEnum):
    """Direction of stroke motion an operating point is approached from (or a gain holds for)."""

    EXTEND = "extend"
    RETRACT = "retract"


# ---------------------------------------------------------------------------------------- valve
def orifice(dp, p_lin):
    """Smooth signed square root of the orifice law, ``f(dp) = dp / sqrt(|dp| + p_lin)``.

    Parameters
    ----------
    dp : array_like
        Pressure drop across the metering edge [Pa].
    p_lin : float or array_like
        Smoothing pressure [Pa]; below it the law turns linear so that f is C1 at zero.

    Returns
    -------
    numpy.ndarray
        f(dp) [sqrt(Pa)]: odd, strictly increasing, ``sqrt(dp)`` within a relative
        ``p_lin / (2 dp)`` for ``dp >> p_lin``.
    """
    return orifice_law.py_func(np.asarray(dp, dtype=float), p_lin)


def valve_flows(machine: Machine, spool, p1, p2):
    """Port flows of the critical-centre four-way valves (Eq. 6 before linearising).

    The valve of docs/basis.md §1.3.

    Parameters
    ----------
    machine : Machine
        Uses ``valve_coefficient`` K_v, ``supply_pressure``, ``tank_pressure``,
        ``orifice_smoothing_pressure``.
    spool : array_like, shape (3,)
        Normalised spool positions x_v [-]; saturated to [-1, 1] here (x_v_bar = sat(x_v)).
    p1, p2 : array_like, shape (3,)
        Head and rod chamber pressures [Pa].

    Returns
    -------
    q1 : numpy.ndarray, shape (3,)
        Flow into the head chamber [m^3/s].
    q2 : numpy.ndarray, shape (3,)
        Flow out of the rod chamber [m^3/s].

    Notes
    -----
    A positive spool connects supply to the head and the rod to tank, a negative one the reverse;
    the edge to tank (the meter-out edge) has ``meter_out_ratio`` r times the coefficient of the
    edge from supply (r = 1: the symmetric valve of docs/basis.md §1.3; r < 1 throttles the outflow,
    as mobile valves do against over-running loads); zero spool closes both ports (critical centre,
    no valve leakage: the valve's null flow-pressure gain is lumped into the cylinder's C_tp). A
    chamber above supply (or below tank) drives flow backwards through its edge; f keeps the sign.
    """
    return _per_element(  # the compiled core's law, per cylinder
        valve_flow_law,
        np.clip(np.asarray(spool, dtype=float), -1.0, 1.0),
        machine.valve_coefficient,
        machine.meter_out_ratio,  # the edge to tank is the meter-out edge
        machine.supply_pressure,
        machine.tank_pressure,
        p1,
        p2,
        machine.orifice_smoothing_pressure,
    )


def supply_flows(machine: Machine, spool, q1, q2):
    """The pump's flow limit with flow sharing [A] (docs/parts/hydraulics_environment.md, "Supply").

    The valves of :func:`valve_flows` demand the sum of their positive meter-in flows (the edge
    from supply: q1 for a spool >= 0, -q2 otherwise) at p_s. Up to the pump's rated flow
    ``pump_flow`` Q_max the supply is the ideal pressure source; above it every meter-in flow is
    scaled by Q_max / demand, as the compensators of a flow-sharing valve do when the pump
    saturates. ``pump_flow = 0`` is no limit (the flows come back unchanged).

    Parameters
    ----------
    machine : Machine
        Uses ``pump_flow`` Q_max.
    spool : array_like, shape (3,)
        Normalised spool positions x_v [-] (their sign picks the meter-in edge).
    q1, q2 : array_like, shape (3,)
        Port flows of :func:`valve_flows` [m^3/s].

    Returns
    -------
    q1, q2 : numpy.ndarray, shape (3,)
        The port flows after flow sharing [m^3/s].
    demand : float
        The valves' demand at p_s [m^3/s]; the supply delivers min(demand, Q_max).
    """
    spool, q1, q2 = (np.asarray(a, dtype=float) for a in (spool, q1, q2))
    meter_in = _per_element(meter_in_flow_law, spool, q1, q2)
    demand = float(np.sum(np.maximum(meter_in, 0.0)))
    if machine.pump_flow == 0.0:  # the ideal pressure source
        return q1, q2, demand
    share = flow_sharing_law(machine.pump_flow, demand)
    shared_q1, shared_q2 = _per_element(shared_flow_law, spool, q1, q2, share)
    return shared_q1, shared_q2, demand


def spool_acceleration(machine: Machine, spool, spool_rate, u):
    """Spool acceleration of the proportional valve, paper Eq. (10) with K_u = K_a K_v (Eq. 5).

    ``xdd_v = omega_v^2 (K_u u - x_v) - 2 zeta_v omega_v xd_v``

    Parameters
    ----------
    machine : Machine
        Uses ``spool_natural_frequency`` omega_v, ``spool_damping`` zeta_v, ``valve_gain`` K_u.
    spool : array_like, shape (3,)
        Normalised spool position x_v [-] (the state, not saturated).
    spool_rate : array_like, shape (3,)
        xd_v [1/s].
    u : array_like, shape (3,)
        Valve commands [V].

    Returns
    -------
    numpy.ndarray, shape (3,)
        xdd_v [1/s^2].
    """
    # Eq. (10), Eq. (5) folded into K_u
    return spool_acceleration_law.py_func(
        machine.spool_natural_frequency,
        machine.spool_damping,
        machine.valve_gain,
        np.asarray(u, dtype=float),
        np.asarray(spool, dtype=float),
        np.asarray(spool_rate, dtype=float),
    )


# ------------------------------------------------------------------------------------- cylinder
def chamber_volumes(machine: Machine, x_p):
    """Oil volumes of the head and rod chambers including hoses (docs/basis.md §1.2).

    Parameters
    ----------
    machine : Machine
        Uses ``dead_volume_head`` V01, ``dead_volume_rod`` V02, ``area_head``, ``area_rod``,
        ``stroke_max`` S.
    x_p : array_like, shape (3,)
        Strokes [m], valid in [0, S].

    Returns
    -------
    v1, v2 : numpy.ndarray, shape (3,)
        ``V1 = V01 + A1 x_p`` and ``V2 = V02 + A2 (S - x_p)`` [m^3].
    """
    return chamber_volume_law.py_func(
        machine.dead_volume_head,
        machine.dead_volume_rod,
        machine.area_head,
        machine.area_rod,
        machine.stroke_max,
        np.asarray(x_p, dtype=float),
    )


def pressure_rates(machine: Machine, x_p, xp_dot, p1, p2, q1, q2):
    """Chamber pressure rates: two-chamber continuity, paper Eq. (7) before the load-pressure form.

    ``p1' = beta / V1 (Q1 - A1 xd_p - C_tp (p1 - p2))``,
    ``p2' = beta / V2 (-Q2 + A2 xd_p + C_tp (p1 - p2))``; a rate is set to zero where the pressure
    is at or below ``minimum_pressure`` and still falling (the cavitation floor,
    docs/basis.md §1.2).

    Parameters
    ----------
    machine : Machine
        Uses ``bulk_modulus`` beta, ``leakage`` C_tp, ``minimum_pressure`` and the chamber
        geometry of :func:`chamber_volumes`.
    x_p, xp_dot : array_like, shape (3,)
        Strokes [m] and stroke rates [m/s].
    p1, p2 : array_like, shape (3,)
        Head and rod pressures [Pa].
    q1, q2 : array_like, shape (3,)
        Flow into the head and out of the rod chamber [m^3/s] (:func:`valve_flows`).

    Returns
    -------
    dp1, dp2 : numpy.ndarray, shape (3,)
        [Pa/s].

    Notes
    -----
    ``V p' / beta`` is the volume-flow balance of a fluid of constant bulk modulus: with
    ``rho ∝ exp(p / beta)`` it is exactly ``d(rho V)/dt = rho Q_net``. The leakage C_tp crosses
    the piston from head to rod (C_tp = C_ip + C_ep / 2 lumps the external part, [C] Eq. 8).
    """
    v1, v2 = chamber_volumes(machine, x_p)
    return _per_element(  # the compiled core's law (Eq. 7), per cylinder
        pressure_rate_law,
        machine.bulk_modulus,
        v1,
        v2,
        machine.area_head,
        machine.area_rod,
        machine.leakage,
        machine.minimum_pressure,
        xp_dot,
        p1,
        p2,
        q1,
        q2,
    )


def cylinder_force(machine: Machine, p1, p2, xp_dot):
    """Net rod force of each cylinder, paper Eq. (9) with K_s = 0 [A] and Coulomb friction.

    ``F = p1 A1 - p2 A2 - B_p xd_p - F_c tanh(xd_p / v_s)``

    Parameters
    ----------
    machine : Machine
        Uses ``area_head``, ``area_rod``, ``viscous_friction`` B_p, ``coulomb_friction`` F_c,
        ``friction_velocity`` v_s.
    p1, p2 : array_like, shape (3,)
        Head and rod pressures [Pa].
    xp_dot : array_like, shape (3,)
        Stroke rates [m/s].

    Returns
    -------
    numpy.ndarray, shape (3,)
        F [N], positive pushing the rod out; the joint torque is ``r * F``.
    """
    return _per_element(  # the compiled core's law (Eq. 9), per cylinder
        cylinder_force_law,
        p1,
        p2,
        machine.area_head,
        machine.area_rod,
        machine.viscous_friction,
        machine.coulomb_friction,
        1.0 / machine.friction_velocity,
        xp_dot,
    )


def _per_element(law, *args):
    """A scalar law (a kernel of :mod:`excavsim.model.hydraulic_laws`) evaluated element by
    element on its broadcast arguments: an array, or a tuple of arrays for a law with several
    results."""
    arrays = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in args))
    shape = arrays[0].shape
    values = [law(*(float(a[k]) for a in arrays)) for k in np.ndindex(shape)]
    results = np.size(values[0]) if values else np.size(law(*([1.0] * len(arrays))))
    table = np.array(values, dtype=float).reshape(shape + ((results,) if results > 1 else ()))
    return table if results == 1 else tuple(table[..., i] for i in range(results))


# --------------------------------------------------------------------------------- static hold
def static_force(machine: Machine, q):
    """Cylinder forces that hold the pose ``q`` at rest, ``F = G(q) / r(q)`` (virtual work).

    Parameters
    ----------
    machine : Machine
        The rigid-body and linkage parameters.
    q : array_like, shape (3,)
        Joint angles [rad].

    Returns
    -------
    numpy.ndarray, shape (3,)
        F [N]; friction is zero at rest, no tip force.
    """
    q = np.asarray(q, dtype=float)
    return dynamics.gravity(machine, q) / linkage.moment_arm(machine, q)


def _check_pressures(machine: Machine, context: str, force, checks) -> None:
    """Raise ``ValueError`` naming the cylinder when a pressure leaves its range.

    ``checks`` holds ``(name, pressure, lower, upper)``; the valid range is ``[lower, upper)``.
    """
    for name, p, lower, upper in checks:
        bad = ~((p >= lower) & (p < upper))
        if np.any(bad):
            i = int(np.flatnonzero(bad)[0])
            f = np.ravel(np.broadcast_to(force, np.shape(p)))[i]
            raise ValueError(
                f"{JOINTS[i % 3]} cylinder: {context} a force of {f / 1e3:.2f} kN needs {name} = "
                f"{np.ravel(p)[i] / 1e6:.3f} MPa, outside [{lower / 1e6:g}, {upper / 1e6:g}) MPa"
            )


def holding_pressures(machine: Machine, force, direction: Direction | str = Direction.EXTEND):
    """Chamber pressures at a null valve approached from steady motion without leakage.

    These are the rest pressures of docs/basis.md §4.6.

    In steady motion the two metering edges pass the flows the piston displaces, in the area ratio
    ``Q2 / Q1 = A2 / A1 = alpha``. With ``Q = K_v x_v sqrt(dp)`` this fixes the ratio of the edge
    pressure drops independently of the speed, so the limit xd_p -> 0 exists:

    With a meter-out ratio r (the edge to tank r times the edge from supply, see
    :func:`valve_flows`) read ``alpha / r`` for alpha when extending and ``alpha r`` when
    retracting; the valve of docs/basis.md §1.3 has r = 1.

    - extending, ``sqrt(p2 - p_t) = alpha sqrt(p_s - p1)``:
      ``p1 = (F + A2 p_t + A2 alpha^2 p_s) / (A1 + A2 alpha^2)``, ``p2 = p_t + alpha^2 (p_s - p1)``;
    - retracting, ``sqrt(p1 - p_t) = sqrt(p_s - p2) / alpha``:
      ``p2 = (A1 p_t + A1 p_s / alpha^2 - F) / (A2 + A1 / alpha^2)``,
      ``p1 = p_t + (p_s - p2) / alpha^2``.

    Both satisfy ``p1 A1 - p2 A2 = F`` exactly.

    Parameters
    ----------
    machine : Machine
        Uses the areas, ``supply_pressure``, ``tank_pressure``, ``minimum_pressure``,
        ``relief_pressure``.
    force : array_like, shape (3,)
        Cylinder force to hold [N] (positive pushes the rod out).
    direction : Direction or {"extend", "retract"}
        The side the rest state is approached from.

    Returns
    -------
    p1, p2 : numpy.ndarray, shape (3,)
        [Pa].

    Raises
    ------
    ValueError
        When a pressure falls below ``minimum_pressure``, above ``relief_pressure``, or the
        meter-in chamber would need supply pressure or more (the load cannot be moved that way).

    Notes
    -----
    These are the formulas of docs/basis.md §4.6: they use the pure square root (not the smooth f of
    :func:`orifice`, which differs by ``(1 + p_lin / dp)^-1/2``, under 0.4 % here) and they ignore
    leakage. With leakage C_tp they are *not* an equilibrium of :func:`pressure_rates` at zero spool:
    C_tp (p1 - p2) keeps flowing. See :func:`holding_state` for the true equilibrium.
    """
    direction = Direction(direction)
    force = np.asarray(force, dtype=float)
    a1, a2 = machine.area_head, machine.area_rod
    ps, pt = machine.supply_pressure, machine.tank_pressure
    r = machine.meter_out_ratio
    if direction is Direction.EXTEND:
        alpha2 = (a2 / (a1 * r)) ** 2  # sqrt(p2 - p_t) r = alpha sqrt(p_s - p1): Q2/Q1 = alpha
        # docs/basis.md §4.6, extension branch
        p1 = (force + a2 * pt + a2 * alpha2 * ps) / (a1 + a2 * alpha2)
        p2 = pt + alpha2 * (ps - p1)
        top1, top2 = machine.supply_pressure, machine.relief_pressure  # p1 meters in
    else:
        # docs/basis.md §4.6, retraction branch
        alpha2 = (a2 * r / a1) ** 2  # sqrt(p1 - p_t) r alpha = sqrt(p_s - p2)
        p2 = (a1 * pt + a1 * ps / alpha2 - force) / (a2 + a1 / alpha2)
        p1 = pt + (ps - p2) / alpha2
        top1, top2 = machine.relief_pressure, machine.supply_pressure  # p2 meters in
    p_min = machine.minimum_pressure
    _check_pressures(
        machine,
        f"holding from {direction.value}",
        force,
        [("p1", p1, p_min, top1), ("p2", p2, p_min, top2)],
    )
    return p1, p2


def holding_pressures_for_pose(machine: Machine, q, direction: Direction | str = Direction.EXTEND):
    """:func:`holding_pressures` for the gravity load of pose ``q``, ``F = G(q) / r(q)``.

    Parameters
    ----------
    machine : Machine
        The machine.
    q : array_like, shape (3,)
        Joint angles [rad].
    direction : Direction or {"extend", "retract"}
        The side the rest state is approached from.

    Returns
    -------
    p1, p2 : numpy.ndarray, shape (3,)
        [Pa]; the initial pressures of docs/basis.md §7.2 for ``direction = "extend"``.
    """
    return holding_pressures(machine, static_force(machine, q), direction)


class HoldingState(NamedTuple):
    """A true rest equilibrium of one pose: chamber pressures and the spool opening that holds them.

    The valve command that keeps the spool there is ``spool / K_u`` (Eq. 10 at rest).
    """

    p1: np.ndarray  # (3,) head pressure [Pa]
    p2: np.ndarray  # (3,) rod pressure [Pa]
    spool: np.ndarray  # (3,) normalised spool opening [-]


def holding_state_for_force(machine: Machine, force) -> HoldingState:
    """The rest equilibrium of the nonlinear valve-cylinder model for a cylinder force.

    At rest (xd_p = 0) the leakage C_tp (p1 - p2) crosses the piston. A critical-centre valve at
    exact null passes no flow, so ``p1' = p2' = 0`` needs ``p1 = p2``, which holds only
    ``F = (A1 - A2) p`` with ``p >= p_min``: impossible for a cylinder in tension (the arm at the
    start pose of docs/basis.md §7.2, F = -28.5 kN) or unloaded (the bucket hanging vertically).
    The equilibrium that always exists has the spool slightly open, feeding the leakage into one
    chamber and taking the same flow from the other. Equal flows through the two metering edges
    mean equal pressure drops (f is strictly increasing), ``p_s - p1 = p2 - p_t`` for either spool
    sign, so

    ``p1 = (F + A2 (p_s + p_t)) / (A1 + A2)``, ``p2 = p_s + p_t - p1``,
    ``x_v = C_tp (p1 - p2) / (K_v f(p_s - p1))`` (or ``f(p1 - p_t)`` when p1 < p2).

    That is for equal edges; with a meter-out ratio r != 1 see :func:`_unequal_edges_head_pressure`.

    This is also the limit of steady motion with leakage as xd_p -> 0 from either side (the edge
    flows A_i xd_p + C_tp dp both tend to C_tp dp), and it is the classical null pressure p_s / 2 of a
    critical-centre servo valve at mean load. It uses the smooth f of the model, so
    :func:`pressure_rates` is zero to rounding.

    Parameters
    ----------
    machine : Machine
        The hydraulic parameters.
    force : array_like, shape (3,)
        Cylinder force to hold [N].

    Returns
    -------
    HoldingState
        ``(p1, p2, spool)`` of shape (3,) each.

    Raises
    ------
    ValueError
        When a pressure leaves [p_min, p_s) or the spool would need more than full opening.
    """
    force = np.asarray(force, dtype=float)
    a1, a2 = machine.area_head, machine.area_rod
    ps, pt, p_lin = (
        machine.supply_pressure,
        machine.tank_pressure,
        machine.orifice_smoothing_pressure,
    )
    r = machine.meter_out_ratio
    equal = r == 1.0
    p1 = (force + a2 * (ps + pt)) / (a1 + a2)
    p2 = ps + pt - p1
    if not np.all(equal):  # unequal edges: equal flows no longer mean equal drops
        p1 = np.where(equal, p1, _unequal_edges_head_pressure(machine, force))
        p2 = np.where(equal, p2, (a1 * p1 - force) / a2)
    p_min = machine.minimum_pressure
    _check_pressures(
        machine, "holding at rest", force, [("p1", p1, p_min, ps), ("p2", p2, p_min, ps)]
    )
    leak = machine.leakage * (p1 - p2)
    edge = np.where(leak >= 0.0, orifice(ps - p1, p_lin), r * orifice(p1 - pt, p_lin))
    spool = leak / (machine.valve_coefficient * edge)
    if np.any(np.abs(spool) >= 1.0):
        i = int(np.flatnonzero(np.abs(spool) >= 1.0)[0])
        raise ValueError(
            f"{JOINTS[i % 3]} cylinder: holding at rest needs spool {np.ravel(spool)[i]:.3f}, beyond full opening"
        )
    return HoldingState(p1, p2, spool)


def _unequal_edges_head_pressure(machine: Machine, force: np.ndarray) -> np.ndarray:
    """Head pressure of the rest equilibrium when the metering edges differ (r != 1).

    The leakage flow enters through one edge and leaves through the other: for p1 >= p2 (spool
    open positive) ``f(p_s - p1) = r f(p2 - p_t)``, for p1 < p2 ``f(p_s - p2) = r f(p1 - p_t)``,
    with ``p2 = (A1 p1 - F) / A2``. Both sides are strictly decreasing in p1, so each case has one
    root, found by bisection to the last bit; the case whose root has its own sign of p1 - p2
    holds (with r = 1 both give p_s - p1 = p2 - p_t).
    """
    a1, a2, r = machine.area_head, machine.area_rod, machine.meter_out_ratio
    ps, pt, p_lin = (
        machine.supply_pressure,
        machine.tank_pressure,
        machine.orifice_smoothing_pressure,
    )

    def rod(p1):
        return (a1 * p1 - force) / a2

    def head_fed(p1):  # supply -> head, rod -> tank
        return orifice(ps - p1, p_lin) - r * orifice(rod(p1) - pt, p_lin)

    def rod_fed(p1):  # supply -> rod, head -> tank
        return orifice(ps - rod(p1), p_lin) - r * orifice(p1 - pt, p_lin)

    fed_head = _decreasing_root(head_fed, -2.0 * ps, 3.0 * ps)
    fed_rod = _decreasing_root(rod_fed, -2.0 * ps, 3.0 * ps)
    return np.where(fed_head >= rod(fed_head), fed_head, fed_rod)


def _decreasing_root(g, lo: float, hi: float) -> np.ndarray:
    """Root of the elementwise strictly decreasing ``g`` on [lo, hi], by bisection (64 halvings:
    below 1e-10 of the bracket, the last bit of a pressure)."""
    lo_a = np.full(3, lo)
    hi_a = np.full(3, hi)
    for _ in range(64):
        mid = 0.5 * (lo_a + hi_a)
        above = g(mid) > 0.0  # the root lies above mid
        lo_a = np.where(above, mid, lo_a)
        hi_a = np.where(above, hi_a, mid)
    return 0.5 * (lo_a + hi_a)


def holding_state(machine: Machine, q) -> HoldingState:
    """:func:`holding_state_for_force` for the gravity load of pose ``q``, ``F = G(q) / r(q)``.

    Parameters
    ----------
    machine : Machine
        The machine.
    q : array_like, shape (3,)
        Joint angles [rad].

    Returns
    -------
    HoldingState
        Pressures [Pa] and spool [-] with which the arm stays exactly still at ``q`` (spool rate 0,
        command ``spool / K_u``).
    """
    return holding_state_for_force(machine, static_force(machine, q))


# ---------------------------------------------------------------------------- linearised view
def equivalent_volume(area_head, area_rod, v1, v_t):
    """Equivalent cylinder volume of paper Eq. (8) [C] (A1, A2 areas).

    ``V_e = 2 V_t (eta^2 + (V1 / V_t)(1 - eta^2)) / (1 + eta^2)``, ``eta = A2 / A1``.

    Parameters
    ----------
    area_head, area_rod : array_like
        A1, A2 [m^2].
    v1 : array_like
        Head-chamber volume [m^3].
    v_t : array_like
        Total volume [m^3].

    Returns
    -------
    numpy.ndarray
        V_e [m^3]; equal to V_t for a symmetric cylinder (eta = 1) at any V1.
    """
    eta2 = (np.asarray(area_rod, dtype=float) / np.asarray(area_head, dtype=float)) ** 2
    v_t = np.asarray(v_t, dtype=float)
    return (
        2.0 * v_t * (eta2 + np.asarray(v1, dtype=float) / v_t * (1.0 - eta2)) / (1.0 + eta2)
    )  # Eq. (8)


def hydraulic_frequency(area_head, area_rod, v1, v2, bulk_modulus, mass):
    """Natural frequency of a mass on two oil springs, ``omega_h^2 = beta/M (A1^2/V1 + A2^2/V2)``.

    Exact for the linearised two-chamber model without damping; for A1 = A2 = A_p and
    V1 = V2 = V_t / 2 it equals Eq. (12)'s ``A_p sqrt(4 beta / (V_t M))``.

    Parameters
    ----------
    area_head, area_rod : array_like
        A1, A2 [m^2].
    v1, v2 : array_like
        Chamber volumes [m^3].
    bulk_modulus : float
        beta [Pa].
    mass : array_like
        Mass on the rod [kg].

    Returns
    -------
    numpy.ndarray
        omega_h [rad/s].
    """
    a1 = np.asarray(area_head, dtype=float)
    a2 = np.asarray(area_rod, dtype=float)
    return np.sqrt(bulk_modulus / np.asarray(mass, dtype=float) * (a1 * a1 / v1 + a2 * a2 / v2))


@dataclass(frozen=True)
class Linearisation:
    """Linear valve-cylinder model of one joint at rest at a pose (docs/basis.md §1.6, Eqs. 6-14).

    Pressure gains are per unit of normalised spool, so K_q is in [m^3/s].
    """

    joint: int  # 0 boom, 1 arm, 2 bucket
    direction: Direction  # side the operating point is approached from; K_q, p1, p2 belong to it
    force: float  # static cylinder force G/r [N]
    p1: float  # head pressure at the operating point [Pa], the rest limit of docs/basis.md §4.6
    p2: float  # rod pressure [Pa]
    stroke: float  # x_p [m]
    v1: float  # head-chamber volume [m^3]
    v2: float  # rod-chamber volume [m^3]
    area_head: float  # A1 [m^2]
    area_rod: float  # A2 [m^2]
    K_q: float  # meter-in edge flow gain K_v sqrt(p_s - p_in) [m^3/s], docs/basis.md §1.6
    K_qL: float  # load-flow gain (Q1 + Q2)/2 per spool = K_q A_p / A_in [m^3/s]
    K_c: float  # valve flow-pressure gain at null, 0 for a critical centre [m^3/(s Pa)]
    K_ce: float  # K_c + C_tp [m^3/(s Pa)]
    A_p: float  # (A1 + A2) / 2, Eq. (8) [m^2]
    V_t: float  # V1 + V2, total oil volume under compression [m^3] [A]
    V_e: float  # Eq. (8) [C] [m^3]
    M_eq: float  # D_ii / r_i^2, joint inertia reflected to the rod [kg]
    omega_h: float  # two-chamber hydraulic natural frequency [rad/s]
    omega_h_eq12: float  # Eq. (12)'s A_p sqrt(4 beta / (V_e M_eq)), for comparison [rad/s]
    zeta_h: float  # docs/basis.md §1.6 [-]
    omega_v: float  # spool natural frequency [rad/s]
    zeta_v: float  # spool damping [-]
    K_u: float  # spool per volt [1/V]
    K_vel_extend: (
        float  # steady stroke speed per volt extending, K_v sqrt(p_s - p1*) K_u / A1 [m/(s V)]
    )
    K_vel_retract: (
        float  # retracting, K_v sqrt(p_s - p2*) K_u / A2 at the retraction state [m/(s V)]
    )

    @property
    def K_vel(self) -> float:
        """Steady velocity gain in :attr:`direction` [m/(s V)] (= s G(s) at s = 0)."""
        return self.K_vel_extend if self.direction is Direction.EXTEND else self.K_vel_retract


def _joint_index(joint: int | str) -> int:
    if isinstance(joint, str):
        if joint not in JOINTS:
            raise ValueError(f"joint {joint!r}: not one of {', '.join(JOINTS)}")
        return JOINTS.index(joint)
    if joint not in (0, 1, 2):
        raise ValueError(f"joint {joint!r}: must be 0, 1, 2 or one of {', '.join(JOINTS)}")
    return int(joint)


def linearise(
    machine: Machine, joint: int | str, q, direction: Direction | str = Direction.EXTEND
) -> Linearisation:
    """Linearise one joint's valve and cylinder about the spool at null at pose ``q``.

    Parameters
    ----------
    machine : Machine
        The machine.
    joint : int or str
        0, 1, 2 or "boom", "arm", "bucket".
    q : array_like, shape (3,)
        Joint angles [rad]; the other joints only set the load and the inertia D_ii.
    direction : Direction or {"extend", "retract"}
        Which metering edge the flow gain K_q belongs to; the operating pressures are the limits
        of docs/basis.md §4.6 from that side (:func:`holding_pressures`).

    Returns
    -------
    Linearisation

    Notes
    -----
    K_q uses the pure square root of docs/basis.md §1.6. K_vel_extend and K_vel_retract are the
    steady gains of each direction, each at its own steady pressures; the "retracting" numbers of
    docs/basis.md §9.5 instead evaluate sqrt(p_s - p2) at the *extension* state (see the docs).
    """
    i = _joint_index(joint)
    direction = Direction(direction)
    q = np.asarray(q, dtype=float)
    force = static_force(machine, q)
    pe1, pe2 = holding_pressures(machine, force, Direction.EXTEND)
    pr1, pr2 = holding_pressures(machine, force, Direction.RETRACT)
    x_p = linkage.stroke(machine, q)
    v1, v2 = chamber_volumes(machine, x_p)
    a1, a2 = float(machine.area_head[i]), float(machine.area_rod[i])
    ps = machine.supply_pressure
    kv, ku = float(machine.valve_coefficient[i]), float(machine.valve_gain[i])
    beta = machine.bulk_modulus
    a_p = 0.5 * (a1 + a2)  # Eq. (8)
    k_q_ext = kv * math.sqrt(ps - pe1[i])
    k_q_ret = kv * math.sqrt(ps - pr2[i])
    if direction is Direction.EXTEND:
        p1, p2, k_q, a_in = pe1[i], pe2[i], k_q_ext, a1
    else:
        p1, p2, k_q, a_in = pr1[i], pr2[i], k_q_ret, a2
    r = linkage.moment_arm(machine, q)[i]
    m_eq = float(dynamics.mass_matrix(machine, q)[i, i] / r**2)
    v_t = float(v1[i] + v2[i])
    v_e = float(equivalent_volume(a1, a2, v1[i], v_t))
    k_ce = 0.0 + float(machine.leakage[i])  # K_c = 0 at a critical-centre null
    b_p = float(machine.viscous_friction[i])
    zeta_h = k_ce / a_p * math.sqrt(beta * m_eq / v_t) + b_p / (4.0 * a_p) * math.sqrt(
        v_t / (beta * m_eq)
    )
    return Linearisation(
        joint=i,
        direction=direction,
        force=float(force[i]),
        p1=float(p1),
        p2=float(p2),
        stroke=float(x_p[i]),
        v1=float(v1[i]),
        v2=float(v2[i]),
        area_head=a1,
        area_rod=a2,
        K_q=k_q,
        K_qL=k_q * a_p / a_in,
        K_c=0.0,
        K_ce=k_ce,
        A_p=a_p,
        V_t=v_t,
        V_e=v_e,
        M_eq=m_eq,
        omega_h=float(hydraulic_frequency(a1, a2, v1[i], v2[i], beta, m_eq)),
        omega_h_eq12=a_p * math.sqrt(4.0 * beta / (v_e * m_eq)),  # Eq. (12)
        zeta_h=zeta_h,
        omega_v=float(machine.spool_natural_frequency[i]),
        zeta_v=float(machine.spool_damping[i]),
        K_u=ku,
        K_vel_extend=k_q_ext * ku / a1,
        K_vel_retract=k_q_ret * ku / a2,
    )


def _second_order(omega: float, zeta: float) -> control.TransferFunction:
    """``s^2 / omega^2 + 2 zeta s / omega + 1``."""
    import control

    return control.tf([1.0 / omega**2, 2.0 * zeta / omega, 1.0], [1.0])


def valve_transfer_function(machine: Machine, joint: int | str) -> control.TransferFunction:
    """Z2(s) = X_v / U of paper Eq. (13): ``K_u / (s^2/omega_v^2 + 2 zeta_v s/omega_v + 1)`` [1/V]."""
    i = _joint_index(joint)
    w, z = float(machine.spool_natural_frequency[i]), float(machine.spool_damping[i])
    den = _second_order(w, z)
    import control

    return control.tf(
        [float(machine.valve_gain[i])],
        den.num[0][0],
        inputs="u",
        outputs="x_v",
        name=f"Z2_{JOINTS[i]}",
    )


def _cylinder_tf(lin: Linearisation) -> control.TransferFunction:
    den = np.polymul(_second_order(lin.omega_h, lin.zeta_h).num[0][0], [1.0, 0.0])
    import control

    return control.tf(
        [lin.K_qL / lin.A_p], den, inputs="x_v", outputs="x_p", name=f"Z1_{JOINTS[lin.joint]}"
    )


def cylinder_transfer_function(
    machine: Machine, joint: int | str, pose, direction: Direction | str = Direction.EXTEND
) -> control.TransferFunction:
    """Z1(s) = X_p / X_v of paper Eq. (12) with the two-chamber omega_h [m per unit spool].

    ``Z1 = (K_qL / A_p) / (s (s^2/omega_h^2 + 2 zeta_h s/omega_h + 1))``; Eq. (12)'s small term
    B_p K_ce / A_p^2 in the constant coefficient is dropped, as in the paper. See :func:`linearise`.
    """
    return _cylinder_tf(linearise(machine, joint, pose, direction))


def transfer_function(
    machine: Machine, joint: int | str, pose, direction: Direction | str = Direction.EXTEND
) -> control.TransferFunction:
    """G(s) = X_p / U = Z1(s) Z2(s), paper Eq. (14) [m/V].

    Parameters
    ----------
    machine : Machine
        The machine.
    joint : int or str
        0, 1, 2 or "boom", "arm", "bucket".
    pose : array_like, shape (3,)
        Joint angles [rad] of the operating point.
    direction : Direction or {"extend", "retract"}
        Metering edge and operating pressures of the flow gain.

    Returns
    -------
    control.TransferFunction
        Input ``u`` [V], output ``x_p`` [m]; a pole at 0, the hydraulic pair (omega_h, zeta_h) and
        the spool pair (omega_v, zeta_v); ``s G(s) -> K_vel`` as s -> 0. For gain limits and Bode
        plots only: the simulation uses the nonlinear model.
    """
    i = _joint_index(joint)
    g = _cylinder_tf(linearise(machine, i, pose, direction)) * valve_transfer_function(machine, i)
    import control

    return control.tf(g.num[0][0], g.den[0][0], inputs="u", outputs="x_p", name=f"G_{JOINTS[i]}")
