"""The plant: 18-state excavator model, its readable numpy reference and the compiled RK4 core.

State layout (18 values, SI):

====== ======================== ==========
slice  quantity                 unit
====== ======================== ==========
0:3    theta (boom, arm, bucket) rad
3:6    theta dot                rad/s
6:9    p1, head chambers        Pa
9:12   p2, rod chambers         Pa
12:15  x_v, normalised spools   -
15:18  x_v dot                  1/s
====== ======================== ==========

Strokes and stroke rates are algebraic (rigid links): x_p = L(theta) - L_min, xdot_p = r theta dot.
The equations: rigid-body dynamics (Eq. 3), cylinder force (Eq. 9), two-chamber continuity (Eq. 7
in two-chamber form), critical-centre valve, the supply (a flow-limited pump with flow sharing, or
the ideal pressure source), spool (Eqs. 5, 10), contact (Eq. 24).

Two compositions of the same laws: :func:`derivative` composes the readable model modules'
numpy functions (kinematics, dynamics, linkage, hydraulics) and takes contact models written in
Python; :mod:`excavsim.model.compiled_plant` composes the same law kernels in scalar numba code,
for speed. Both are integrated by fixed-step RK4 with the valve command held over each control
period (``control_period = n_sub * plant_step``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np

from excavsim.model import compiled_plant, dynamics, hydraulics, kinematics, linkage, plant_params
from excavsim.model.joints import JOINTS
from excavsim.model.plant_state import PLANT_STATE
from excavsim.model.valid_range import Stop, StopCause

if TYPE_CHECKING:  # a type only: the machine module imports the model
    from excavsim.model.machine import Machine

STATE_SIZE = compiled_plant.STATE_SIZE


def _slice(name: str) -> slice:
    start = PLANT_STATE.offset(name)
    return slice(start, start + PLANT_STATE.field(name).size)


THETA = _slice("theta")
THETA_DOT = _slice("theta_dot")
P_HEAD = _slice("p_head")
P_ROD = _slice("p_rod")
SPOOL = _slice("spool")
SPOOL_RATE = _slice("spool_rate")


def pack_state(
    q, qd, p_head, p_rod, spool=(0.0, 0.0, 0.0), spool_rate=(0.0, 0.0, 0.0)
) -> np.ndarray:
    """Assemble the (18,) state from its parts (each (3,), SI)."""
    return np.concatenate([q, qd, p_head, p_rod, spool, spool_rate]).astype(float)


# --------------------------------------------------------------------------- reference derivative
def derivative(
    machine: Machine,
    x: np.ndarray,
    u: np.ndarray,
    t: float = 0.0,
    contact=None,
    env_position: np.ndarray | None = None,
    env_velocity: np.ndarray | None = None,
) -> np.ndarray:
    """dx/dt of the 18-state plant, composed from the model modules (the readable reference).

    Parameters
    ----------
    x : (18,) state (layout in the module docstring).
    u : (3,) valve commands [V].
    t : time [s], for time-varying contact parameters.
    contact : a contact model with ``force(t, x, xdot, x_env, xdot_env) -> (2,)`` or ``None``
        (free space); ``env_position``/``env_velocity`` (2,) locate the environment [m, m/s].
    """
    q, qd = x[THETA], x[THETA_DOT]
    p1, p2, spool, spool_rate = x[P_HEAD], x[P_ROD], x[SPOOL], x[SPOOL_RATE]
    x_p = linkage.stroke(machine, q)
    r = linkage.moment_arm(machine, q)
    xp_dot = r * qd
    q1, q2 = hydraulics.valve_flows(machine, spool, p1, p2)
    q1, q2, _ = hydraulics.supply_flows(machine, spool, q1, q2)  # the pump's flow limit
    dp1, dp2 = hydraulics.pressure_rates(machine, x_p, xp_dot, p1, p2, q1, q2)
    tau = r * hydraulics.cylinder_force(machine, p1, p2, xp_dot)  # virtual work: tau = r F
    tip_force = np.zeros(2)
    if contact is not None:
        tip = kinematics.forward(machine, q)[:2]
        tip_rate = kinematics.jacobian(machine, q)[:2] @ qd
        tip_force = np.asarray(
            contact.force(t, tip, tip_rate, env_position, env_velocity), dtype=float
        )
    qdd = dynamics.acceleration(machine, q, qd, tau, tip_force)
    spool_acc = hydraulics.spool_acceleration(machine, spool, spool_rate, u)
    return np.concatenate([qd, qdd, dp1, dp2, spool_rate, spool_acc])


def rk4_step(
    f: Callable[[float, np.ndarray], np.ndarray], t: float, x: np.ndarray, h: float
) -> np.ndarray:
    """One classical Runge-Kutta step of ``dx/dt = f(t, x)``."""
    k1 = f(t, x)
    k2 = f(t + 0.5 * h, x + 0.5 * h * k1)
    k3 = f(t + 0.5 * h, x + 0.5 * h * k2)
    k4 = f(t + h, x + h * k3)
    return x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


# --------------------------------------------------------------------------- valid range
def end_stop_angles(machine: Machine) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Joint angles at which each cylinder reaches stroke 0 or S.

    Returns ``(low, high, low_is_zero)``, each (3,): the end-stop angle below and above the declared
    joint range [rad], and 1.0 where the lower angle is the stroke-0 end. Found by root finding on
    :func:`linkage.stroke` outside the declared range (the geometry is checked at load time to keep
    the stroke inside [0, S] within the range, and monotonic across it). Cached on the geometry
    and the joint ranges: a sweep over masses or hydraulics finds them once.
    """
    key = (linkage.geometry_key(machine), machine.joint_min.tobytes(), machine.joint_max.tobytes())
    found = _END_STOPS.get(key)
    if found is None:
        if len(_END_STOPS) >= 256:
            _END_STOPS.clear()
        found = _END_STOPS[key] = _find_end_stops(machine)
    return tuple(a.copy() for a in found)  # type: ignore[return-value]


_END_STOPS: dict[tuple, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}


def _find_end_stops(machine: Machine) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    low, high, low_is_zero = np.empty(3), np.empty(3), np.empty(3)
    mid = 0.5 * (machine.joint_min + machine.joint_max)

    def stroke_of(i: int, angle: float) -> float:
        q = mid.copy()
        q[i] = angle
        return float(linkage.stroke(machine, q)[i])

    for i in range(3):
        lo, hi = machine.joint_min[i], machine.joint_max[i]
        increasing = stroke_of(i, hi) > stroke_of(i, lo)
        low_is_zero[i] = 1.0 if increasing else 0.0
        ends = (0.0, machine.stroke_max[i]) if increasing else (machine.stroke_max[i], 0.0)
        if i < 2:  # triangles: the law of cosines inverts in closed form
            low[i], high[i] = (linkage.triangle_angle(machine, i, s, clamp=True) for s in ends)
            continue
        low[i] = _bracket_root(_stroke_gap(stroke_of, i, ends[0]), lo, -1.0)
        high[i] = _bracket_root(_stroke_gap(stroke_of, i, ends[1]), hi, +1.0)
    return low, high, low_is_zero


def _stroke_gap(
    stroke_of: Callable[[int, float], float], i: int, target: float
) -> Callable[[float], float]:
    """angle -> stroke of cylinder i at that angle minus ``target`` [m]."""
    return lambda angle: stroke_of(i, angle) - target


def _bracket_root(f: Callable[[float], float], start: float, direction: float) -> float:
    """Root of f beyond ``start`` in ``direction``, searched in 0.5-deg steps up to 45 deg."""
    step = math.radians(0.5)
    a, fa = start, f(start)
    for _ in range(90):
        b = a + direction * step
        try:
            fb = f(b)
        except ValueError:  # four-bar no longer closes: the end stop is before this angle
            return a
        if fa == 0.0 or fa * fb < 0.0:
            return _bisect(f, a, fa, b)
        a, fa = b, fb
    return a


def _bisect(f: Callable[[float], float], a: float, fa: float, b: float) -> float:
    """The sign change of f in the 0.5-deg bracket [a, b] (f(a) = fa), to the last bit.

    Plain bisection, 60 halvings at most, rather than scipy's brentq: this runs in every sweep
    worker and importing scipy.optimize costs ~0.3 s there.
    """
    if fa == 0.0:
        return a
    for _ in range(60):
        mid = 0.5 * (a + b)
        if mid in (a, b):
            break
        fm = f(mid)
        if fm == 0.0:
            return mid
        if (fm < 0.0) == (fa < 0.0):
            a, fa = mid, fm
        else:
            b = mid
    return 0.5 * (a + b)


@lru_cache(maxsize=64)
def _compiled(machine: Machine) -> np.ndarray:
    return plant_params.core_params(machine, end_stop_angles(machine))


def compiled_params(machine: Machine) -> np.ndarray:
    """The machine packed for the compiled core (plant_params.PLANT_PARAMS; cached per Machine)."""
    return _compiled(machine)


#: The plant state's fields in words, for a stop's message.
_STATE_WORDS = {
    "theta": "joint angle",
    "theta_dot": "joint rate",
    "p_head": "head-chamber pressure",
    "p_rod": "rod-chamber pressure",
    "spool": "spool position",
    "spool_rate": "spool rate",
}
_CYLINDER_END = {
    compiled_plant.END_STOP_LOW: "stroke 0 (fully retracted)",
    compiled_plant.END_STOP_HIGH: "stroke S (fully extended)",
}


def stop_from_status(
    machine: Machine, status: int, where: int, time: float, x: np.ndarray
) -> Stop | None:
    """Translate a core status code into a :class:`Stop` (``None`` for OK)."""
    if status == compiled_plant.OK:
        return None
    if status == compiled_plant.UNREACHABLE:
        return Stop(
            time,
            StopCause.UNREACHABLE,
            "the controller's tip command",
            "inverse kinematics has no solution",
        )
    if status == compiled_plant.NON_FINITE:
        field = PLANT_STATE.fields[where // 3]  # every field has one float per joint
        return Stop(
            time,
            StopCause.NON_FINITE,
            f"{JOINTS[where % 3]} {_STATE_WORDS[field.name]} ({field.name})",
            f"{x[where]} {field.unit}; it must be finite",
        )
    joint = JOINTS[where]
    if status in _CYLINDER_END:
        low, high, low_is_zero = end_stop_angles(machine)
        at_low = (status == compiled_plant.END_STOP_LOW) == bool(low_is_zero[where])
        limit = low[where] if at_low else high[where]
        return Stop(
            time,
            StopCause.END_STOP,
            f"{joint} cylinder at {_CYLINDER_END[status]}",
            f"theta = {math.degrees(x[where]):.2f} deg, {'below' if at_low else 'above'} its "
            f"end-stop angle {math.degrees(limit):.2f} deg",
        )
    chamber, index = (
        ("head", P_HEAD.start + where)
        if status == compiled_plant.RELIEF_HEAD
        else ("rod", P_ROD.start + where)
    )
    return Stop(
        time,
        StopCause.RELIEF,
        f"{joint} cylinder {chamber} chamber",
        f"{x[index] / 1e5:.1f} bar > relief {machine.relief_pressure / 1e5:.1f} bar",
    )


# --------------------------------------------------------------------------- initial state
def holding_state(machine: Machine, q: np.ndarray) -> np.ndarray:
    """The (18,) state at rest at pose ``q`` with the pressures and spool offsets that hold it."""
    p1, p2, spool = hydraulics.holding_state(machine, np.asarray(q, dtype=float))
    return pack_state(q, np.zeros(3), p1, p2, spool, np.zeros(3))


def holding_command(machine: Machine, x: np.ndarray) -> np.ndarray:
    """Valve command [V] that keeps the spools of state ``x`` where they are (x_v = K_u u)."""
    return x[SPOOL] / machine.valve_gain


def contact_params(contact) -> np.ndarray:
    """The flat contact array of the compiled core for a contact model (None: free space).

    A :class:`~excavsim.model.environment.FixedGround` packs its own block; any other model is a
    spring-damper (its ``coefficients()``)."""
    from excavsim.model.environment import FixedGround, FreeSpace

    if contact is None or isinstance(contact, FreeSpace):
        return compiled_plant.free_space()
    if isinstance(contact, FixedGround):
        return contact.block()
    c = contact.coefficients()
    return compiled_plant.contact_params(tuple(c.stiffness), tuple(c.damping), c.unilateral)
