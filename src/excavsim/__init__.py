"""excavsim: electro-hydraulic excavators and their position, contour and force control.

The public API, re-exported here; everything else is reachable through its module
(``excavsim.model.kinematics``, ``excavsim.control.servo``, ...).

>>> import excavsim
>>> result = excavsim.simulate(excavsim.load_scenario("step-arm"))
>>> result.ok, result.units["stroke_arm"]
(True, 'm')
"""

from excavsim.batch import sweep
from excavsim.closed_loop import simulate
from excavsim.machine import Machine, MachineError
from excavsim.model.plant import Backend
from excavsim.open_loop import simulate_open_loop
from excavsim.result import Result, Stop, StopCause
from excavsim.scenario import Scenario, ScenarioError, builtin_scenarios, load_scenario

__all__ = [
    "Backend",
    "Machine",
    "MachineError",
    "Result",
    "Scenario",
    "ScenarioError",
    "Stop",
    "StopCause",
    "builtin_scenarios",
    "load_scenario",
    "simulate",
    "simulate_open_loop",
    "sweep",
]
__version__ = "0.1.0"
