"""Reference paths for the bucket tip and their time laws.

A path gives, at time t [s], the tip reference position X_r(t), velocity and acceleration (planar
x forward, y up, SI), the constant orientation reference gamma_r [rad], the path direction, and the
signed contour error of a tip position (delegated to :mod:`excavsim.control.contour`, so the sign
convention is the one documented there).

Time law (docs/basis.md §4.1 [A]): the quintic s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 on
tau = (t - t0) / (t1 - t0), held at 0 before t0 and at 1 after t1. Velocity and acceleration are
zero at both ends, so s(t) is C^2 on the whole time line (the jerk jumps at t0 and t1). Peak rate
1.875/T, peak acceleration 10/sqrt(3)/T^2 with T = t1 - t0.

Polylines: a path of several straight segments (e.g. level, then slope) has a corner where the
direction jumps, so passing a corner at non-zero speed would make the velocity discontinuous.
:class:`PolylinePath` **stops at each corner**: each segment gets its own quintic, with durations
proportional to the segment lengths (so every segment has the same peak speed). The reference then
follows the design profile exactly (a grade break is part of the design a levelling task must
reproduce; blending with arcs would cut it), its velocity and acceleration are continuous (both
zero at the corners) and the contour error against the polyline is exactly zero on the reference.
The price is a stop at each grade break, as an operator also makes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from excavsim.control.contour import (
    ContourError,
    line_contour_error,
    path_direction,
    polyline_contour_error,
)


def quintic_time_law(t, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quintic blend s(t) from 0 at t0 to 1 at t1, held outside [t0, t1], with its derivatives.

    Parameters
    ----------
    t : scalar or (N,) time [s]
    t0, t1 : start and end of the motion [s], t1 > t0

    Returns
    -------
    s [-], ds/dt [1/s], d2s/dt2 [1/s^2], each shaped like ``t``
    """
    if not t1 > t0:
        raise ValueError(f"quintic_time_law: need t1 > t0, got t0 = {t0}, t1 = {t1}")
    duration = t1 - t0
    tau = np.clip((np.asarray(t, dtype=float) - t0) / duration, 0.0, 1.0)
    s = tau**3 * (10.0 + tau * (-15.0 + 6.0 * tau))
    ds = 30.0 * tau**2 * (1.0 - tau) ** 2 / duration
    dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / duration**2
    return s, ds, dds


@dataclass(frozen=True, eq=False)
class LinePath:
    """Straight tip path from ``start`` to ``end`` on the quintic time law over [t0, t1].

    Parameters
    ----------
    start, end : (2,) end points (x, y) [m]
    t0, t1 : motion start and end [s]
    orientation : constant bucket orientation reference gamma_r [rad]
    """

    start: np.ndarray
    end: np.ndarray
    t0: float
    t1: float
    orientation: float = -math.pi / 2.0

    def __post_init__(self) -> None:
        for name in ("start", "end"):
            a = np.array(getattr(self, name), dtype=float).reshape(2)
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        if np.allclose(self.start, self.end, rtol=0.0, atol=0.0):
            raise ValueError("LinePath: start and end coincide")
        quintic_time_law(self.t0, self.t0, self.t1)  # validates t1 > t0

    @property
    def length(self) -> float:
        """Path length [m]."""
        return float(np.hypot(*(self.end - self.start)))

    @property
    def vertices(self) -> np.ndarray:
        """(2, 2) the two end points [m] (the polyline view of the line)."""
        return np.stack([self.start, self.end])

    def _law(self, t):
        s, ds, dds = quintic_time_law(t, self.t0, self.t1)
        return s[..., None], ds[..., None], dds[..., None]

    def position(self, t) -> np.ndarray:
        """X_r(t) [m], shape (2,) or (N, 2)."""
        s, _, _ = self._law(t)
        return self.start + s * (self.end - self.start)

    def velocity(self, t) -> np.ndarray:
        """dX_r/dt [m/s], shape (2,) or (N, 2)."""
        _, ds, _ = self._law(t)
        return ds * (self.end - self.start)

    def acceleration(self, t) -> np.ndarray:
        """d2X_r/dt2 [m/s^2], shape (2,) or (N, 2)."""
        _, _, dds = self._law(t)
        return dds * (self.end - self.start)

    def tangent(self, t=None) -> np.ndarray:
        """Unit travel direction [-], shape (2,) (or (N, 2) for an array ``t``)."""
        c_x, c_y = path_direction(self.start, self.end)
        t_hat = np.array([c_y, c_x])
        if t is None or np.ndim(t) == 0:
            return t_hat
        return np.broadcast_to(t_hat, (np.size(t), 2)).copy()

    def contour_error(self, point) -> np.ndarray:
        """Signed contour error eps [m] of tip position(s) (2,) or (N, 2); see contour.py."""
        return line_contour_error(point, self.start, self.end)

    def contour(self, point) -> ContourError:
        """Contour error with the direction cosines (C_x, C_y) (segment 0); see contour.py."""
        return polyline_contour_error(point, self.vertices)

    def peak_speed(self) -> float:
        """Peak tip speed of the reference, 1.875 L / T [m/s]."""
        return 1.875 * self.length / (self.t1 - self.t0)


def paper_line() -> LinePath:
    """The levelling line of the paper: (6, 1.5) m -> (4.5, 0) m [P], over [0.5, 8.5] s and
    gamma_r = -90 deg [A] (docs/basis.md §4.1: peak tip speed 0.50 m/s)."""
    return LinePath(
        start=np.array([6.0, 1.5]),
        end=np.array([4.5, 0.0]),
        t0=0.5,
        t1=8.5,
        orientation=-math.pi / 2.0,
    )


@dataclass(frozen=True, eq=False)
class PolylinePath:
    """Tip path through ``vertices``, stopping at each corner (see the module docstring).

    Parameters
    ----------
    vertices : (M, 2) corner points in the order of travel, M >= 2 [m]
    t0, t1 : start of the first and end of the last segment [s]
    orientation : constant gamma_r [rad]

    Segment i runs over [times[i], times[i+1]] with a quintic time law; the durations are
    proportional to the segment lengths.
    """

    vertices: np.ndarray
    t0: float
    t1: float
    orientation: float = -math.pi / 2.0
    times: np.ndarray = field(init=False)  # (M,) time at each vertex [s]

    def __post_init__(self) -> None:
        v = np.array(self.vertices, dtype=float)
        if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 2:
            raise ValueError(f"PolylinePath: vertices must be (M, 2) with M >= 2, got {v.shape}")
        seg = np.hypot(*(v[1:] - v[:-1]).T)
        if not np.all(seg > 0.0):
            raise ValueError("PolylinePath: repeated vertex (zero-length segment)")
        quintic_time_law(self.t0, self.t0, self.t1)
        times = self.t0 + (self.t1 - self.t0) * np.concatenate([[0.0], np.cumsum(seg)]) / seg.sum()
        times[-1] = self.t1
        v.setflags(write=False)
        times.setflags(write=False)
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "times", times)

    @property
    def length(self) -> float:
        """Total path length [m]."""
        return float(np.sum(np.hypot(*(self.vertices[1:] - self.vertices[:-1]).T)))

    def segment_at(self, t) -> np.ndarray:
        """Index of the segment travelled at time t (the next one at a corner instant) [-]."""
        idx = np.searchsorted(self.times, np.asarray(t, dtype=float), side="right") - 1
        return np.clip(idx, 0, len(self.vertices) - 2)

    def _sample(self, t, order: int) -> np.ndarray:
        t_arr = np.asarray(t, dtype=float)
        i = self.segment_at(t_arr)
        a, b = self.vertices[i], self.vertices[i + 1]
        ta, tb = self.times[i], self.times[i + 1]
        tau = np.clip((t_arr - ta) / (tb - ta), 0.0, 1.0)
        duration = tb - ta
        if order == 0:
            f = tau**3 * (10.0 + tau * (-15.0 + 6.0 * tau))
            return a + f[..., None] * (b - a)
        if order == 1:
            f = 30.0 * tau**2 * (1.0 - tau) ** 2 / duration
        else:
            f = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / duration**2
        return f[..., None] * (b - a)

    def position(self, t) -> np.ndarray:
        """X_r(t) [m], shape (2,) or (N, 2)."""
        return self._sample(t, 0)

    def velocity(self, t) -> np.ndarray:
        """dX_r/dt [m/s], shape (2,) or (N, 2); zero at each corner."""
        return self._sample(t, 1)

    def acceleration(self, t) -> np.ndarray:
        """d2X_r/dt2 [m/s^2], shape (2,) or (N, 2); zero at each corner."""
        return self._sample(t, 2)

    def tangent(self, t) -> np.ndarray:
        """Unit direction of the segment travelled at t [-], shape (2,) or (N, 2)."""
        i = self.segment_at(t)
        d = self.vertices[i + 1] - self.vertices[i]
        return d / np.hypot(d[..., 0], d[..., 1])[..., None]

    def contour_error(self, point) -> np.ndarray:
        """Signed contour error eps [m] of tip position(s) to the polyline; see contour.py."""
        return polyline_contour_error(point, self.vertices).error

    def contour(self, point) -> ContourError:
        """Contour error with direction cosines (C_x, C_y) and nearest segment; see contour.py."""
        return polyline_contour_error(point, self.vertices)
