"""Plane geometry of the fields: signed distance, containment, simple polygons, frames."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from plc_runtime import geometry

SQUARE = geometry.rectangle(0.0, 2.0, 0.0, 1.0)
L_SHAPE = ((0.0, 0.0), (2.0, 0.0), (2.0, 1.0), (1.0, 1.0), (1.0, 2.0), (0.0, 2.0))


@given(st.floats(-1, 3), st.floats(-1, 3))
def test_signed_distance_is_positive_exactly_inside(x: float, y: float) -> None:
    for polygon in (SQUARE, L_SHAPE):
        d = geometry.signed_distance(polygon, x, y)
        if abs(d) > 1e-9:
            assert (d > 0) == geometry.contains(polygon, x, y)


def test_signed_distance_measures_to_the_nearest_edge() -> None:
    assert geometry.signed_distance(SQUARE, 1.0, 0.25) == pytest.approx(0.25)
    assert geometry.signed_distance(SQUARE, 3.0, 0.5) == pytest.approx(-1.0)
    assert geometry.signed_distance(SQUARE, 3.0, 2.0) == pytest.approx(-math.sqrt(2.0))
    assert geometry.signed_distance(L_SHAPE, 1.5, 1.5) == pytest.approx(-0.5)  # the notch is outside


def test_simple_polygons_and_a_bow_tie() -> None:
    assert geometry.is_simple(SQUARE) and geometry.is_simple(L_SHAPE)
    assert not geometry.is_simple(((0, 0), (1, 1), (1, 0), (0, 1)))
    assert geometry.area(L_SHAPE) == pytest.approx(3.0)


def test_points_given_relative_to_a_pose_land_in_the_cell_frame() -> None:
    (x, y), = geometry.to_frame([(1.0, 0.0)], 0.0, 0.5, math.pi / 2)
    assert (x, y) == pytest.approx((0.0, 1.5))
    assert geometry.bearing(0.0, 0.5, 0.0, 1.0, 1.5) == pytest.approx(math.pi / 4)
    assert geometry.bearing(0.0, 0.0, 0.0, -1.0, -1e-12) == pytest.approx(-math.pi)
