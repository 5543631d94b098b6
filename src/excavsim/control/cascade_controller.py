"""The built-in cascade (the paper's Fig. 3) as a controller of the public protocol.

:class:`CascadeController` wraps the readable Python tick :func:`excavsim.control.cascade.step`
in the protocol of :mod:`excavsim.control.protocol`, so the built-in controller plugs into the
same seam as a user's: ``excavsim.simulate(scenario, controller=CascadeController())`` is the
reference implementation of the compiled loop (``tests/test_closed_loop.py`` holds them equal),
and a user controller can delegate to it (wrap it, change its command, add a term).
"""

from __future__ import annotations

from excavsim.control import cascade
from excavsim.control.protocol import CommandKind, Observation
from excavsim.model import plant


class CascadeController:
    """The scenario's built-in cascade in Python; state ``(CascadeParams, CascadeState)``."""

    name = "cascade"
    commands = CommandKind.VALVE

    def init(self, setup) -> tuple[cascade.CascadeParams, cascade.CascadeState]:
        """The cascade's parameters from the run's setup and its bumpless initial state."""
        params = setup.params
        x0 = setup.x0
        return params, cascade.init(
            params, x0[plant.THETA], setup.u0, x0[plant.P_HEAD], x0[plant.P_ROD]
        )

    def step(self, state, observation: Observation):
        """One tick of :func:`excavsim.control.cascade.step`: valve commands, new state, and the
        tick's signals (stroke, joint and tip references, contour error, w, model force)."""
        params, memory = state
        o = observation
        r = o.reference
        meas = cascade.Measurement(
            o.t, o.q.copy(), o.p_head.copy(), o.p_rod.copy(), o.sensed_force.copy()
        )
        ref = cascade.Reference(
            r.position,
            r.velocity,
            r.acceleration,
            r.orientation,
            r.direction[0],
            r.direction[1],
            r.env_position,
            r.env_velocity,
            r.stroke,
        )
        out, memory = cascade.step(params, memory, meas, ref)
        signals = {
            "stroke_ref": out.stroke_ref,
            "stroke_rate_ref": out.stroke_rate_ref,
            "stroke_acc_ref": out.stroke_acc_ref,
            "joint_ref": out.joint_ref,
            "command": out.command_tip,
            "servo_contour_error": out.servo_contour_error,
            "adaptive_w": out.adaptive_w,
            "model_force": out.model_force,
            "force_correction": out.force_correction,
        }
        return out.u, (params, memory), signals
