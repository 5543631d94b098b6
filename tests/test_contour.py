"""Contour error (signed distance) and contour compensation (Eqs. 16-18)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from excavsim.control import contour
from excavsim.model import kinematics
from excavsim.model.machine import Machine

P0 = np.array([6.0, 1.5])
P1 = np.array([4.5, 0.0])
coord = st.floats(-10.0, 10.0)


@pytest.fixture(scope="module")
def machine():
    return Machine.load("paper")


def right_of_travel_distance(point, start, end):
    """Independent geometry: distance to the line, positive on the right of start -> end."""
    d = np.asarray(end) - np.asarray(start)
    r = np.asarray(point) - np.asarray(start)
    cross = d[0] * r[1] - d[1] * r[0]  # > 0 on the left
    return -cross / math.hypot(*d)


def test_paper_line_direction_cosines_and_normal():
    c_x, c_y = contour.path_direction(P0, P1)
    assert c_x == pytest.approx(-math.sqrt(0.5))
    assert c_y == pytest.approx(-math.sqrt(0.5))
    np.testing.assert_allclose(contour.contour_normal(c_x, c_y), [math.sqrt(0.5), -math.sqrt(0.5)])


def test_point_above_the_paper_slope_has_positive_error():
    # The line is y = x - 4.5; (5, 1.5) lies 1 m above it, 1/sqrt(2) m from it.
    assert contour.line_contour_error(np.array([5.0, 1.5]), P0, P1) == pytest.approx(math.sqrt(0.5))
    assert contour.line_contour_error(np.array([6.0, 0.5]), P0, P1) == pytest.approx(
        -math.sqrt(0.5)
    )


@settings(max_examples=200, deadline=None)
@given(x0=coord, y0=coord, x1=coord, y1=coord, px=coord, py=coord)
def test_signed_distance_matches_geometry(x0, y0, x1, y1, px, py):
    assume(math.hypot(x1 - x0, y1 - y0) > 1e-2)
    start, end, point = np.array([x0, y0]), np.array([x1, y1]), np.array([px, py])
    eps = contour.line_contour_error(point, start, end)
    assert eps == pytest.approx(right_of_travel_distance(point, start, end), abs=1e-9)


@settings(max_examples=200, deadline=None)
@given(
    x0=coord,
    y0=coord,
    angle=st.floats(-math.pi, math.pi),
    length=st.floats(0.1, 10.0),
    along=st.floats(-5.0, 15.0),
    offset=st.floats(-2.0, 2.0),
)
def test_offset_along_the_normal_gives_that_offset(x0, y0, angle, length, along, offset):
    start = np.array([x0, y0])
    tangent = np.array([math.cos(angle), math.sin(angle)])
    end = start + length * tangent
    n = contour.contour_normal(*contour.path_direction(start, end))
    on_line = start + along * tangent
    # A point displaced by -offset * n has eps = +offset (eps n points from the point to the line).
    assert contour.line_contour_error(on_line - offset * n, start, end) == pytest.approx(
        offset, abs=1e-9
    )
    assert contour.line_contour_error(on_line + offset * n, start, end) == pytest.approx(
        -offset, abs=1e-9
    )
    # A one-segment polyline is the same line (its ends are extended).
    poly = contour.polyline_contour_error(on_line - offset * n, np.stack([start, end]))
    assert poly.error == pytest.approx(offset, abs=1e-9)


def test_error_from_a_reference_point_equals_the_line_error():
    c_x, c_y = contour.path_direction(P0, P1)
    rng = np.random.default_rng(3)
    points = rng.uniform(3.0, 7.0, size=(20, 2))
    reference = P0 + 0.3 * (P1 - P0)  # any point of the line
    np.testing.assert_allclose(
        contour.contour_error_from_reference(points, reference, c_x, c_y),
        contour.line_contour_error(points, P0, P1),
        atol=1e-12,
    )


def test_decomposition_eq16():
    np.testing.assert_allclose(contour.contour_error_components(0.2, 0.6, 0.8), [0.12, 0.16])


LEVEL_THEN_SLOPE = np.array(
    [[7.0, 0.0], [5.0, 0.0], [4.0, -1.0]]
)  # level toward machine, then down


@pytest.mark.parametrize(
    ("point", "error", "segment"),
    [
        ((6.0, 0.3), 0.3, 0),  # above the level part: right of travel (travel is -x) is +y
        ((6.0, -0.2), -0.2, 0),
        ((8.0, 0.1), 0.1, 0),  # beyond the first vertex: the first segment extends
        ((4.5 - 0.1 * math.sqrt(2), -0.5 + 0.1 * math.sqrt(2)), 0.2, 1),  # 0.2 m above mid-slope
        ((3.0, -2.0 - 0.5 * math.sqrt(2)), -0.5, 1),  # beyond the last vertex, below the slope
    ],
)
def test_polyline_nearest_segment(point, error, segment):
    result = contour.polyline_contour_error(np.array(point), LEVEL_THEN_SLOPE)
    assert result.error == pytest.approx(error, abs=1e-12)
    assert result.segment == segment
    expected_cx, expected_cy = contour.path_direction(
        LEVEL_THEN_SLOPE[segment], LEVEL_THEN_SLOPE[segment + 1]
    )
    assert (result.c_x, result.c_y) == pytest.approx((expected_cx, expected_cy))


def test_polyline_outside_corner_points_to_the_corner():
    # Above the crest (5, 0) where the level part turns down the slope: past the end of the level
    # segment and before the start of the slope, so the nearest point is the corner itself.
    point = np.array([4.9, 0.3])
    corner = LEVEL_THEN_SLOPE[1]
    result = contour.polyline_contour_error(point, LEVEL_THEN_SLOPE)
    distance = np.hypot(*(corner - point))
    assert result.error == pytest.approx(distance)  # outside the crest: right of travel
    n = contour.contour_normal(result.c_x, result.c_y)
    np.testing.assert_allclose(point + result.error * n, corner, atol=1e-12)


def test_polyline_vectorised_equals_pointwise():
    rng = np.random.default_rng(0)
    points = rng.uniform([3.0, -2.0], [8.0, 1.0], size=(50, 2))
    batch = contour.polyline_contour_error(points, LEVEL_THEN_SLOPE)
    for k, p in enumerate(points):
        single = contour.polyline_contour_error(p, LEVEL_THEN_SLOPE)
        assert single.error == pytest.approx(batch.error[k])
        assert single.segment == batch.segment[k]
    # |eps| is the Euclidean distance to the polyline (first and last segments extended)
    dense = np.concatenate(
        [
            np.linspace(LEVEL_THEN_SLOPE[0] + [50.0, 0.0], LEVEL_THEN_SLOPE[1], 20001),
            np.linspace(LEVEL_THEN_SLOPE[1], LEVEL_THEN_SLOPE[2] + [-30.0, -30.0], 40001),
        ]
    )
    brute = np.min(np.linalg.norm(points[:, None, :] - dense[None], axis=2), axis=1)
    np.testing.assert_allclose(np.abs(batch.error), brute, atol=2e-3)


@pytest.mark.parametrize(
    "q_deg", [(40.89, -38.38, -92.51), (50.96, -101.56, -39.40), (30, -60, -80)]
)
@pytest.mark.parametrize("eps", [2e-3, -5e-3])
def test_compensation_moves_tip_onto_the_line(machine, q_deg, eps):
    q = np.radians(q_deg)
    tip = kinematics.forward(machine, q)[:2]
    c_x, c_y = contour.path_direction(P0, P1)
    n = contour.contour_normal(c_x, c_y)
    start = tip + eps * n  # a line parallel to the paper's, at contour error eps from the tip
    assert contour.line_contour_error(tip, start, start + (P1 - P0)) == pytest.approx(eps)
    jac = kinematics.jacobian(machine, q)
    dq = contour.contour_compensation(jac, eps, c_x, c_y, (1.0, 1.0))
    assert dq[2] == 0.0
    np.testing.assert_allclose(jac[:2, :2] @ dq[:2], eps * n, atol=1e-15)  # first order: exact
    moved = kinematics.forward(machine, q + dq)[:2]
    remaining = contour.line_contour_error(moved, start, start + (P1 - P0))
    assert abs(remaining) < 0.01 * abs(eps)  # second-order remainder only
    # The 2x2 block gives the same correction.
    np.testing.assert_allclose(
        contour.contour_compensation(jac[:2, :2], eps, c_x, c_y, (1.0, 1.0)), dq
    )


def test_compensation_weights_scale_each_axis(machine):
    q = np.radians([40.89, -38.38, -92.51])
    jac = kinematics.jacobian(machine, q)
    c_x, c_y = 0.6, -0.8
    dq = contour.contour_compensation(jac, 0.01, c_x, c_y, (0.2, 0.3))
    # Eq. (18): J12 dq12 = [-w1 C_x eps, w2 C_y eps]
    np.testing.assert_allclose(jac[:2, :2] @ dq[:2], [-0.2 * c_x * 0.01, 0.3 * c_y * 0.01])


def test_singular_jacobian_is_refused():
    with pytest.raises(ValueError, match="singular"):
        contour.contour_compensation(np.array([[1.0, 2.0], [2.0, 4.0]]), 0.01, 0.6, 0.8, (1, 1))
