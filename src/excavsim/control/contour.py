"""Contour error and the cross-coupled contour compensation (Eqs. 16-18).

Geometry (planar tip frame: x forward, y up, SI metres). For a path segment from P0 to P1 with unit
tangent ``t = (P1 - P0) / |P1 - P0|`` the paper's direction cosines are (Eq. 16, docs/basis.md §4.4)

    C_x = t_y,    C_y = t_x,    normal  n = (-C_x, C_y) = (-t_y, t_x)

so ``n`` is the tangent turned +90 deg: the normal on the *left* of the direction of travel. The
signed contour error of a tip position X is

    eps = n . (P0 - X)                              (docs/basis.md §4.4 and §8.1)

Sign, checked geometrically: eps > 0 when X lies on the *right* of the path seen along the travel
direction (X = P_path - eps n). For the paper's line (6, 1.5) -> (4.5, 0) m the travel direction is
down and toward the machine, t = (-0.707, -0.707), n = (0.707, -0.707), and eps > 0 means the tip is
above the slope. With this sign the vector from X to its nearest point on the path is ``eps n``
= (-C_x eps, C_y eps): Eq. (18)'s "subtract in x, add in y" with w1 = w2 = 1 moves the tip onto
the path.

Eq. (16) decomposes eps into (C_x eps, C_y eps); Eq. (18) [C] maps the weighted correction to the
boom and arm, Delta theta_{1,2} = J12^-1 [-w1 C_x eps, w2 C_y eps]^T, Delta theta_3 = 0 (the paper's
"J^-1 theta_e" factor is a typo with inconsistent units).

Polylines: the contour error is the signed distance to the nearest segment, with the first and last
segments extended to half-lines (so a one-segment polyline is exactly the line above, and points
beyond the ends get the perpendicular distance). C_x, C_y come from the nearest segment's direction.
When the nearest point is a corner (a point outside the corner), the distance is to the corner, the
sign comes from the corner's pseudo-normal (sum of the two segment normals), and the direction
cosines are those of the unit vector from the point to the corner, so that ``eps n`` still moves the
point onto the path (it turns continuously from one segment normal to the next around the corner).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from excavsim.model.kernel import kernel


def path_direction(start: np.ndarray, end: np.ndarray) -> tuple[float, float]:
    """Direction cosines (C_x, C_y) = (t_y, t_x) of the segment start -> end (Eq. 16).

    Parameters
    ----------
    start, end : (2,) segment end points [m]

    Returns
    -------
    c_x, c_y : the paper's C_x = sin(theta) = l_y / L and C_y = cos(theta) = l_x / L [-]
    """
    d = np.asarray(end, dtype=float) - np.asarray(start, dtype=float)
    length = float(np.hypot(d[0], d[1]))
    if not length > 0.0:
        raise ValueError("path_direction: start and end points coincide")
    return float(d[1] / length), float(d[0] / length)


def contour_normal(c_x: float, c_y: float) -> np.ndarray:
    """Unit normal n = (-C_x, C_y) [-], shape (2,): the tangent turned +90 deg (left of travel)."""
    return np.array([-c_x, c_y])


def line_contour_error(point: np.ndarray, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Signed distance eps = n . (start - X) [m] from tip position(s) X to the line start -> end.

    Parameters
    ----------
    point : (2,) or (N, 2) tip position(s) X [m]
    start, end : (2,) two distinct points of the line, in the direction of travel [m]

    Returns
    -------
    () or (N,) eps [m]; positive when X lies on the right of the line seen along the travel
    direction (see the module docstring).
    """
    c_x, c_y = path_direction(start, end)
    p = np.asarray(point, dtype=float)
    s = np.asarray(start, dtype=float)
    return -c_x * (s[0] - p[..., 0]) + c_y * (s[1] - p[..., 1])


def contour_error_from_reference(point, reference, c_x: float, c_y: float) -> np.ndarray:
    """eps = n . (X_ref - X) [m] to the line through ``reference`` with direction cosines C_x, C_y.

    The servo contour error of docs/basis.md §4.4, eps_k = n . (X_c - X_k), measured against the
    commanded path (the line through X_c parallel to the reference path).

    Parameters
    ----------
    point : (2,) or (N, 2) tip position(s) X [m]
    reference : (2,) or (N, 2) a point of the line, e.g. the commanded tip position X_c [m]
    c_x, c_y : direction cosines of the path [-]
    """
    x = np.asarray(point, dtype=float)
    r = np.asarray(reference, dtype=float)
    return contour_error_law.py_func(x[..., 0], x[..., 1], r[..., 0], r[..., 1], c_x, c_y)


@kernel
def contour_error_law(x, y, ref_x, ref_y, c_x, c_y):
    """eps = n . (X_ref - X), n = (-C_x, C_y) (docs/basis.md §4.4; element-wise via ``py_func``)."""
    return -c_x * (ref_x - x) + c_y * (ref_y - y)


class ContourError(NamedTuple):
    """Signed contour error to a polyline, with the direction cosines used to compensate it.

    Attributes
    ----------
    error : () or (N,) eps [m], sign as :func:`line_contour_error`
    c_x, c_y : () or (N,) direction cosines [-] (of the nearest segment; see the module docstring)
    segment : () or (N,) index of the nearest segment [-]
    """

    error: np.ndarray
    c_x: np.ndarray
    c_y: np.ndarray
    segment: np.ndarray


def polyline_contour_error(point: np.ndarray, vertices: np.ndarray) -> ContourError:
    """Signed contour error of tip position(s) to the polyline through ``vertices``.

    Parameters
    ----------
    point : (2,) or (N, 2) tip position(s) [m]
    vertices : (M, 2) polyline vertices in the direction of travel, M >= 2, no repeated vertex [m]

    Returns
    -------
    ContourError with fields of shape () or (N,)
    """
    v = np.asarray(vertices, dtype=float)
    if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 2:
        raise ValueError(
            f"polyline_contour_error: vertices must be (M, 2) with M >= 2, got {v.shape}"
        )
    p = np.asarray(point, dtype=float)
    scalar = p.ndim == 1
    p = np.atleast_2d(p)
    n_seg = v.shape[0] - 1
    seg = v[1:] - v[:-1]
    length = np.hypot(seg[:, 0], seg[:, 1])
    if not np.all(length > 0.0):
        raise ValueError("polyline_contour_error: repeated vertex (zero-length segment)")
    tangent = seg / length[:, None]
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)  # n = (-C_x, C_y) = (-t_y, t_x)

    best_dist = np.full(p.shape[0], np.inf)
    best_seg = np.zeros(p.shape[0], dtype=int)
    best_s = np.zeros(p.shape[0])
    for i in range(n_seg):
        s = (p - v[i]) @ tangent[i]  # arc parameter along segment i [m]
        lo = -np.inf if i == 0 else 0.0  # end segments extended to half-lines
        hi = np.inf if i == n_seg - 1 else length[i]
        s = np.clip(s, lo, hi)
        closest = v[i] + s[:, None] * tangent[i]
        dist = np.hypot(p[:, 0] - closest[:, 0], p[:, 1] - closest[:, 1])
        better = dist < best_dist  # ties keep the lower index (the incoming segment)
        best_dist = np.where(better, dist, best_dist)
        best_seg = np.where(better, i, best_seg)
        best_s = np.where(better, s, best_s)

    n_eff = normal[best_seg].copy()
    error = np.einsum("ij,ij->i", n_eff, v[best_seg] - p)  # interior: perpendicular distance
    # Points whose nearest point is a corner between segments i and i+1.
    at_end = (best_s >= length[best_seg]) & (best_seg < n_seg - 1)
    at_start = (best_s <= 0.0) & (best_seg > 0)
    corner = np.where(at_end, best_seg + 1, np.where(at_start, best_seg, -1))
    for k in np.nonzero((corner > 0) & (best_dist > 0.0))[0]:
        c = corner[k]
        to_corner = v[c] - p[k]
        pseudo_normal = normal[c - 1] + normal[c]
        sign = 1.0 if to_corner @ pseudo_normal >= 0.0 else -1.0
        error[k] = sign * best_dist[k]
        n_eff[k] = to_corner / error[k]  # eps * n_eff = corner - X
    c_x, c_y = -n_eff[:, 0], n_eff[:, 1]
    if scalar:
        return ContourError(error[0], c_x[0], c_y[0], best_seg[0])
    return ContourError(error, c_x, c_y, best_seg)


def contour_error_components(contour_error, c_x, c_y) -> np.ndarray:
    """Eq. (16): e_c = (C_x eps, C_y eps) [m], shape (2,) (or (N, 2) for arrays of eps)."""
    eps = np.asarray(contour_error, dtype=float)
    return np.stack([np.asarray(c_x) * eps, np.asarray(c_y) * eps], axis=-1)


def contour_compensation(
    jacobian: np.ndarray,
    contour_error: float,
    c_x: float,
    c_y: float,
    weights: tuple[float, float] | np.ndarray,
) -> np.ndarray:
    """Joint correction of Eq. (18) [C] for the boom and arm; the bucket is not corrected.

    Delta theta_{1,2} = J12^-1 [-w1 C_x eps, w2 C_y eps]^T,  Delta theta_3 = 0.

    Parameters
    ----------
    jacobian : (3, 3) tip Jacobian d(x, y, gamma)/d(theta) or its (2, 2) block J12 [m/rad]
    contour_error : eps [m] (sign as :func:`line_contour_error`)
    c_x, c_y : direction cosines of the path [-]
    weights : (w1, w2) [-], the paper's tuning factors (W1 = 0.2, W2 = 0.3 in its runs)

    Returns
    -------
    (3,) Delta theta [rad] to add to the commanded joint angles. With w1 = w2 = 1 it moves the tip
    by ``eps n`` (onto the path) to first order.
    """
    j = np.asarray(jacobian, dtype=float)
    a, b, c, d = j[0, 0], j[0, 1], j[1, 0], j[1, 1]
    det = a * d - b * c
    scale = abs(a * d) + abs(b * c)
    if not (np.isfinite(det) and abs(det) > 1e-12 * scale):
        raise ValueError(f"contour_compensation: boom-arm Jacobian J12 is singular (det = {det:g})")
    d0, d1 = compensation_law(
        float(a), float(b), float(c), float(d), float(contour_error), float(c_x), float(c_y),
        float(weights[0]), float(weights[1]),
    )  # fmt: skip
    return np.array([d0, d1, 0.0])


@kernel
def compensation_law(j00, j01, j10, j11, eps, c_x, c_y, w1, w2):
    """Eq. (18) [C]: (Delta theta_1, Delta theta_2) = J12^-1 [-w1 C_x eps, w2 C_y eps]^T [rad]."""
    det = j00 * j11 - j01 * j10
    r0 = -w1 * c_x * eps  # Eq. (18): subtract in x ...
    r1 = w2 * c_y * eps  # ... and add in y
    return (j11 * r0 - j01 * r1) / det, (-j10 * r0 + j00 * r1) / det
