"""Figures of merit of a run (docs/basis.md §8), as functions of plain arrays.

Conventions: ``t`` is an increasing (N,) time array [s]; signals are (N,) or (N, k) arrays sampled
at ``t`` (one column per axis or cylinder). A ``window`` (t_start, t_end) [s] keeps the samples with
t_start <= t <= t_end; ``None`` keeps all. Averages are time averages computed with the trapezoidal
rule, (1/T) integral(...) dt over the kept samples, so they do not depend on the sampling being
uniform; on a uniform grid they equal the sample means up to the end-point weights.

* RMS over a window: sqrt((1/T) integral e^2 dt).
* Running RMS: sqrt((1/t) integral_0^t e^2 dt), t measured from the first sample.
* Settling time: the time after the step from which the response stays within +-band * |step| of the
  final value (2 % and 5 % bands in docs/basis.md §8.2), the last exit from the band located by
  linear interpolation between samples.
* Overshoot: the largest excursion beyond the final value in the direction of the step, in % of the
  step.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from excavsim.control.contour import polyline_contour_error


class Window:
    """The samples of a time array ``t`` that fall in ``window`` (t_start, t_end) [s] (None: all
    of them), found and checked once: the time means and RMS of any number of signals sampled at
    ``t`` over it. What :func:`rms`, :func:`mean` and the other figures here compute for one
    signal; every ``window`` argument of this module also takes a Window made for the same ``t``,
    so the figures of one run find their window once (analysis.scoring).

    Raises ``ValueError`` for a ``t`` that is not one-dimensional and strictly increasing, and for
    a window with no samples."""

    def __init__(self, t, window=None):
        t = np.asarray(t, dtype=float)
        self.size = t.shape[0] if t.ndim == 1 else -1  # of the signals it takes
        self.shape = t.shape
        if t.ndim == 1 and np.any(np.diff(t) <= 0.0):
            raise ValueError("time must be strictly increasing")
        self.keep: slice | None = None  # all samples
        if window is not None and t.ndim == 1:
            inside = np.flatnonzero((t >= window[0]) & (t <= window[1]))
            if inside.size == 0:
                raise ValueError(f"no samples in the window [{window[0]}, {window[1]}] s")
            # t increases, so the samples inside are one run of them: a slice, views not copies
            self.keep = slice(int(inside[0]), int(inside[-1]) + 1)
            t = t[self.keep]
        self.t = t  # the samples' times
        self.dt = np.diff(t)

    def samples(self, signal) -> np.ndarray:
        """The samples of ``signal`` ((N,) or (N, k), sampled at ``t``) in the window."""
        x = np.asarray(signal, dtype=float)
        if self.size < 0 or x.ndim == 0 or x.shape[0] != self.size:
            raise ValueError(f"signal of shape {x.shape} does not match time of shape {self.shape}")
        return x if self.keep is None else x[self.keep]

    def mean(self, signal):
        """Time mean (1/T) integral e dt of ``signal`` over the window; float or (k,)."""
        return _time_mean(self.t, self.samples(signal), self.dt)

    def rms(self, signal):
        """Time RMS sqrt((1/T) integral e^2 dt) of ``signal`` over the window; float or (k,)."""
        x = self.samples(signal)
        return np.sqrt(_time_mean(self.t, x * x, self.dt))


def _window(t, window) -> Window:
    """``window`` as a :class:`Window` of ``t`` (one made already is taken as it is)."""
    return window if isinstance(window, Window) else Window(t, window)


def _time_mean(t, x, dt=None):
    """The trapezoidal time mean of ``x`` sampled at ``t`` (``dt``: ``np.diff(t)``, if known)."""
    if t.shape[0] == 1:
        return x[0]
    dt = (np.diff(t) if dt is None else dt).reshape((-1,) + (1,) * (x.ndim - 1))
    return np.sum(0.5 * (x[1:] + x[:-1]) * dt, axis=0) / (t[-1] - t[0])  # trapezoidal rule


def rms(t, signal, window=None):
    """Time RMS sqrt((1/T) integral e^2 dt) of ``signal`` over ``window``.

    Parameters
    ----------
    t : (N,) time [s]
    signal : (N,) or (N, k) e [any unit]
    window : (t_start, t_end) [s], None or a :class:`Window` of ``t``

    Returns
    -------
    float or (k,) RMS, in the unit of ``signal``
    """
    return _window(t, window).rms(signal)


def mean(t, signal, window=None):
    """Time mean (1/T) integral e dt of ``signal`` over ``window``; float or (k,)."""
    return _window(t, window).mean(signal)


def running_rms(t, signal):
    """Running RMS sqrt((1/t) integral_0^t e^2 dt), t from the first sample; (N,) or (N, k).

    At the first sample (t = 0) it is |e(0)|.
    """
    w = Window(t)
    t, x = w.t, w.samples(signal)
    sq = x * x
    dt = np.diff(t).reshape((-1,) + (1,) * (x.ndim - 1))
    integral = np.concatenate(
        [np.zeros_like(sq[:1]), np.cumsum(0.5 * (sq[1:] + sq[:-1]) * dt, axis=0)]
    )
    elapsed = (t - t[0]).reshape((-1,) + (1,) * (x.ndim - 1))
    out = np.empty_like(sq)
    out[0] = np.abs(x[0])
    out[1:] = np.sqrt(integral[1:] / elapsed[1:])
    return out


def contour_error_rms(t, positions, vertices, window=None) -> float:
    """RMS of the signed contour error of tip positions to a line or polyline [m].

    Parameters
    ----------
    t : (N,) time [s]
    positions : (N, 2) tip positions X [m]
    vertices : (M, 2) path vertices in the travel direction (M = 2 for a line) [m]
    window : (t_start, t_end) [s], None or a :class:`Window` of ``t``
    """
    eps = polyline_contour_error(np.asarray(positions, dtype=float), vertices).error
    return float(rms(t, eps, window))


class TrackingErrorRMS(NamedTuple):
    """RMS tracking error: ``per_axis`` (k,) [m] and ``norm``, the RMS of |e| [m]."""

    per_axis: np.ndarray
    norm: float


def tracking_error_rms(t, reference, actual, window=None) -> TrackingErrorRMS:
    """RMS of e = X_r - X per axis and of its Euclidean norm (docs/basis.md §8.1).

    Parameters
    ----------
    t : (N,) time [s]
    reference, actual : (N, k) X_r and X [m]
    window : (t_start, t_end) [s], None or a :class:`Window` of ``t``
    """
    e = np.asarray(reference, dtype=float) - np.asarray(actual, dtype=float)
    w = _window(t, window)
    per_axis = np.atleast_1d(w.rms(e))
    norm = float(w.rms(np.linalg.norm(e.reshape(e.shape[0], -1), axis=1)))
    return TrackingErrorRMS(per_axis, norm)


class ForceErrorStats(NamedTuple):
    """Force error F_e - F_d over a window: time ``mean`` and ``rms`` [N], each float or (k,)."""

    mean: np.ndarray
    rms: np.ndarray


def force_error_stats(t, force, desired_force, window=None) -> ForceErrorStats:
    """Mean and RMS of F_e - F_d over ``window`` (docs/basis.md §8.1 scores [2, 8] s).

    Parameters
    ----------
    t : (N,) time [s]
    force : (N,) or (N, k) measured contact force F_e [N]
    desired_force : scalar, (k,) or like ``force``: F_d [N]
    window : (t_start, t_end) [s], None or a :class:`Window` of ``t``
    """
    err = np.asarray(force, dtype=float) - np.asarray(desired_force, dtype=float)
    w = _window(t, window)
    return ForceErrorStats(w.mean(err), w.rms(err))


def stroke_error_rms(t, stroke_reference, stroke, window=None):
    """RMS of x_pd - x_p per cylinder [m]; (N, 3) arrays give (3,)."""
    e = np.asarray(stroke_reference, dtype=float) - np.asarray(stroke, dtype=float)
    return rms(t, e, window)


def settling_time(t, response, final_value, step_size, band=0.02, step_time=0.0) -> float:
    """Time after ``step_time`` from which ``response`` stays within +-band*|step_size| of final.

    Parameters
    ----------
    t : (N,) time [s]
    response : (N,) y
    final_value : the final reference y_f (same unit as ``response``)
    step_size : the step height (same unit); the band is band * |step_size|
    band : relative half-width of the band (0.02 or 0.05) [-]
    step_time : time of the step [s]; samples before it are ignored

    Returns
    -------
    settling time [s] from ``step_time``; 0 if the response never leaves the band after the step,
    ``inf`` if it is outside the band at the last sample.
    """
    w = Window(t)
    t, y = w.t, w.samples(response)
    if y.ndim != 1:
        raise ValueError("settling_time: response must be (N,)")
    keep = t >= step_time
    t, y = t[keep], y[keep]
    tolerance = band * abs(step_size)
    excess = np.abs(y - final_value) - tolerance  # > 0 outside the band
    outside = np.nonzero(excess > 0.0)[0]
    if outside.size == 0:
        return 0.0
    j = int(outside[-1])
    if j == t.shape[0] - 1:
        return math.inf
    # Last exit: interpolate the band crossing between samples j (outside) and j+1 (inside).
    frac = excess[j] / (excess[j] - excess[j + 1])
    return float(t[j] + frac * (t[j + 1] - t[j]) - step_time)


def overshoot(response, initial_value, final_value) -> float:
    """Overshoot [%]: largest excursion beyond ``final_value`` in the step's direction, per step.

    Parameters
    ----------
    response : (N,) y after the step
    initial_value, final_value : y before the step and the final reference

    Returns
    -------
    100 * max(0, max(sign(step) (y - y_f))) / |step|  [%]
    """
    step = final_value - initial_value
    if step == 0.0:
        raise ValueError("overshoot: zero step")
    y = np.asarray(response, dtype=float)
    return float(100.0 * max(0.0, np.max(np.sign(step) * (y - final_value))) / abs(step))


class StepResponseMetrics(NamedTuple):
    """Settling times for the 2 % and 5 % bands [s] and overshoot [%] of a step response."""

    settling_time_2pct: float
    settling_time_5pct: float
    overshoot_pct: float


def step_response_metrics(
    t, response, initial_value, final_value, step_time=0.0
) -> StepResponseMetrics:
    """2 % and 5 % settling times and overshoot of a step from ``initial_value`` to ``final_value``.

    Parameters
    ----------
    t : (N,) time [s]
    response : (N,) y
    initial_value, final_value : values before and after the step (same unit as y)
    step_time : time of the step [s]
    """
    step = final_value - initial_value
    after = np.asarray(t) >= step_time
    return StepResponseMetrics(
        settling_time(t, response, final_value, step, 0.02, step_time),
        settling_time(t, response, final_value, step, 0.05, step_time),
        overshoot(np.asarray(response)[after], initial_value, final_value),
    )


def fraction_at_floor(t, pressure, floor, tolerance, window=None):
    """Time fraction [-] a chamber pressure spends at its floor, p <= floor + tolerance.

    Parameters
    ----------
    t : (N,) time [s]
    pressure : (N,) or (N, k) chamber pressures [Pa]
    floor : p_min [Pa], the model's chamber-pressure floor
    tolerance : [Pa] above the floor that still counts as at it (the integrator leaves a floored
        pressure a little below or at p_min, docs/parts/hydraulics_environment.md)
    window : (t_start, t_end) [s], None (the whole record) or a :class:`Window` of ``t``

    Returns
    -------
    float or (k,) in [0, 1]; a time average of the indicator (trapezoidal rule, as every average
    here); 0 for a record of one sample above the floor.
    """
    w = _window(t, window)
    return _time_mean(w.t, (w.samples(pressure) <= floor + tolerance).astype(float), w.dt)
