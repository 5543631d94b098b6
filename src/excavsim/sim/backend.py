"""Which implementation runs a simulation."""

from __future__ import annotations

import enum
import importlib.util


class Backend(enum.Enum):
    """Which implementation runs a simulation.

    ``COMPILED`` (the default): numba throughout. ``REFERENCE``: the readable Python
    implementation of what ``COMPILED`` compiles, kept to check it: in the open loop the numpy
    plant derivative (:func:`excavsim.model.plant.derivative`) with RK4 in numpy; in the closed
    loop the Python controller tick (:func:`excavsim.control.cascade.step`) at every control
    period, with the compiled plant between ticks.
    """

    COMPILED = "compiled"
    REFERENCE = "reference"


def default_backend() -> Backend:
    """The backend every run uses: compiled once the compiled loop exists, else the reference.

    The one place this choice is made (the CLI and the paper reproduction call it).
    """
    found = importlib.util.find_spec("excavsim.sim.compiled_loop")
    return Backend.COMPILED if found else Backend.REFERENCE
