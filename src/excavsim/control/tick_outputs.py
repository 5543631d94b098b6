"""What the controller records at every control tick: the layout of its output row.

Both loops (the Python controller and the compiled one) fill one row of this layout per tick;
``excavsim.sim.closed_loop.assemble`` turns the columns into named signals with these units.
"""

from __future__ import annotations

from excavsim.model.layout import Field, Layout

TICK_OUTPUTS = Layout(
    "controller tick outputs",
    (
        Field("u", 3, "V", "valve command, saturated"),
        Field("stroke_ref", 3, "m", "cylinder stroke reference of the servo"),
        Field("stroke_rate_ref", 3, "m/s", "stroke rate reference (feed-forward)"),
        Field("stroke_acc_ref", 3, "m/s^2", "stroke acceleration reference (K_ff term of Eq. 15)"),
        Field("joint_ref", 3, "rad", "joint reference after contour compensation (Eq. 18)"),
        Field("command", 2, "m", "commanded tip position X_c (model or admittance)"),
        Field("servo_contour_error", 1, "m", "contour error of the machine against X_c (Eq. 16)"),
        Field("adaptive_w", 2, "m/s", "adaptive offset w of the impedance law (Eq. 21)"),
        Field("model_force", 2, "N", "contact force on the reference model (paper architecture)"),
        Field("force", 2, "N", "the machine's contact force on the environment (true)"),
        Field("sensed_force", 2, "N", "the contact force the controller got (force sensor)"),
        Field("force_correction", 2, "N", "Delta, the outer force loop's correction of F_d"),
    ),
)
#: The column names of the output row, in order.
OUTPUT_COLUMNS = tuple(TICK_OUTPUTS.columns())
