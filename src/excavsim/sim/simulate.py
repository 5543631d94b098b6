"""``simulate(scenario)``: a scenario's whole closed loop, with its built-in controller or yours."""

from __future__ import annotations

from excavsim.control.cascade_controller import CascadeController
from excavsim.sim import closed_loop, compiled_loop
from excavsim.sim.backend import Backend
from excavsim.sim.result import Result
from excavsim.sim.simulator import run_controller


def simulate(scenario, backend: Backend = Backend.COMPILED, controller=None) -> Result:
    """Run a scenario's closed loop; every signal recorded at every control tick, with units.

    ``controller``: ``None`` runs the scenario's built-in cascade, compiled (``backend``
    ``COMPILED``, the fast path: the whole loop in numba) or in Python (``REFERENCE``: the
    readable :class:`~excavsim.control.cascade_controller.CascadeController`); any object of the
    protocol of :mod:`excavsim.control.protocol` runs instead, in Python at every control period
    with the compiled plant between ticks (a bad controller raises
    :class:`~excavsim.control.protocol.ControllerError` naming it and the tick).

    A run that leaves the valid range (NaN, a cylinder end stop, a pressure above relief, a tip
    pose out of reach) stops there: ``result.stop`` says when, where and why, and the record ends
    at that tick.
    """
    setup = closed_loop.build(scenario)
    if controller is None and backend is Backend.COMPILED:
        states, outputs, status, where, ticks = compiled_loop.run(setup)
        return closed_loop.assemble(setup, states, outputs, status, where, ticks, backend)
    if controller is None:
        controller = CascadeController()
    return run_controller(setup, controller, backend)
