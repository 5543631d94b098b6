"""Reference paths: quintic time law, the paper's line, polylines that stop at corners."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from excavsim.control import contour
from excavsim.control.trajectory import LinePath, PolylinePath, paper_line, quintic_time_law


def numeric_derivative(f, t, h=1e-6):
    return (f(t + h) - f(t - h)) / (2.0 * h)


def test_quintic_end_conditions_and_hold():
    s, ds, dds = quintic_time_law(np.array([-1.0, 0.5, 8.5, 20.0]), 0.5, 8.5)
    np.testing.assert_array_equal(s, [0.0, 0.0, 1.0, 1.0])
    np.testing.assert_array_equal(ds, 0.0)
    np.testing.assert_array_equal(dds, 0.0)
    s_mid, ds_mid, dds_mid = quintic_time_law(4.5, 0.5, 8.5)
    assert s_mid == pytest.approx(0.5)
    assert ds_mid == pytest.approx(1.875 / 8.0)  # peak rate at the middle
    assert dds_mid == pytest.approx(0.0, abs=1e-15)
    peak_acc = np.max(quintic_time_law(np.linspace(0.5, 8.5, 100001), 0.5, 8.5)[2])
    assert peak_acc == pytest.approx(10.0 / math.sqrt(3.0) / 64.0, rel=1e-6)


@settings(max_examples=100, deadline=None)
@given(t=st.floats(-1.0, 3.0), t0=st.floats(-0.5, 0.5), duration=st.floats(0.5, 2.0))
def test_quintic_derivatives_are_consistent(t, t0, duration):
    t1 = t0 + duration
    _, ds, dds = quintic_time_law(t, t0, t1)
    assert ds == pytest.approx(
        numeric_derivative(lambda x: quintic_time_law(x, t0, t1)[0], t), abs=1e-6
    )
    assert dds == pytest.approx(
        numeric_derivative(lambda x: quintic_time_law(x, t0, t1)[1], t), abs=5e-4
    )  # FD error at the ends


def test_quintic_is_c2_at_the_ends():
    for edge in (0.5, 8.5):
        left = quintic_time_law(edge - 1e-9, 0.5, 8.5)
        right = quintic_time_law(edge + 1e-9, 0.5, 8.5)
        np.testing.assert_allclose(left, right, atol=1e-8)


def test_quintic_refuses_empty_interval():
    with pytest.raises(ValueError):
        quintic_time_law(0.0, 1.0, 1.0)


def test_paper_line():
    path = paper_line()
    np.testing.assert_allclose(path.position(0.0), [6.0, 1.5])
    np.testing.assert_allclose(path.position(10.0), [4.5, 0.0])
    np.testing.assert_allclose(path.velocity(np.array([0.0, 0.5, 8.5, 9.0])), 0.0)
    assert path.orientation == pytest.approx(-math.pi / 2.0)
    assert path.peak_speed() == pytest.approx(0.497, abs=1e-3)  # docs/basis.md §4.1: 0.50 m/s
    assert np.hypot(*path.velocity(4.5)) == pytest.approx(path.peak_speed())
    np.testing.assert_allclose(path.tangent(), [-math.sqrt(0.5), -math.sqrt(0.5)])


def test_line_derivatives_and_contour():
    path = paper_line()
    t = np.linspace(0.0, 10.0, 41)
    np.testing.assert_allclose(path.velocity(t), numeric_derivative(path.position, t), atol=1e-7)
    np.testing.assert_allclose(
        path.acceleration(t), numeric_derivative(path.velocity, t), atol=1e-6
    )
    assert path.position(t).shape == (41, 2)
    np.testing.assert_allclose(path.contour_error(path.position(t)), 0.0, atol=1e-14)
    point = np.array([5.0, 1.5])
    assert path.contour_error(point) == pytest.approx(
        contour.line_contour_error(point, path.start, path.end)
    )
    assert path.contour(point).error == pytest.approx(path.contour_error(point))


LEVEL_THEN_SLOPE = np.array([[6.5, 0.5], [5.5, 0.5], [4.5, -0.5]])


@pytest.fixture
def polyline():
    return PolylinePath(LEVEL_THEN_SLOPE, t0=0.5, t1=8.5)


def test_polyline_passes_the_vertices_at_rest(polyline):
    lengths = np.array([1.0, math.sqrt(2.0)])
    expected_times = 0.5 + 8.0 * np.concatenate([[0.0], np.cumsum(lengths)]) / lengths.sum()
    np.testing.assert_allclose(polyline.times, expected_times)
    np.testing.assert_allclose(polyline.position(polyline.times), LEVEL_THEN_SLOPE, atol=1e-14)
    np.testing.assert_allclose(polyline.velocity(polyline.times), 0.0, atol=1e-14)
    np.testing.assert_allclose(polyline.acceleration(polyline.times), 0.0, atol=1e-12)
    np.testing.assert_allclose(polyline.position(20.0), LEVEL_THEN_SLOPE[-1])


def test_polyline_velocity_is_continuous_through_the_corner(polyline):
    corner = polyline.times[1]
    for f in (polyline.position, polyline.velocity, polyline.acceleration):
        np.testing.assert_allclose(f(corner - 1e-9), f(corner + 1e-9), atol=1e-7)


def test_polyline_derivatives_and_geometry(polyline):
    t = np.linspace(0.0, 9.0, 73)
    np.testing.assert_allclose(
        polyline.velocity(t), numeric_derivative(polyline.position, t), atol=1e-7
    )
    np.testing.assert_allclose(
        polyline.acceleration(t), numeric_derivative(polyline.velocity, t), atol=1e-6
    )
    np.testing.assert_allclose(polyline.contour_error(polyline.position(t)), 0.0, atol=1e-14)
    # equal peak speed on every segment (durations proportional to lengths)
    speeds = np.hypot(*polyline.velocity(np.linspace(0.5, 8.5, 80001)).T)
    seg = polyline.segment_at(np.linspace(0.5, 8.5, 80001))
    assert np.max(speeds[seg == 0]) == pytest.approx(np.max(speeds[seg == 1]), rel=1e-6)
    np.testing.assert_allclose(polyline.tangent(1.0), [-1.0, 0.0])
    np.testing.assert_allclose(polyline.tangent(8.0), [-math.sqrt(0.5), -math.sqrt(0.5)])


def test_polyline_contour_error_delegates_to_contour(polyline):
    points = np.array([[6.0, 0.8], [5.0, 0.5], [4.0, -2.0]])
    expected = contour.polyline_contour_error(points, LEVEL_THEN_SLOPE)
    np.testing.assert_array_equal(polyline.contour_error(points), expected.error)
    assert polyline.contour_error(points[0]) == pytest.approx(0.3)  # above the level part


def test_two_vertex_polyline_equals_line():
    line = LinePath((6.0, 1.5), (4.5, 0.0), 0.5, 8.5)
    poly = PolylinePath([(6.0, 1.5), (4.5, 0.0)], 0.5, 8.5)
    t = np.linspace(0.0, 10.0, 21)
    for name in ("position", "velocity", "acceleration"):
        np.testing.assert_allclose(getattr(poly, name)(t), getattr(line, name)(t), atol=1e-14)


@pytest.mark.parametrize(
    "vertices", [[(0.0, 0.0)], [(0.0, 0.0), (0.0, 0.0)], [(0.0, 0.0, 1.0), (1.0, 1.0, 1.0)]]
)
def test_polyline_refuses_bad_vertices(vertices):
    with pytest.raises(ValueError):
        PolylinePath(vertices, 0.0, 1.0)
