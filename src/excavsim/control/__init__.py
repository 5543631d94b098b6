"""Controllers: explicit state in, (command, state) out.

Each controller module has a frozen parameter class, a NamedTuple state and the pure functions
``init(...) -> state`` and ``step(params, state, measurement..., reference...)``, which returns
``(command, state)``; call them through the module (``servo.step``, ``impedance.step``,
``tde.step``).

* :mod:`~excavsim.control.servo` - nonlinear PI and linear PI stroke control (Eq. 15)
* :mod:`~excavsim.control.contour` - contour error and compensation (Eqs. 16-18)
* :mod:`~excavsim.control.impedance` - force-tracking admittance with adaptive law (Eqs. 19-21)
* :mod:`~excavsim.control.tde` - time-delay estimation (Eqs. 4, 22) and Eq. (23)
"""

from excavsim.control import contour, impedance, servo, tde
from excavsim.control.contour import (
    ContourError,
    contour_compensation,
    contour_error_components,
    contour_error_from_reference,
    contour_normal,
    line_contour_error,
    path_direction,
    polyline_contour_error,
)
from excavsim.control.impedance import (
    ImpedanceParams,
    ImpedanceState,
    ideal_tracking_polynomial,
    position_control_acceleration,
)
from excavsim.control.servo import StrokeServoParams, StrokeServoState, leak_factor
from excavsim.control.tde import (
    TDEStability,
    TimeDelayParams,
    TimeDelayState,
    check_tde_stability,
    joint_acceleration_command,
    scaled_diagonal_estimate,
    tde_spectral_radius,
)

__all__ = [
    "ContourError",
    "ImpedanceParams",
    "ImpedanceState",
    "StrokeServoParams",
    "StrokeServoState",
    "TDEStability",
    "TimeDelayParams",
    "TimeDelayState",
    "check_tde_stability",
    "contour",
    "contour_compensation",
    "contour_error_components",
    "contour_error_from_reference",
    "contour_normal",
    "ideal_tracking_polynomial",
    "impedance",
    "joint_acceleration_command",
    "leak_factor",
    "line_contour_error",
    "path_direction",
    "polyline_contour_error",
    "position_control_acceleration",
    "scaled_diagonal_estimate",
    "servo",
    "tde",
    "tde_spectral_radius",
]
