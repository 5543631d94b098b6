"""Units a person reads at the edges (data files, command line), SI inside.

Each quantity kind has a table of accepted unit spellings and the factor that takes a value in that
unit to SI. Conversion happens once, when a data file is loaded.
"""

from __future__ import annotations

import math

# kind -> {unit spelling: factor to SI}
UNITS: dict[str, dict[str, float]] = {
    "length": {"m": 1.0, "mm": 1e-3, "cm": 1e-2},
    "mass": {"kg": 1.0, "t": 1e3},
    "inertia": {"kg*m^2": 1.0},
    "angle": {"rad": 1.0, "deg": math.pi / 180.0},
    "pressure": {"Pa": 1.0, "kPa": 1e3, "MPa": 1e6, "GPa": 1e9, "bar": 1e5},
    "flow": {"m^3/s": 1.0, "L/min": 1e-3 / 60.0},
    "volume": {"m^3": 1.0, "L": 1e-3, "cm^3": 1e-6},
    "leakage": {"m^3/(s*Pa)": 1.0, "L/(min*bar)": 1e-3 / 60.0 / 1e5},
    "damping": {"N*s/m": 1.0, "kN*s/m": 1e3},
    "stiffness": {"N/m": 1.0, "kN/m": 1e3},
    "force": {"N": 1.0, "kN": 1e3},
    "velocity": {"m/s": 1.0, "mm/s": 1e-3},
    "acceleration": {"m/s^2": 1.0},
    "angular_frequency": {"rad/s": 1.0, "Hz": 2.0 * math.pi},
    "voltage": {"V": 1.0},
    "per_voltage": {"1/V": 1.0},
    "time": {"s": 1.0, "ms": 1e-3},
    "dimensionless": {"-": 1.0},
    # controller gains and constants (scenario files)
    "gain_v_per_m": {"V/m": 1.0, "V/mm": 1e3},  # stroke servo K_p
    "gain_v_per_m_s": {"V/(m*s)": 1.0, "V/(mm*s)": 1e3},  # stroke servo K_i
    "time_squared": {"s^2": 1.0},  # stroke servo K_ff
    "speed_squared": {"m^2/s^2": 1.0, "(m/s)^2": 1.0},  # NPI leak constant a
    "gain_v_per_pa": {"V/Pa": 1.0, "V/MPa": 1e-6, "V/bar": 1e-5},  # pressure feedback K_pf
    "per_second": {"1/s": 1.0},  # orientation PD K_D
    "per_second_squared": {"1/s^2": 1.0},  # orientation PD K_P
}


def to_si(kind: str, value: float, unit: str) -> float:
    """Convert ``value`` given in ``unit`` (a spelling accepted for ``kind``) to SI.

    Raises ``KeyError`` naming the accepted units when ``unit`` is not one of them.
    """
    table = UNITS[kind]
    if unit not in table:
        raise KeyError(f"unit {unit!r} is not a {kind} unit; allowed: {', '.join(table)}")
    return value * table[unit]
