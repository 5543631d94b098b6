"""The machine as the compiled plant core reads it: the layout of the flat parameter block ``P``.

:mod:`excavsim.model.compiled_plant` takes a :class:`~excavsim.model.machine.Machine` as one flat
float64 array (a tuple of arrays costs reference counting on every access); :data:`PLANT_PARAMS`
declares it, field by field with its unit and the paper's equation (docs/basis.md §1-§2 where the
paper has none), and :func:`core_params` packs a machine into it by name. The core's integer
offsets (``LINK_LENGTH = PLANT_PARAMS.offset("link_length")``, ...) come from this layout.

Besides the machine's own numbers the block holds what the derivative would otherwise recompute
at every call: the sines and cosines of the fixed linkage angles, the rigid-body shorthand of
docs/basis.md §2 (d_i, k_a, k_b, k_c and the gravity coefficients), a^2 + b^2 and 2ab of the
triangles, the four-bar's squared lengths and 1/v_s; and the end-stop angles of the valid range
(:func:`excavsim.model.plant.end_stop_angles`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from excavsim.model import dynamics, linkage
from excavsim.model.layout import Field, Layout

if TYPE_CHECKING:  # a type only: the machine module imports the model
    from excavsim.model.machine import Machine

_TRIANGLES = ("boom", "arm")  # the two triangle linkages (the bucket has the four-bar)
_ARM_FRAME = ("u", "v")  # the four-bar's points, arm frame (origin J2, u toward J3)

PLANT_PARAMS = Layout(
    "plant parameters",
    (
        Field("gravity", 1, "m/s^2", "g, along -y (Eq. 3, G)"),
        Field("link_length", 3, "m", "l_i, joint to joint and arm joint to tip (Eq. 2)"),
        Field("link_mass", 3, "kg", "m_i (Eq. 3, D and G)"),
        Field("com_distance", 3, "m", "c_i, joint i to the link's centre of mass (Eq. 3)"),
        Field("link_inertia", 3, "kg*m^2", "I_i about the centre of mass (Eq. 3, D)"),
        Field("area_head", 3, "m^2", "A1, head side, n pi D_h^2 / 4 (Eqs. 7, 9)"),
        Field("area_rod", 3, "m^2", "A2, rod side, n pi (D_h^2 - D_r^2) / 4 (Eqs. 7, 9)"),
        Field("stroke_max", 3, "m", "S, the full stroke (rod-chamber volume of Eq. 7)"),
        Field("cylinder_length_min", 3, "m", "L_min, pin-to-pin length at zero stroke"),
        Field("dead_volume_head", 3, "m^3", "V01, head-chamber dead volume (Eq. 7)"),
        Field("dead_volume_rod", 3, "m^3", "V02, rod-chamber dead volume (Eq. 7)"),
        Field("leakage", 3, "m^3/(s*Pa)", "C_tp, cross-piston leakage (Eq. 7)"),
        Field("viscous_friction", 3, "N*s/m", "B_p (Eq. 9)"),
        Field("coulomb_friction", 3, "N", "F_c of F_c tanh(xdot_p / v_s) (Eq. 9)"),
        Field("friction_velocity", 3, "m/s", "v_s of tanh(xdot_p / v_s) (Eq. 9)"),
        Field("valve_coefficient", 3, "m^3/(s*Pa^0.5)", "K_v = Q_N / sqrt(dp_N), meter-in edge"),
        Field("spool_natural_frequency", 3, "rad/s", "omega_v (Eq. 10)"),
        Field("spool_damping", 3, "-", "zeta_v (Eq. 10)"),
        Field("valve_gain", 3, "1/V", "K_u = K_a K_v, spool per volt (Eqs. 5, 10)"),
        Field("bulk_modulus", 1, "Pa", "beta (Eq. 7)"),
        Field("supply_pressure", 1, "Pa", "p_s (docs/basis.md §1)"),
        Field("tank_pressure", 1, "Pa", "p_t (docs/basis.md §1)"),
        Field("relief_pressure", 1, "Pa", "a chamber above it leaves the valid range"),
        Field("orifice_smoothing_pressure", 1, "Pa", "p_lin of dp / sqrt(|dp| + p_lin)"),
        Field("minimum_pressure", 1, "Pa", "p_min, the chamber pressure floor"),
        Field("triangle_pin_a", 2, "m", "a of L = sqrt(a^2 + b^2 - 2ab cos psi)", _TRIANGLES),
        Field("triangle_pin_b", 2, "m", "b of the triangle", _TRIANGLES),
        Field("triangle_direction", 2, "-", "sigma of psi = sigma theta + phi, +-1", _TRIANGLES),
        Field("triangle_cos_pin_angle", 2, "-", "cos phi of the triangle", _TRIANGLES),
        Field("triangle_sin_pin_angle", 2, "-", "sin phi of the triangle", _TRIANGLES),
        Field("fourbar_base", 2, "m", "bucket cylinder base C", _ARM_FRAME),
        Field("fourbar_rocker_pivot", 2, "m", "rocker pivot M relative to J3", _ARM_FRAME),
        Field("fourbar_crank_length", 1, "m", "l_K, J3 to K"),
        Field("fourbar_cos_crank_angle", 1, "-", "cos phi_K"),
        Field("fourbar_sin_crank_angle", 1, "-", "sin phi_K"),
        Field("fourbar_link_length", 1, "m", "l_KN"),
        Field("fourbar_rocker_length", 1, "m", "l_MN"),
        Field("end_stop_low", 3, "rad", "joint angle of the end stop below the declared range"),
        Field("end_stop_high", 3, "rad", "joint angle of the end stop above the declared range"),
        Field("end_stop_low_is_zero", 3, "-", "1.0 where the lower end stop is stroke 0"),
        Field(
            "inertia_diagonal",
            3,
            "kg*m^2",
            "d1, d2, d3 of D (Eq. 3, docs/basis.md §2)",
            ("d1", "d2", "d3"),
        ),  # fmt: skip
        Field(
            "inertia_coupling",
            3,
            "kg*m^2",
            "k_a, k_b, k_c of D and h (Eq. 3, docs/basis.md §2)",
            ("ka", "kb", "kc"),
        ),  # fmt: skip
        Field(
            "gravity_coefficient",
            3,
            "N*m",
            "g(m1 c1 + (m2 + m3) l1), g(m2 c2 + m3 l2), g m3 c3 of G (Eq. 3)",
        ),  # fmt: skip
        Field("triangle_a2_plus_b2", 2, "m^2", "a^2 + b^2 of the triangle", _TRIANGLES),
        Field("triangle_2ab", 2, "m^2", "2 a b of the triangle", _TRIANGLES),
        Field("fourbar_length_difference2", 1, "m^2", "l_MN^2 - l_KN^2"),
        Field("fourbar_rocker_length2", 1, "m^2", "l_MN^2"),
        Field("inverse_friction_velocity", 3, "s/m", "1 / v_s (Eq. 9)"),
        Field("meter_out_ratio", 3, "-", "r, meter-out edge's K_v over the meter-in edge's"),
        Field("pump_flow", 1, "m^3/s", "Q_max, the pump's rated flow; 0: no limit (ideal p_s)"),
    ),
)


def plant_values(
    machine: Machine, end_stops: tuple[np.ndarray, np.ndarray, np.ndarray]
) -> dict[str, object]:
    """Every field of :data:`PLANT_PARAMS` for a machine (and its end-stop angles), by name."""
    f = machine
    low, high, low_is_zero = end_stops
    rb = dynamics.rigid_body_constants(machine)
    tri = linkage.triangle_constants(machine)
    fb = linkage.fourbar_constants(machine)
    return {
        "gravity": f.gravity,
        "link_length": f.link_length,
        "link_mass": f.link_mass,
        "com_distance": f.com_distance,
        "link_inertia": f.link_inertia,
        "area_head": f.area_head,
        "area_rod": f.area_rod,
        "stroke_max": f.stroke_max,
        "cylinder_length_min": f.cylinder_length_min,
        "dead_volume_head": f.dead_volume_head,
        "dead_volume_rod": f.dead_volume_rod,
        "leakage": f.leakage,
        "viscous_friction": f.viscous_friction,
        "coulomb_friction": f.coulomb_friction,
        "friction_velocity": f.friction_velocity,
        "valve_coefficient": f.valve_coefficient,
        "spool_natural_frequency": f.spool_natural_frequency,
        "spool_damping": f.spool_damping,
        "valve_gain": f.valve_gain,
        "bulk_modulus": f.bulk_modulus,
        "supply_pressure": f.supply_pressure,
        "tank_pressure": f.tank_pressure,
        "relief_pressure": f.relief_pressure,
        "orifice_smoothing_pressure": f.orifice_smoothing_pressure,
        "minimum_pressure": f.minimum_pressure,
        "triangle_pin_a": f.triangle_pin_a,
        "triangle_pin_b": f.triangle_pin_b,
        "triangle_direction": f.triangle_direction,
        "triangle_cos_pin_angle": tri[:, 3],
        "triangle_sin_pin_angle": tri[:, 4],
        "fourbar_base": f.fourbar_base,
        "fourbar_rocker_pivot": f.fourbar_rocker_pivot,
        "fourbar_crank_length": f.fourbar_crank_length,
        "fourbar_cos_crank_angle": fb[2],
        "fourbar_sin_crank_angle": fb[3],
        "fourbar_link_length": f.fourbar_link_length,
        "fourbar_rocker_length": f.fourbar_rocker_length,
        "end_stop_low": low,
        "end_stop_high": high,
        "end_stop_low_is_zero": low_is_zero,
        "inertia_diagonal": (rb.d1, rb.d2, rb.d3),
        "inertia_coupling": (rb.k_a, rb.k_b, rb.k_c),
        "gravity_coefficient": (rb.g1, rb.g2, rb.g3),
        "triangle_a2_plus_b2": tri[:, 0],
        "triangle_2ab": tri[:, 1],
        "fourbar_length_difference2": fb[8],
        "fourbar_rocker_length2": fb[9],
        "inverse_friction_velocity": 1.0 / np.asarray(f.friction_velocity),
        "meter_out_ratio": f.meter_out_ratio,
        "pump_flow": f.pump_flow,
    }


def core_params(
    machine: Machine, end_stops: tuple[np.ndarray, np.ndarray, np.ndarray]
) -> np.ndarray:
    """Pack a :class:`Machine` (and its end-stop angles, see plant.end_stop_angles) into ``P``."""
    P = PLANT_PARAMS.pack(plant_values(machine, end_stops), fill=np.nan, complete=True)
    assert np.all(np.isfinite(P)), "a machine parameter of the compiled core is not finite"
    return P
