"""Raster helpers: clearance, pooling, shortest paths, swept footprints."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from robot.planning import raster


def test_clearance_is_the_distance_to_the_free_edge() -> None:
    free = np.zeros((30, 40), dtype=bool)
    free[5:25, 10:30] = True  # a 1 m x 1 m room at 5 cm
    c = raster.clearance(free, 0.05)
    assert c[15, 20] == pytest.approx(0.5, abs=0.03)
    assert c[5, 20] == pytest.approx(0.0, abs=0.03)  # the edge row: half a cell inside
    assert np.all(c[~free] == 0.0)
    # The grid border counts as not free.
    assert raster.clearance(np.ones((3, 3), bool), 1.0)[1, 1] == pytest.approx(1.5)


def test_pool_max_min_and_argmax() -> None:
    a = np.arange(25, dtype=float).reshape(5, 5)
    assert raster.pool(a, 2, "max").shape == (3, 3)
    assert raster.pool(a, 2, "max")[0, 0] == 6.0
    assert raster.pool(a, 2, "min")[2, 2] == 24.0
    m = raster.pool(a > 11, 2, "max")
    assert m.dtype == bool and m[0, 0] == False and m[1, 1] == True  # noqa: E712
    r, c = raster.pool_argmax(a, 2)
    assert (r[0, 0], c[0, 0]) == (1, 1)
    assert (r[2, 2], c[2, 2]) == (4, 4)


def test_geodesic_goes_round_a_wall() -> None:
    ok = np.ones((20, 20), dtype=bool)
    ok[0:15, 10] = False  # a wall with a gap at the top rows 15..19
    dist, pred = raster.geodesic(ok, np.ones((20, 20)), (0, 0), 0.1)
    # Straight line 1.9 m; round the wall's end it is much longer.
    assert dist[0, 19] > 2.8
    assert dist[0, 5] == pytest.approx(0.5)
    path = raster.trace(pred, (0, 19))
    assert tuple(path[0]) == (0, 0) and tuple(path[-1]) == (0, 19)
    assert np.all(ok[path[:, 0], path[:, 1]])
    assert np.all(np.abs(np.diff(path, axis=0)) <= 1)
    ok[15:, 10] = False  # closed: unreachable
    dist, _ = raster.geodesic(ok, np.ones((20, 20)), (0, 0), 0.1)
    assert math.isinf(dist[0, 19])
    # A start outside the passable cells reaches nothing.
    dist, _ = raster.geodesic(ok, np.ones((20, 20)), (0, 10), 0.1)
    assert np.all(np.isinf(dist))


def test_cell_cost_steers_paths() -> None:
    ok = np.ones((11, 30), dtype=bool)
    cost = np.ones((11, 30))
    cost[:5, :] = 5.0  # expensive lower half
    _, pred = raster.geodesic(ok, cost, (5, 0), 0.1)
    path = raster.trace(pred, (5, 29))
    assert np.all(path[:, 0] >= 5)


def test_swept_clear() -> None:
    free = np.zeros((40, 100), dtype=bool)
    free[10:30, :] = True  # a corridor 1 m wide along x
    c = raster.clearance(free, 0.05)
    origin = (0.0, 0.0)
    a, b = np.array([0.5, 1.0]), np.array([4.5, 1.0])

    def need(r: float):
        return lambda s: np.full(s.shape, r)

    assert raster.swept_clear(c, origin, 0.05, a, b, need(0.4))
    assert not raster.swept_clear(c, origin, 0.05, a, b, need(0.6))
    assert not raster.swept_clear(c, origin, 0.05, a, np.array([4.5, 1.8]), need(0.3))
    pts = raster.sample_segment(a, b, 0.1)
    assert np.allclose(pts[0], a) and np.allclose(pts[-1], b)
    assert np.max(np.linalg.norm(np.diff(pts, axis=0), axis=1)) <= 0.1 + 1e-9
    assert raster.values_at(c, origin, 0.05, np.array([[-1.0, -1.0]]), outside=-5.0)[0] == -5.0


def test_clearance_same_with_any_opencv_thread_count() -> None:
    """OpenCV's exact distance transform rounds its last bit by thread count;
    the clearance must not (the same seed gives the same run on any machine)."""
    rng = np.random.default_rng(0)
    free = [rng.random((120, 160)) > 0.02 for _ in range(5)]
    before = cv2.getNumThreads()
    try:
        cv2.setNumThreads(1)
        one = [raster.clearance(f, 0.05) for f in free]
        cv2.setNumThreads(4)
        four = [raster.clearance(f, 0.05) for f in free]
    finally:
        cv2.setNumThreads(before)
    for a, b in zip(one, four, strict=True):
        np.testing.assert_array_equal(a, b)
