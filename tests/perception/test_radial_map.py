"""Radial map: nearest obstacle per column from disparity, against known geometry."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from robot.core.camera import TrinocularHead
from robot.core.config import Config, RadialMapConfig
from robot.perception.dense_stereo import DenseStereo, DisparityImage
from robot.perception.radial_map import RadialMap, RadialMapper, RayTable, compute_radial_map


@pytest.fixture(scope="module")
def rm_cfg(config: Config) -> RadialMapConfig:
    return config.perception.radial_map


def _scene_disparity(
    head: TrinocularHead,
    wall_x: float | None,
    wall_z: tuple[float, float] = (0.0, 3.0),
    floor: bool = True,
) -> np.ndarray:
    """Exact disparity (H, W) of a floor and a wall ``x = wall_x`` (robot frame)
    spanning heights ``wall_z``; NaN where the ray meets nothing."""
    rays = RayTable.from_head(head)
    q, pos = rays.q, rays.position
    depth = np.full(q.shape[1:], np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        if floor:
            z_floor = np.where(q[2] < 0, -pos[2] / q[2], np.inf)
            depth = np.minimum(depth, z_floor)
        if wall_x is not None:
            z_wall = np.where(q[0] > 0, (wall_x - pos[0]) / q[0], np.inf)
            h = pos[2] + z_wall * q[2]
            z_wall = np.where((h >= wall_z[0]) & (h <= wall_z[1]), z_wall, np.inf)
            depth = np.minimum(depth, z_wall)
    d = rays.fb / depth
    d[~np.isfinite(depth)] = np.nan
    return d.astype(np.float32)


def _expected_wall_range(head: TrinocularHead, wall_x: float) -> np.ndarray:
    rays = RayTable.from_head(head)
    return (wall_x - rays.position[0]) / np.cos(rays.bearing)


def test_wall_and_floor_give_the_wall_range(
    head: TrinocularHead, rm_cfg: RadialMapConfig, config: Config
) -> None:
    wall_x = 3.0
    rm = compute_radial_map(_scene_disparity(head, wall_x), head, rm_cfg, config.body.height, 2.0)
    assert isinstance(rm, RadialMap) and rm.t == 2.0 and rm.width == head.intrinsics.width
    expected = _expected_wall_range(head, wall_x)
    np.testing.assert_allclose(rm.range, expected, rtol=1e-4)
    np.testing.assert_allclose(rm.free_range, rm.range)
    assert rm.points.shape == (head.intrinsics.width, 2)
    np.testing.assert_array_equal(rm.point_columns, np.arange(head.intrinsics.width))
    np.testing.assert_allclose(rm.points[:, 0], wall_x, atol=1e-6)
    back = rm.origin + rm.range[:, None] * np.stack([np.cos(rm.bearing), np.sin(rm.bearing)], -1)
    np.testing.assert_allclose(back, rm.points, atol=1e-6)
    assert np.all((rm.heights > rm_cfg.min_height) & (rm.heights < config.body.height))


def test_floor_alone_is_free_not_an_obstacle(
    head: TrinocularHead, rm_cfg: RadialMapConfig, config: Config
) -> None:
    rm = compute_radial_map(_scene_disparity(head, None), head, rm_cfg, config.body.height)
    assert np.all(np.isinf(rm.range))
    assert rm.points.shape == (0, 2)
    assert np.all(rm.free_range <= rm_cfg.max_range)
    assert np.all(rm.free_range > 0.8 * rm_cfg.max_range)


def test_noisy_floor_makes_no_phantom_obstacles(
    head: TrinocularHead, rm_cfg: RadialMapConfig, config: Config
) -> None:
    d = _scene_disparity(head, None)
    rng = np.random.default_rng(0)
    noisy = d + rng.uniform(-0.9, 0.9, d.shape).astype(np.float32) * rm_cfg.disparity_noise
    rm = compute_radial_map(noisy, head, rm_cfg, config.body.height)
    assert np.isinf(rm.range).mean() > 0.99


def test_only_the_collision_band_counts(
    head: TrinocularHead, rm_cfg: RadialMapConfig, config: Config
) -> None:
    body = config.body.height
    shelf = _scene_disparity(head, 2.0, (body + 0.2, body + 1.0), floor=True)
    assert np.isinf(compute_radial_map(shelf, head, rm_cfg, body).range).all()
    board = _scene_disparity(head, 2.0, (0.0, rm_cfg.min_height * 0.5), floor=True)
    assert np.isinf(compute_radial_map(board, head, rm_cfg, body).range).all()
    table = _scene_disparity(head, 2.0, (0.6, 0.8), floor=True)
    rm = compute_radial_map(table, head, rm_cfg, body)
    np.testing.assert_allclose(rm.range, _expected_wall_range(head, 2.0), rtol=1e-4)


def test_far_obstacles_are_ignored(
    head: TrinocularHead, rm_cfg: RadialMapConfig, config: Config
) -> None:
    d = _scene_disparity(head, rm_cfg.max_range + 2.0)
    rm = compute_radial_map(d, head, rm_cfg, config.body.height)
    assert np.isinf(rm.range).all()
    assert np.all(rm.free_range <= rm_cfg.max_range)


def test_an_obstacle_just_within_the_range_limit_keeps_its_far_pixels(
    head: TrinocularHead, rm_cfg: RadialMapConfig, config: Config
) -> None:
    """Noisy pixels of a wall just inside max_range that read beyond it still count:
    the range is not biased short by the cut (which applies to the column's range)."""
    wall_x = rm_cfg.max_range - 0.1
    d = _scene_disparity(head, wall_x, floor=False)
    rng = np.random.default_rng(4)
    noisy = (d + rng.normal(0.0, 0.15, d.shape)).astype(np.float32)
    rm = compute_radial_map(noisy, head, rm_cfg, config.body.height)
    centre = slice(head.intrinsics.width // 2 - 20, head.intrinsics.width // 2 + 20)
    expected = _expected_wall_range(head, wall_x)[centre]
    got = rm.range[centre]
    assert np.isfinite(got).all() and np.all(got <= rm_cfg.max_range)
    # The robust column maximum reads short by a fraction of a pixel, not by the cut.
    assert np.median(expected - got) < 0.1


def test_a_few_stray_pixels_are_not_an_obstacle(
    head: TrinocularHead, rm_cfg: RadialMapConfig, config: Config
) -> None:
    cfg = dataclasses.replace(rm_cfg, min_pixels=4)
    d = _scene_disparity(head, 4.0)
    horizon = int(round(head.reference.horizon_row()))
    d[horizon - 20 : horizon - 17, 100] = 40.0  # three strays in column 100
    d[horizon - 20 : horizon - 16, 200] = 40.0  # four in column 200: an obstacle
    rm = compute_radial_map(d, head, cfg, config.body.height)
    expected = _expected_wall_range(head, 4.0)
    assert rm.range[100] == pytest.approx(expected[100], rel=1e-4)
    near = float(head.depth_from_disparity(40.0))
    assert rm.range[200] == pytest.approx(
        near * np.hypot(1.0, (200 - head.intrinsics.cx) / head.intrinsics.fx), rel=1e-3
    )


def test_invalid_pixels_leave_columns_unknown(
    head: TrinocularHead, rm_cfg: RadialMapConfig, config: Config
) -> None:
    d = _scene_disparity(head, 3.0)
    d[:, :50] = np.nan
    rm = compute_radial_map(d, head, rm_cfg, config.body.height)
    assert np.all(np.isinf(rm.range[:50])) and np.all(rm.free_range[:50] == 0.0)
    assert np.all(np.isfinite(rm.range[50:]))


def test_rendered_scene_against_true_depth(config: Config, head: TrinocularHead) -> None:
    render = pytest.importorskip("robot.sim.render")
    from robot.core.camera import Rig
    from robot.core.messages import SensorFrames
    from robot.sim.worldfile import load_world

    world = load_world("hallway")
    renderer = render.Renderer(world, Rig.from_config(config.rig), config.sim)
    views = renderer.render(world.start, 0.0, np.random.default_rng(1))
    stereo = DenseStereo(config.perception.dense_stereo, head)
    mapper = RadialMapper(config.perception.radial_map, head, config.body.height)
    frames = SensorFrames(0.0, views.ref, views.right, views.top, None, None)
    rm = mapper.update(stereo.update(frames, 0.0), 0.0)
    truth_d = head.disparity_from_depth(renderer.depth("ref", views.cast).astype(np.float64))
    truth_d[~np.isfinite(truth_d)] = np.nan
    truth = compute_radial_map(
        truth_d.astype(np.float32), head, config.perception.radial_map, config.body.height
    )
    seen = np.isfinite(truth.range)
    assert seen.mean() > 0.5
    agree = np.isfinite(rm.range) == seen
    assert agree.mean() > 0.95
    both = np.isfinite(rm.range) & seen
    rel = np.abs(rm.range[both] - truth.range[both]) / truth.range[both]
    assert np.median(rel) < 0.05
    assert np.percentile(rel, 95) < 0.15


def test_bad_input(head: TrinocularHead, rm_cfg: RadialMapConfig, config: Config) -> None:
    d = _scene_disparity(head, 3.0)
    with pytest.raises(ValueError, match="must be"):
        compute_radial_map(d[:, :-1], head, rm_cfg, config.body.height)
    with pytest.raises(ValueError, match="float"):
        compute_radial_map(d.astype(np.int16), head, rm_cfg, config.body.height)
    with pytest.raises(ValueError, match="min_height"):
        compute_radial_map(d, head, rm_cfg, rm_cfg.min_height)
    with pytest.raises(ValueError, match="min_height"):
        RadialMapper(rm_cfg, head, 0.0)
    mapper = RadialMapper(rm_cfg, head, config.body.height)
    with pytest.raises(ValueError, match="DisparityImage"):
        mapper.update(d, 0.0)  # type: ignore[arg-type]


def test_stage_is_deterministic(
    head: TrinocularHead, rm_cfg: RadialMapConfig, config: Config
) -> None:
    d = _scene_disparity(head, 2.5)
    img = DisparityImage(
        t=1.0,
        disparity=d,
        valid=np.isfinite(d),
        confidence=np.ones_like(d),
        code=np.zeros(d.shape, np.uint8),
        trinocular=True,
    )
    mapper = RadialMapper(rm_cfg, head, config.body.height)
    a, b = mapper.update(img, 1.0), mapper.update(img, 1.0)
    np.testing.assert_array_equal(a.range, b.range)
    np.testing.assert_array_equal(a.points, b.points)
    mapper.reset()
