"""Cylinder stroke servo: the nonlinear PI of Eq. (15) and its linear PI baseline.

One law per cylinder, vectorised over the cylinders (shape (n,), ordered boom, arm, bucket). Each
control tick k, with period delta [s] (docs/basis.md §5, Eq. (15) written in full):

    e_k     = x_pd - x_p                                   stroke error [m]
    edot_k  = (e_k - e_{k-1}) / delta                      error rate [m/s]; 0 on the first tick
    I_k     = (I_{k-1} + e_k delta + K_ff xdd_pd delta) * a / (a + edot_k^2)      # Eq. (15)
    u_k     = sat(K_p e_k + K_i I_k + u_ff + u_pf, +-u_max)  valve command [V]

``u_pf`` is the optional dynamic pressure feedback [A] (:mod:`~excavsim.control.pressure_feedback`,
0 unless ``pressure_feedback_gain`` is set); the anti-windup rule below sees the total command.

The factor ``a / (a + edot^2)`` is applied once per tick, so the integral leaks at a rate of about
``edot^2 / (a delta)`` while the error moves fast and integrates normally while it moves slowly. The
linear PI baseline is the same law without the factor (``a = inf``), with the same K_p, K_i, K_ff.

Corrections and choices (see docs/parts/controllers.md):

* [C] The paper's Eq. (15) names two different constants K_a (the amplifier gain of Eq. (10) and
  this gain). Here the integrator gain on the reference acceleration is ``K_ff`` [s^2]; it acts on
  the *stroke* acceleration ``xdd_pd`` (the paper writes the joint acceleration), so
  ``K_i K_ff xd_pd`` is a velocity feed-forward in volts.
* First tick: there is no e_{k-1}, so edot = 0 (no leak). This avoids a spurious leak from an
  arbitrary initial "previous error".
* Anti-windup (conditional integration): the candidate integral I_k is rejected (I_k = I_{k-1},
  neither integration nor leak) when the command it gives is saturated and has the sign of the
  error, i.e. when integrating would push further into saturation. The factor is written
  ``1 / (1 + edot^2 / a)`` so that ``a = inf`` gives exactly 1.

The law is written once, for one cylinder, as the compiled kernel :func:`servo_law`; :func:`step`
(the Python path, all cylinders) and the compiled loop both call it.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from excavsim.control.pressure_feedback import pressure_feedback_law
from excavsim.model.kernel import kernel


def _frozen_array(value, n: int | None = None) -> np.ndarray:
    a = np.array(value, dtype=float)
    if n is not None:
        a = np.broadcast_to(a, (n,)).copy()
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class StrokeServoParams:
    """Gains of the per-cylinder stroke PI (Eq. 15); arrays of shape (n,), one entry per cylinder.

    Parameters
    ----------
    proportional_gain : (n,) K_p [V/m]
    integral_gain : (n,) K_i [V/(m s)]
    feedforward_gain : (n,) K_ff [s^2], gain of the reference stroke acceleration inside the
        integral (the paper's second K_a, renamed [C]). Choose ``1 / (K_i K_vel)`` for a unit
        velocity feed-forward (docs/basis.md §5); 0 when a separate ``u_ff`` is used.
    leak_constant : (n,) a [(m/s)^2] of the factor ``a / (a + edot^2)``; ``inf`` gives linear PI.
    period : control period delta [s].
    max_command : u_max [V], the command is saturated to +-u_max.
    pressure_feedback_gain : (n,) K_pf [V/Pa] of the dynamic pressure feedback
        (:mod:`~excavsim.control.pressure_feedback`) [A]; 0 (the default) turns it off.
    pressure_feedback_cutoff : omega_pf [rad/s], the corner of its high-pass.

    Scalars are broadcast to ``n_cylinders`` entries (3 by default).
    """

    proportional_gain: np.ndarray
    integral_gain: np.ndarray
    feedforward_gain: np.ndarray
    leak_constant: np.ndarray
    period: float
    max_command: float
    n_cylinders: int = 3
    pressure_feedback_gain: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    pressure_feedback_cutoff: float = 0.0

    def __post_init__(self) -> None:
        n = self.n_cylinders
        for name in (
            "proportional_gain",
            "integral_gain",
            "feedforward_gain",
            "leak_constant",
            "pressure_feedback_gain",
        ):
            value = _frozen_array(getattr(self, name), n)
            object.__setattr__(self, name, value)
            if np.any(np.isnan(value)):
                raise ValueError(f"StrokeServoParams.{name}: NaN")
        if not np.all(self.leak_constant > 0.0):
            raise ValueError("StrokeServoParams.leak_constant: a must be > 0 (inf for linear PI)")
        if not (math.isfinite(self.period) and self.period > 0.0):
            raise ValueError(f"StrokeServoParams.period: must be > 0 s, got {self.period}")
        if not self.max_command > 0.0:
            raise ValueError(
                f"StrokeServoParams.max_command: must be > 0 V, got {self.max_command}"
            )
        if not (
            math.isfinite(self.pressure_feedback_cutoff) and self.pressure_feedback_cutoff >= 0
        ):
            raise ValueError(
                "StrokeServoParams.pressure_feedback_cutoff: must be >= 0 rad/s, got "
                f"{self.pressure_feedback_cutoff}"
            )

    @property
    def is_linear(self) -> bool:
        """True when every leak constant is infinite (the linear PI baseline)."""
        return bool(np.all(np.isinf(self.leak_constant)))

    def linear(self) -> StrokeServoParams:
        """The linear PI baseline: same K_p, K_i, K_ff, period and saturation, with ``a = inf``."""
        return dataclasses.replace(self, leak_constant=np.full(self.n_cylinders, math.inf))


class StrokeServoState(NamedTuple):
    """Memory of the stroke PI between ticks.

    Attributes
    ----------
    integral : (n,) I_{k-1} [m s], the (leaky) integral of Eq. (15)
    previous_error : (n,) e_{k-1} [m]
    primed : False before the first tick (no e_{k-1} yet, so edot = 0 on that tick)
    pressure_lowpass : (n,) l_{k-1} [Pa], the low-passed load pressure of the dynamic pressure
        feedback (set to the first reading on the first tick)
    """

    integral: np.ndarray
    previous_error: np.ndarray
    primed: bool
    pressure_lowpass: np.ndarray = np.zeros(3)


def init(params: StrokeServoParams, integral: np.ndarray | None = None) -> StrokeServoState:
    """State before the first tick: integral ``integral`` (default 0) [m s], no previous error.

    Parameters
    ----------
    params : the servo gains (gives the number of cylinders)
    integral : (n,) initial integral [m s]; 0 suits a critical-centre valve holding at null.
    """
    n = params.n_cylinders
    i0 = np.zeros(n) if integral is None else np.array(integral, dtype=float).reshape(n)
    return StrokeServoState(
        integral=i0, previous_error=np.zeros(n), primed=False, pressure_lowpass=np.zeros(n)
    )


def leak_factor(error_rate: np.ndarray, leak_constant: np.ndarray) -> np.ndarray:
    """The per-tick integral factor ``a / (a + edot^2)`` of Eq. (15), written ``1/(1 + edot^2/a)``.

    Parameters
    ----------
    error_rate : (n,) edot [m/s]
    leak_constant : (n,) a [(m/s)^2]; ``inf`` gives 1 (linear PI)

    Returns
    -------
    (n,) factor in (0, 1] [-]
    """
    return 1.0 / (1.0 + error_rate * error_rate / leak_constant)


def step(
    params: StrokeServoParams,
    state: StrokeServoState,
    stroke_reference: np.ndarray,
    stroke: np.ndarray,
    stroke_reference_acceleration: np.ndarray,
    feedforward_command: np.ndarray | float = 0.0,
    load_pressure: np.ndarray | None = None,
) -> tuple[np.ndarray, StrokeServoState]:
    """One control tick of the stroke PI (Eq. 15), for all cylinders at once.

    Parameters
    ----------
    params : gains, period and saturation
    state : memory from the previous tick (:func:`init` before the first)
    stroke_reference : (n,) x_pd [m]
    stroke : (n,) measured x_p [m]
    stroke_reference_acceleration : (n,) xdd_pd [m/s^2], enters the integral through K_ff
    feedforward_command : (n,) or scalar u_ff [V] added before saturation (TDE feed-forward,
        docs/basis.md §4.6); 0 by default
    load_pressure : (n,) measured p_L = p1 - (A2/A1) p2 [Pa] of the dynamic pressure feedback
        (:func:`~excavsim.control.pressure_feedback.load_pressure`); None: 0 (feedback off)

    Returns
    -------
    command : (n,) valve command u_k [V], within +-u_max
    state : the memory for the next tick
    """
    error = np.asarray(stroke_reference, dtype=float) - np.asarray(stroke, dtype=float)
    n = params.n_cylinders
    acc = np.broadcast_to(np.asarray(stroke_reference_acceleration, dtype=float), (n,))
    ff = np.broadcast_to(np.asarray(feedforward_command, dtype=float), (n,))
    p_load = np.zeros(n) if load_pressure is None else np.asarray(load_pressure, dtype=float)
    command = np.empty(n)
    integral = np.empty(n)
    lowpass = np.empty(n)
    for i in range(n):
        u_pf, lowpass[i] = pressure_feedback_law(
            float(p_load[i]),
            float(state.pressure_lowpass[i]),
            bool(state.primed),
            float(params.pressure_feedback_gain[i]),
            float(params.pressure_feedback_cutoff),
            float(params.period),
        )
        u_ff = float(ff[i])
        if params.pressure_feedback_gain[i] != 0.0:  # off: bitwise the servo without it
            u_ff += u_pf
        command[i], integral[i] = servo_law(
            float(error[i]),
            float(state.previous_error[i]),
            bool(state.primed),
            float(state.integral[i]),
            float(params.proportional_gain[i]),
            float(params.integral_gain[i]),
            float(params.feedforward_gain[i]),
            float(params.leak_constant[i]),
            float(acc[i]),
            u_ff,
            float(params.period),
            float(params.max_command),
        )
    return command, StrokeServoState(
        integral=integral, previous_error=error, primed=True, pressure_lowpass=lowpass
    )


@kernel
def servo_law(
    error,
    previous_error,
    primed,
    integral,
    kp,
    ki,
    kff,
    leak,
    stroke_acc,
    feedforward,
    delta,
    u_max,
):
    """Eq. (15) for one cylinder: ``(command, integral)`` after this tick (module docstring).

    ``error`` e_k = x_pd - x_p [m]; ``previous_error`` e_{k-1} (unused before the first tick,
    ``primed`` False: edot = 0); ``integral`` I_{k-1} [m s]; gains K_p [V/m], K_i [V/(m s)],
    K_ff [s^2]; ``leak`` a [(m/s)^2] (inf: linear PI); ``stroke_acc`` xdd_pd [m/s^2];
    ``feedforward`` u_ff [V]; ``delta`` [s]; ``u_max`` [V].
    """
    rate = (error - previous_error) / delta if primed else 0.0
    factor = 1.0 / (1.0 + rate * rate / leak)  # a / (a + edot^2), 1 for a = inf
    candidate = (integral + error * delta + kff * stroke_acc * delta) * factor  # Eq. (15) [C]
    u_candidate = kp * error + ki * candidate + feedforward
    # anti-windup: hold I when the command is saturated and the error pushes the same way
    if not (abs(u_candidate) > u_max and np.sign(error) == np.sign(u_candidate)):
        integral = candidate
    u = kp * error + ki * integral + feedforward
    return min(max(u, -u_max), u_max), integral
