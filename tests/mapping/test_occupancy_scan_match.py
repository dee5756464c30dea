"""The grid's own localisation: scan matching of radial maps against the grid."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from robot.core.camera import TrinocularHead
from robot.core.config import Config, OccupancyConfig, ScanMatchConfig
from robot.core.geometry import SE2
from robot.mapping.occupancy import OccupancyMapper
from robot.mapping.scan_match import (
    MatchPoints,
    covariance_floor,
    match,
    match_points,
    odometry_noise,
)
from robot.perception.radial_map import RadialMap

RES = 0.05
"""Cell size of the synthetic grids, m."""


@pytest.fixture(scope="module")
def mc(config: Config) -> ScanMatchConfig:
    """The configured matcher, searching position as well as heading."""
    return dataclasses.replace(config.mapping.occupancy.scan_match, search_xy=0.1)


# --------------------------------------------------------------------------- synthetic worlds


def room() -> tuple[np.ndarray, list[tuple[float, float, float, float]]]:
    """Log-odds of a 12 x 10 m room (walls 0.1 m thick) with two boxes, and its boxes
    (x0, y0, x1, y1) for ray casting; solid cells 2.5, the free inside -2."""
    return _grid([(1.0, 1.0, 11.0, 9.0)], [(5.7, 4.7, 6.3, 5.3), (8.5, 2.0, 9.5, 2.4)])


def corridor() -> tuple[np.ndarray, list[tuple[float, float, float, float]]]:
    """A featureless corridor 2 m wide along x, 40 m long."""
    return _grid([(0.5, 4.0, 40.5, 6.0)], [])


def _grid(
    rooms: list[tuple[float, float, float, float]], boxes: list[tuple[float, float, float, float]]
) -> tuple[np.ndarray, list[tuple[float, float, float, float]]]:
    h, w = 220, 860
    ys, xs = np.mgrid[0:h, 0:w]
    cx, cy = (xs + 0.5) * RES, (ys + 0.5) * RES
    lo = np.zeros((h, w), dtype=np.float32)
    solids = []
    for x0, y0, x1, y1 in rooms:
        inside = (cx > x0) & (cx < x1) & (cy > y0) & (cy < y1)
        ring = (cx > x0 - 0.1) & (cx < x1 + 0.1) & (cy > y0 - 0.1) & (cy < y1 + 0.1) & ~inside
        lo[inside] = -2.0
        lo[ring] = 2.5
        t = 0.1
        solids += [
            (x0 - t, y0 - t, x1 + t, y0),
            (x0 - t, y1, x1 + t, y1 + t),
            (x0 - t, y0, x0, y1),
            (x1, y0, x1 + t, y1),
        ]
    for x0, y0, x1, y1 in boxes:
        lo[(cx > x0) & (cx < x1) & (cy > y0) & (cy < y1)] = 2.5
        solids.append((x0, y0, x1, y1))
    return lo, solids


def cast(
    solids: list[tuple[float, float, float, float]],
    pose: SE2,
    n: int = 160,
    half_deg: float = 45.0,
    max_range: float = 4.5,
) -> np.ndarray:
    """Robot-frame points (N, 2) where ``n`` rays from ``pose`` first meet a box."""
    ang = np.radians(np.linspace(-half_deg, half_deg, n))
    dx, dy = np.cos(ang + pose.theta), np.sin(ang + pose.theta)
    best = np.full(n, np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        for x0, y0, x1, y1 in solids:
            tx = np.stack([(x0 - pose.x) / dx, (x1 - pose.x) / dx])
            ty = np.stack([(y0 - pose.y) / dy, (y1 - pose.y) / dy])
            t0 = np.maximum(np.nanmin(tx, 0), np.nanmin(ty, 0))
            t1 = np.minimum(np.nanmax(tx, 0), np.nanmax(ty, 0))
            hit = (t1 >= t0) & (t1 > 0)
            best = np.where(hit, np.minimum(best, np.maximum(t0, 0.0)), best)
    keep = best <= max_range
    r = best[keep]
    return np.stack([r * np.cos(ang[keep]), r * np.sin(ang[keep])], axis=-1)


def counts(lo: np.ndarray, views: float = 10.0) -> tuple[np.ndarray, np.ndarray]:
    """Hit and view counts of a grid seen ``views`` times: its solid cells hit each time."""
    seen = np.where(lo != 0.0, np.float32(views), np.float32(0.0))
    return np.where(lo > 0.0, seen, np.float32(0.0)), seen


def points_of(xy: np.ndarray, sigma: float = 0.03) -> MatchPoints:
    return MatchPoints(xy, np.full(xy.shape[0], sigma))


def wide_prior() -> np.ndarray:
    return np.diag([0.05**2, 0.05**2, math.radians(2.0) ** 2])


# --------------------------------------------------------------------------- matcher


def test_recovers_a_known_offset_on_a_synthetic_grid(mc) -> None:
    lo, solids = room()
    true = SE2(8.5, 6.5, 0.6)  # the north-east corner 2.5 m ahead
    pts = points_of(cast(solids, true))
    for off in [(0.06, -0.04, 1.2), (-0.05, 0.03, -1.5)]:
        pred = SE2(true.x + off[0], true.y + off[1], true.theta + math.radians(off[2]))
        res = match(pts, *counts(lo), (0.0, 0.0), RES, pred, wide_prior(), mc)
        assert res.accepted and res.constrained == 3 and res.gain > 0
        assert res.pose.distance_to(true) < 0.015
        assert abs(math.degrees(res.pose.theta - true.theta)) < 0.2
        assert res.inliers == res.points


def test_heading_only_search_corrects_the_heading(config: Config) -> None:
    """The configured search (heading only: the odometry's position is good)."""
    lo, solids = room()
    true = SE2(3.0, 5.0, -0.2)
    pts = points_of(cast(solids, true, half_deg=45.0, max_range=6.0))
    pred = SE2(true.x, true.y, true.theta + math.radians(1.6))
    cfg = dataclasses.replace(config.mapping.occupancy.scan_match, max_range=6.0)
    res = match(pts, *counts(lo), (0.0, 0.0), RES, pred, wide_prior(), cfg)
    assert res.accepted
    assert abs(math.degrees(res.pose.theta - true.theta)) < 0.2


def test_featureless_corridor_keeps_the_prediction_along_its_axis(mc) -> None:
    lo, solids = corridor()
    true = SE2(20.0, 5.0, 0.0)
    pts = points_of(cast(solids, true))  # only the two side walls within 4.5 m
    pred = SE2(true.x + 0.08, true.y + 0.04, math.radians(1.0))
    res = match(pts, *counts(lo), (0.0, 0.0), RES, pred, wide_prior(), mc)
    assert res.accepted and res.constrained == 2
    # Across the corridor and in heading the walls pin the pose ...
    assert abs(res.pose.y - true.y) < 0.01
    assert abs(math.degrees(res.pose.theta)) < 0.2
    # ... along it nothing does: the prediction stands.
    assert res.pose.x == pytest.approx(pred.x, abs=1e-3)
    evals = np.linalg.eigvalsh(res.information)
    assert evals[0] < mc.min_information <= evals[1]


def test_nothing_to_match_is_refused(mc) -> None:
    lo, solids = room()
    pose = SE2(6.0, 5.0, 0.0)
    empty = np.zeros_like(lo)
    res = match(
        points_of(cast(solids, pose)), *counts(empty), (0.0, 0.0), RES, pose, wide_prior(), mc
    )
    assert not res.accepted and res.pose == pose and res.reason == "few points"
    few = points_of(cast(solids, pose)[:5])
    res = match(few, *counts(lo), (0.0, 0.0), RES, pose, wide_prior(), mc)
    assert not res.accepted and res.reason == "few points"


def test_points_off_the_map_are_not_matched(mc) -> None:
    """New structure beyond the mapped part (unknown cells) is left out."""
    lo, solids = room()
    true = SE2(8.0, 4.0, 0.6)
    xy = cast(solids, true)
    half = lo.copy()
    half[:, int(10.0 / RES) :] = 0.0  # the east wall never seen
    res = match(points_of(xy), *counts(half), (0.0, 0.0), RES, true, wide_prior(), mc)
    world = true.apply(xy)
    assert res.points == int((world[:, 0] < 10.0).sum())


def test_match_is_deterministic(mc) -> None:
    lo, solids = room()
    true = SE2(8.0, 4.0, 0.6)
    pts = points_of(cast(solids, true))
    pred = SE2(8.05, 3.97, 0.62)
    a = match(pts, *counts(lo), (0.0, 0.0), RES, pred, wide_prior(), mc)
    b = match(pts, *counts(lo), (0.0, 0.0), RES, pred, wide_prior(), mc)
    assert a.pose == b.pose and np.array_equal(a.information, b.information)


def test_points_and_noise_models(mc) -> None:
    xy = np.array([[1.0, 0.0], [3.0, 0.0], [9.0, 0.0]])
    p = match_points(xy, np.array([1.0, 3.0, 9.0]), 19.2, 0.15, dataclasses.replace(mc, stride=1))
    assert p.xy.shape == (2, 2)  # 9 m is beyond max_range
    assert p.sigma[0] < p.sigma[1]
    q = odometry_noise(1.0, 0.0, mc)
    assert math.degrees(math.sqrt(q[2, 2])) == pytest.approx(mc.odom_heading_noise_deg)
    assert math.sqrt(q[0, 0]) == pytest.approx(mc.odom_trans_noise)
    assert np.all(np.diag(covariance_floor(mc)) > 0)


# --------------------------------------------------------------------------- mapper


def room_radial(solids, pose: SE2, n: int = 160) -> RadialMap:
    """A radial map (camera at the robot centre) of the room seen from ``pose``."""
    ang = np.radians(np.linspace(45.0, -45.0, n))
    xy_all = cast(solids, pose, n=n, half_deg=45.0, max_range=50.0)
    r = np.hypot(xy_all[:, 0], xy_all[:, 1])
    bearing = np.arctan2(xy_all[:, 1], xy_all[:, 0])
    assert r.shape == ang.shape
    rng = np.where(r <= 5.0, r, np.inf)
    has = np.isfinite(rng)
    return RadialMap(
        t=0.0,
        origin=np.zeros(2),
        bearing=bearing,
        range=rng,
        free_range=np.where(has, rng, 5.0),
        points=xy_all[has],
        point_columns=np.flatnonzero(has).astype(np.intp),
        heights=np.full(int(has.sum()), 0.5),
        max_range=6.0,
    )


def drive(cfg: OccupancyConfig, head: TrinocularHead, localise: bool):
    """Turn slowly on the spot in the room; after 20 views the odometry's heading
    slips by 2 degrees."""
    _, solids = room()
    mc = dataclasses.replace(cfg.scan_match, enabled=True)
    mapper = OccupancyMapper(dataclasses.replace(cfg, scan_match=mc), head, localise=localise)
    grid = None
    for k in range(40):
        true = SE2(4.0, 6.0, math.radians(0.5 * k + 160.0))
        odom = SE2(4.0, 6.0, true.theta + (math.radians(2.0) if k >= 20 else 0.0))
        grid = mapper.update(room_radial(solids, true), odom, 0.1 * k)
    return mapper, grid, true, odom


def test_mapper_exposes_its_frame_and_correction(config: Config, head) -> None:
    cfg = dataclasses.replace(config.mapping.occupancy, range_bias=0.0)
    mapper, grid, true, odom = drive(cfg, head, localise=True)
    assert grid.frame == "grid" and grid.pose is not None
    assert mapper.last_match is not None and mapper.last_match.accepted
    assert (grid.correction @ odom).theta == pytest.approx(grid.pose.theta, abs=1e-9)
    assert mapper.correction == grid.correction
    _, plain, _, _ = drive(cfg, head, localise=False)
    assert plain.frame == "odom" and plain.pose == odom
    assert np.allclose(plain.correction.as_tuple(), 0.0, atol=1e-12)


def test_reference_pose_places_the_readings(config: Config, head) -> None:
    """A reference pose (the wall model's) predicts the grid pose instead of the odometry."""
    cfg = dataclasses.replace(config.mapping.occupancy, range_bias=0.0)
    _, solids = room()
    mapper = OccupancyMapper(cfg, head, localise=False)
    true = SE2(8.5, 6.5, 0.2)
    odom = SE2(8.4, 6.6, 0.25)
    grid = mapper.update(room_radial(solids, true), odom, 0.0, reference=true)
    assert grid.frame == "grid" and grid.pose == true
    assert (grid.correction @ odom).distance_to(true) < 1e-9


def test_mapper_with_localisation_is_deterministic(config: Config, head) -> None:
    cfg = dataclasses.replace(config.mapping.occupancy, range_bias=0.0)
    _, a, _, _ = drive(cfg, head, localise=True)
    _, b, _, _ = drive(cfg, head, localise=True)
    assert np.array_equal(a.log_odds, b.log_odds) and a.correction == b.correction
