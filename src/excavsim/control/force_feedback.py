"""The machine's measured force in the loop of the paper architecture: an outer integral on F_d.

In the ``paper`` architecture (Mode B, docs/basis.md §4.8) the impedance law (Eqs. 20-21) acts on a
rigid-body reference model, so it tracks F_d on the *model's* contact force; the machine follows
the model's motion and its own contact force differs by K_e times the following error (and by
everything the model does not know). The outer loop closes on the machine's measured force
F_m (the force sensor's reading, :mod:`excavsim.control.force_sensing`): the model is asked for

    F_d,model,k = F_d + Delta_k,     Delta_{k+1} = clip(Delta_k + k_F delta (F_d - F_m,k), +-|F_d|)

per axis, an integral of the machine's force error with gain k_F [1/s]. At low frequency the
machine's force follows the model's, which follows F_d,model, so the loop is an integrator with
crossover near k_F; k_F is chosen well below the model force loop's and the servo's bandwidth
(docs/parts/controllers.md gives the margins). The correction is limited to |F_d| per axis (the
model is never asked for more than twice F_d nor for a force of the other sign), which also stops
it winding up while the tip is out of contact. k_F = 0 switches the loop off.
"""

from __future__ import annotations

from excavsim.model.kernel import kernel


@kernel
def force_correction_law(correction, desired, measured, gain, delta):
    """Delta_{k+1} of one axis [N] from Delta_k, F_d, the measured F_m,k [N], k_F [1/s], delta [s]."""
    limit = abs(desired)
    new = correction + gain * delta * (desired - measured)
    return min(max(new, -limit), limit)
