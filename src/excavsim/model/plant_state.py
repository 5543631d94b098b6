"""The plant's state: the layout of the 18 floats the integrators advance (SI).

Everything a restart needs is in it, the spool rates included: a run continued from a state that
lost its spool rates would start the valves from rest and give different dynamics.
"""

from __future__ import annotations

from excavsim.model.layout import Field, Layout

PLANT_STATE = Layout(
    "plant state",
    (
        Field("theta", 3, "rad", "joint angle (boom, arm, bucket), Eq. 1"),
        Field("theta_dot", 3, "rad/s", "joint rate"),
        Field("p_head", 3, "Pa", "head-chamber pressure p1, Eq. 7"),
        Field("p_rod", 3, "Pa", "rod-chamber pressure p2, Eq. 7"),
        Field("spool", 3, "-", "normalised spool position x_v, Eqs. 5 and 10"),
        Field("spool_rate", 3, "1/s", "spool rate dx_v/dt, Eq. 10"),
    ),
)
#: The state's column names (theta_boom, ..., spool_rate_bucket), in state order.
STATE_COLUMNS = tuple(PLANT_STATE.columns())
