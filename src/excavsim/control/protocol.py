"""The controller seam: what a controller sees at a tick, what it may command, and its protocol.

A controller is any object with

* ``commands``: what its command means, a :class:`CommandKind` (or its value: ``"valve"``,
  ``"stroke"``, ``"tip"``); default ``"valve"`` when the attribute is missing;
* ``init(setup) -> state``: its initial state, from the run's setup (an
  ``excavsim.sim.closed_loop.Setup``: ``setup.scenario``, ``setup.scenario.machine``,
  ``setup.params.period`` the control period [s], ``setup.t`` the tick times, ``setup.x0`` the
  initial plant state, ``setup.u0`` the holding command [V], ``setup.stroke_ref`` the scenario's
  stroke references per tick, ``setup.ref_position`` its tip references per tick, ...);
* ``step(state, observation) -> (command, new_state)``: one control tick. It may also return
  ``(command, new_state, signals)`` with ``signals`` a mapping of names to numbers (or short
  arrays) recorded at this tick: names of the built-in tick outputs
  (:data:`excavsim.control.tick_outputs.TICK_OUTPUTS`, e.g. ``stroke_ref``) fill those
  signals, other names become extra signals of the result, with units from the controller's
  optional ``signal_units`` mapping.

State is explicit: the simulator keeps it and hands it back, so a controller object holds only
its parameters and one object can drive several runs. The command is held over the control
period (zero-order hold) while the compiled plant advances between ticks.

``command`` by kind: ``"valve"``, three valve voltages [V] (saturated at the machine's
``max_command``, as a valve driver does); ``"stroke"``, three cylinder stroke references [m] for
the built-in stroke servos (Eq. 15); ``"tip"``, a tip reference for the built-in cascade: the
position (x, y) [m], or (x, y, xdot, ydot, xddot, yddot) with its velocity and acceleration.
"""

from __future__ import annotations

import enum
from typing import Any, Protocol, runtime_checkable

import numpy as np

from excavsim.model import plant
from excavsim.model.layout import Field, Layout


class CommandKind(enum.Enum):
    """What a command means (see the module docstring)."""

    VALVE = "valve"  # three valve voltages [V]
    STROKE = "stroke"  # three stroke references [m] for the built-in servos
    TIP = "tip"  # a tip reference for the built-in cascade


class ControllerError(ValueError):
    """A user controller that failed: the message names the controller and the tick."""


#: The measured signals of an :class:`Observation`: the layout of its ``measured`` block (columns
#: named as the signals of a result: ``stroke_boom``, ``tip_x``, ``tip_gamma``, ``force_y``, ...).
MEASURED = Layout(
    "measured signals",
    (
        Field("stroke", 3, "m", "cylinder stroke x_p = L(theta) - L_min"),
        Field("stroke_rate", 3, "m/s", "stroke rate r(theta) theta_dot"),
        Field("tip", 2, "m", "tip position (x, y) (Eq. 2)"),
        Field("tip_gamma", 1, "rad", "bucket orientation gamma, right after tip (Eq. 2)"),
        Field("tip_velocity", 2, "m/s", "tip velocity J_xy theta_dot"),
        Field("force", 2, "N", "contact force of the tip on the environment (true)"),
        Field("sensed_force", 2, "N", "that force as the scenario's [force_sensor] gives it"),
    ),
)
_STROKE = MEASURED.offset("stroke")
_STROKE_RATE = MEASURED.offset("stroke_rate")
_TIP = MEASURED.offset("tip")
assert MEASURED.offset("tip_gamma") == _TIP + 2  # Observation.tip is the pose (x, y, gamma)
_TIP_VELOCITY = MEASURED.offset("tip_velocity")
_FORCE = MEASURED.offset("force")
_SENSED_FORCE = MEASURED.offset("sensed_force")


class TaskReference:
    """The scenario's task at one tick (SI): the tip reference and the environment, or strokes.

    ``position``, ``velocity``, ``acceleration`` (2,) of the tip reference X_r; ``orientation``
    gamma_r [rad] (NaN in a stroke-step task); ``direction`` (2,) the path's direction cosines
    (C_x, C_y) of Eq. 16; ``env_position``, ``env_velocity`` (2,) where the spring-damper
    environment is; ``stroke`` (3,) the stroke references of a stroke-step task (NaN otherwise);
    ``desired_force`` (2,) F_d [N].
    """

    __slots__ = (
        "position",
        "velocity",
        "acceleration",
        "orientation",
        "direction",
        "env_position",
        "env_velocity",
        "stroke",
        "desired_force",
    )

    def __init__(
        self,
        position,
        velocity,
        acceleration,
        orientation,
        direction,
        env_position,
        env_velocity,
        stroke,
        desired_force,
    ):
        self.position = position
        self.velocity = velocity
        self.acceleration = acceleration
        self.orientation = orientation
        self.direction = direction
        self.env_position = env_position
        self.env_velocity = env_velocity
        self.stroke = stroke
        self.desired_force = desired_force


class Observation:
    """What a controller sees at tick ``k`` (time ``t`` [s]), before its command acts.

    ``state`` is the full plant state (18,) in the layout of
    :data:`excavsim.model.plant_state.PLANT_STATE`; the properties are named views of it
    (``q``, ``qd``, ``p_head``, ``p_rod``, ``spool``, ``spool_rate``, each (3,) per joint) and
    of the measured signals (:data:`MEASURED`: ``stroke``, ``stroke_rate`` (3,) [m, m/s], ``tip`` (3,) x, y, gamma
    [m, m, rad], ``tip_velocity`` (2,) [m/s], ``force`` (2,) the contact force of the tip on the
    environment [N], ``sensed_force`` (2,) that force as the scenario's force sensor gives it, with
    its noise and filter, or estimated from the pressures: :mod:`excavsim.control.force_sensing`;
    the built-in cascade uses it). ``reference`` is the scenario's task at this tick (:class:`TaskReference`).
    The arrays belong to the observation: a controller may keep them.
    """

    __slots__ = ("k", "t", "state", "measured", "reference")

    def __init__(self, k: int, t: float, state, measured, reference: TaskReference):
        self.k = k
        self.t = t
        self.state = state
        self.measured = measured  # laid out by MEASURED
        self.reference = reference

    @property
    def q(self) -> np.ndarray:
        return self.state[plant.THETA]

    @property
    def qd(self) -> np.ndarray:
        return self.state[plant.THETA_DOT]

    @property
    def p_head(self) -> np.ndarray:
        return self.state[plant.P_HEAD]

    @property
    def p_rod(self) -> np.ndarray:
        return self.state[plant.P_ROD]

    @property
    def spool(self) -> np.ndarray:
        return self.state[plant.SPOOL]

    @property
    def spool_rate(self) -> np.ndarray:
        return self.state[plant.SPOOL_RATE]

    @property
    def stroke(self) -> np.ndarray:
        return self.measured[_STROKE : _STROKE + 3]

    @property
    def stroke_rate(self) -> np.ndarray:
        return self.measured[_STROKE_RATE : _STROKE_RATE + 3]

    @property
    def tip(self) -> np.ndarray:
        return self.measured[_TIP : _TIP + 3]  # tip and tip_gamma, one pose

    @property
    def tip_velocity(self) -> np.ndarray:
        return self.measured[_TIP_VELOCITY : _TIP_VELOCITY + 2]

    @property
    def force(self) -> np.ndarray:
        return self.measured[_FORCE : _FORCE + 2]

    @property
    def sensed_force(self) -> np.ndarray:
        return self.measured[_SENSED_FORCE : _SENSED_FORCE + 2]


@runtime_checkable
class Controller(Protocol):
    """A controller (see the module docstring for ``commands`` and the optional extras)."""

    def init(self, setup: Any) -> Any:
        """The controller's initial state for a run."""
        ...

    def step(self, state: Any, observation: Observation) -> tuple:
        """One tick: ``(command, new_state)`` or ``(command, new_state, signals)``."""
        ...


#: The command kinds' values, as messages list them.
COMMAND_VALUES = ", ".join(repr(k.value) for k in CommandKind)


def to_command_kind(value) -> CommandKind | None:
    """The :class:`CommandKind` ``value`` names (a kind or its text), ``None`` when it names none."""
    try:
        return CommandKind(value.value if isinstance(value, CommandKind) else value)
    except ValueError:
        return None


def command_kind(controller: object) -> CommandKind:
    """The :class:`CommandKind` a controller declares (``"valve"`` when it declares none)."""
    declared = getattr(controller, "commands", CommandKind.VALVE)
    kind = to_command_kind(declared)
    if kind is None:
        raise ControllerError(
            f"controller {controller_name(controller)}: commands = {declared!r}; "
            f"allowed: {COMMAND_VALUES}"
        )
    return kind


def controller_name(controller: object) -> str:
    """How messages name a controller: its ``name`` attribute, else its class."""
    name = getattr(controller, "name", None)
    return str(name) if isinstance(name, str) and name else type(controller).__name__
