"""SE(2) algebra and polygon helpers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from robot.core.geometry import (
    SE2,
    point_segment_distance,
    point_set_diameter,
    points_in_polygon,
    polygon_area,
    wrap_angle,
)

coord = st.floats(-50.0, 50.0, allow_nan=False)
angle = st.floats(-10.0, 10.0, allow_nan=False)
poses = st.builds(SE2, coord, coord, angle)


@given(poses, poses, poses)
def test_composition_is_associative(a: SE2, b: SE2, c: SE2) -> None:
    left, right = (a @ b) @ c, a @ (b @ c)
    assert left.x == pytest.approx(right.x, abs=1e-9)
    assert left.y == pytest.approx(right.y, abs=1e-9)
    assert wrap_angle(left.theta - right.theta) == pytest.approx(0.0, abs=1e-9)


@given(poses)
def test_inverse_cancels(a: SE2) -> None:
    e = a @ a.inverse()
    assert (e.x, e.y) == pytest.approx((0.0, 0.0), abs=1e-9)
    assert wrap_angle(e.theta) == pytest.approx(0.0, abs=1e-12)


@given(poses, st.lists(st.tuples(coord, coord), min_size=1, max_size=5))
def test_apply_matches_matrix_and_inverts(a: SE2, pts: list[tuple[float, float]]) -> None:
    p = np.array(pts)
    h = np.c_[p, np.ones(len(p))] @ a.as_matrix().T
    np.testing.assert_allclose(a.apply(p), h[:, :2], atol=1e-9)
    np.testing.assert_allclose(a.apply_inverse(a.apply(p)), p, atol=1e-9)


@given(poses)
def test_matrix_round_trip(a: SE2) -> None:
    b = SE2.from_matrix(a.as_matrix())
    assert (b.x, b.y) == pytest.approx((a.x, a.y), abs=1e-12)
    assert wrap_angle(b.theta - a.theta) == pytest.approx(0.0, abs=1e-12)


@given(angle)
def test_wrap_angle_range(a: float) -> None:
    w = wrap_angle(a)
    assert -math.pi <= w < math.pi
    assert math.cos(w) == pytest.approx(math.cos(a), abs=1e-9)


def test_known_composition() -> None:
    # Drive 1 m forward after turning left by 90 degrees: end up at (0, 1).
    p = SE2(0, 0, math.pi / 2) @ SE2(1, 0, 0)
    assert (p.x, p.y) == pytest.approx((0.0, 1.0), abs=1e-12)


def test_between() -> None:
    a, b = SE2(1, 2, 0.3), SE2(-1, 0.5, 2.0)
    rel = a.between(b)
    c = a @ rel
    assert (c.x, c.y) == pytest.approx((b.x, b.y))


def test_rejects_non_finite() -> None:
    with pytest.raises(ValueError, match="SE2.x"):
        SE2(float("nan"), 0, 0)


def test_polygon_area_and_inside() -> None:
    square = np.array([[0, 0], [2, 0], [2, 2], [0, 2]], float)
    assert polygon_area(square) == pytest.approx(4.0)
    assert polygon_area(square[::-1]) == pytest.approx(-4.0)
    inside = points_in_polygon([[1, 1], [3, 1], [-0.1, 1], [1.9, 1.9]], square)
    assert inside.tolist() == [True, False, False, True]


@given(coord, coord)
def test_point_segment_distance_property(x: float, y: float) -> None:
    d = point_segment_distance([[x, y]], [[0.0, 0.0]], [[1.0, 0.0]])[0, 0]
    ref = math.hypot(x - min(max(x, 0.0), 1.0), y)
    assert d == pytest.approx(ref, abs=1e-9)


@given(st.lists(st.tuples(coord, coord), min_size=0, max_size=120), st.booleans())
def test_diameter_is_the_largest_pairwise_distance(pts, on_a_line) -> None:
    p = np.array(pts, dtype=np.float64).reshape(-1, 2)
    if on_a_line:  # degenerate for the hull: every point on one line
        p[:, 1] = 0.5 * p[:, 0]
    want = 0.0
    if p.shape[0] >= 2:
        want = float(np.max(np.linalg.norm(p[:, None] - p[None, :], axis=-1)))
    assert point_set_diameter(p) == pytest.approx(want, rel=1e-12, abs=1e-12)
