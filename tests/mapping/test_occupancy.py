"""Occupancy grid: single rays, bounds, moving obstacles, growth, ROS files, bad input."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from robot.core.config import Config, OccupancyConfig
from robot.core.errors import MapError
from robot.core.geometry import SE2
from robot.core.gridmap import FREE, OCCUPIED, UNKNOWN, GridMap, load_ros_map
from robot.mapping.occupancy import (
    OccupancyGrid,
    OccupancyMapper,
    beyond_edge,
    expected_range,
    integrate,
    left_rim,
    load_grid,
    logit,
    near_limit,
    ray_logodds,
    save_grid,
)
from robot.perception.radial_map import RadialMap


@pytest.fixture(scope="module")
def cfg(config: Config) -> OccupancyConfig:
    """The configured grid without the range-bias correction (known answers in metres)."""
    return dataclasses.replace(config.mapping.occupancy, range_bias=0.0)


def fan(
    rng: float | list[float],
    free: float | list[float] | None = None,
    half_deg: float = 10.0,
    n: int = 61,
    origin: tuple[float, float] = (0.0, 0.0),
) -> RadialMap:
    """A radial map of ``n`` columns over +-half_deg around the robot's +x axis."""
    bearing = np.radians(np.linspace(half_deg, -half_deg, n))
    r = np.broadcast_to(np.asarray(rng, dtype=np.float64), (n,)).copy()
    f = r.copy() if free is None else np.broadcast_to(np.asarray(free, float), (n,)).copy()
    f = np.where(np.isfinite(f), f, 0.0)
    has = np.isfinite(r)
    o = np.asarray(origin, dtype=np.float64)
    pts = o + r[has, None] * np.stack([np.cos(bearing[has]), np.sin(bearing[has])], axis=-1)
    return RadialMap(
        t=0.0,
        origin=o,
        bearing=bearing,
        range=r,
        free_range=f,
        points=pts,
        point_columns=np.flatnonzero(has).astype(np.intp),
        heights=np.full(int(has.sum()), 0.5),
        max_range=6.0,
    )


def cell(grid: OccupancyGrid, x: float, y: float) -> tuple[int, int]:
    r, c = grid.world_to_cell(np.array([[x, y]]))
    return int(r[0]), int(c[0])


def run(
    mapper: OccupancyMapper, radial: RadialMap, n: int, pose: SE2 | None = None
) -> OccupancyGrid:
    grid = None
    for k in range(n):
        grid = mapper.update(radial, pose or SE2(), 0.1 * k)
    assert grid is not None
    return grid


# --------------------------------------------------------------------------- single rays


def test_obstacle_ray_marks_its_end_occupied_and_the_path_free(cfg, head) -> None:
    mapper = OccupancyMapper(cfg, head)
    grid = run(mapper, fan(3.0), 10)
    assert grid.occupied[cell(grid, 3.02, 0.0)]
    assert grid.occupied[cell(grid, 3.12, 0.0)]  # obstacle_depth behind the surface
    # Free from where the view reaches low obstacles to a margin before the obstacle.
    for x in np.arange(mapper.near + 0.1, 2.75, 0.05):
        assert grid.free[cell(grid, x, 0.0)], x
    # Nothing known nearer than the near limit, behind the obstacle or off the fan.
    assert grid.unknown[cell(grid, 0.3, 0.0)]
    assert grid.unknown[cell(grid, 3.6, 0.0)]
    assert grid.unknown[cell(grid, 2.0, 1.0)]
    assert grid.updates == 10


def test_one_column_alone_still_marks_its_obstacle(cfg, head) -> None:
    mapper = OccupancyMapper(cfg, head)
    r = np.full(61, np.inf)
    r[30] = 2.0
    grid = run(mapper, fan(list(r), free=[0.0] * 61), 5)
    assert grid.occupied[cell(grid, 2.02, 0.0)]
    assert grid.occupied.sum() <= 6


def test_obstacle_inside_the_near_limit_is_marked(cfg, head) -> None:
    mapper = OccupancyMapper(cfg, head)
    grid = run(mapper, fan(0.5), 5)
    assert mapper.near > 0.5
    assert grid.occupied[cell(grid, 0.52, 0.0)]
    assert not grid.free[cell(grid, 0.3, 0.0)]


def test_column_without_obstacle_is_free_up_to_its_free_extent(cfg, head) -> None:
    mapper = OccupancyMapper(cfg, head)
    grid = run(mapper, fan(np.inf, free=4.0), 10)
    assert grid.occupied.sum() == 0
    assert grid.free[cell(grid, 3.0, 0.0)]
    assert grid.unknown[cell(grid, 4.3, 0.0)]


def test_column_seen_free_to_the_range_limit_is_free_to_it(cfg, head) -> None:
    """The view ends at the radial map's range limit, not at an obstacle: no margin."""
    mapper = OccupancyMapper(cfg, head)
    limit = fan(np.inf, free=4.5)
    limit = dataclasses.replace(limit, max_range=4.5)
    grid = run(mapper, limit, 10)
    assert grid.free[cell(grid, 4.3, 0.0)]  # not 2 sigma (0.3 m) short of it
    assert grid.unknown[cell(grid, 4.7, 0.0)]
    capped = run(OccupancyMapper(cfg, head), fan(np.inf, free=6.0), 10)  # limit 6 m
    assert capped.free[cell(capped, cfg.max_range - 0.1, 0.0)]
    assert capped.unknown[cell(capped, cfg.max_range + 0.1, 0.0)]


def test_obstacles_beyond_max_range_add_nothing(cfg, head) -> None:
    mapper = OccupancyMapper(cfg, head)
    far = cfg.max_range + 0.5
    grid = run(mapper, fan(far), 10)
    assert grid.occupied.sum() == 0
    assert grid.free[cell(grid, cfg.max_range - 1.0, 0.0)]
    assert grid.unknown[cell(grid, far, 0.0)]


def test_pose_places_the_reading_in_the_odometry_frame(cfg, head) -> None:
    mapper = OccupancyMapper(cfg, head)
    pose = SE2(2.0, -1.0, math.pi / 2)
    grid = run(mapper, fan(3.0, origin=(0.15, 0.06)), 10, pose)
    cam = pose.apply(np.array([0.15, 0.06]))
    assert grid.occupied[cell(grid, cam[0], cam[1] + 3.02)]
    assert grid.free[cell(grid, cam[0], cam[1] + 2.0)]


def test_range_bias_moves_the_obstacle_out(config, head) -> None:
    biased = config.mapping.occupancy
    assert biased.range_bias > 0
    fb = head.intrinsics.fx * head.baseline_right
    expected = float(expected_range(np.array([3.0]), fb, biased.range_bias)[0])
    assert expected == pytest.approx(fb / (fb / 3.0 - biased.range_bias))
    grid = run(OccupancyMapper(biased, head), fan(3.0), 10)
    assert grid.occupied[cell(grid, expected + 0.02, 0.0)]
    assert grid.free[cell(grid, 2.7, 0.0)]


def test_uncertainty_grows_with_range(cfg, head) -> None:
    mapper = OccupancyMapper(cfg, head)
    near = run(mapper, fan(1.5), 10)
    mapper.reset()
    far = run(mapper, fan(4.5), 10)
    # The free ray stops farther before a far obstacle (2 sigma, sigma ~ r^2).
    last_free_near = max(x for x in np.arange(0.8, 1.5, 0.01) if near.free[cell(near, x, 0.0)])
    last_free_far = max(x for x in np.arange(3.0, 4.5, 0.01) if far.free[cell(far, x, 0.0)])
    assert 1.5 - last_free_near < 4.5 - last_free_far


def test_ray_logodds_goes_from_free_to_occupied_to_nothing(cfg) -> None:
    s = np.array([1.0, 2.9, 3.0, 3.1, 3.15, 5.0])
    v = ray_logodds(s, 3.0, 0.05, cfg)
    assert v[0] == pytest.approx(-cfg.miss_logodds)
    assert v[1] < 0 < v[3]
    assert v[3] == pytest.approx(cfg.hit_logodds)
    assert abs(v[5]) < 1e-6  # occluded: no information
    assert np.all(np.diff(v[:4]) >= 0)


# --------------------------------------------------------------------------- bounds, motion


def test_probabilities_stay_bounded_after_many_updates(cfg, head) -> None:
    mapper = OccupancyMapper(cfg, head)
    grid = run(mapper, fan(3.0), 300)
    assert grid.log_odds.max() <= cfg.max_logodds + 1e-6
    assert grid.log_odds.min() >= cfg.min_logodds - 1e-6
    p = grid.probability
    assert p.max() < 1.0 and p.min() > 0.0
    assert p.max() <= 1.0 / (1.0 + math.exp(-cfg.max_logodds)) + 1e-6


def test_a_moved_obstacle_is_forgotten(cfg, head) -> None:
    mapper = OccupancyMapper(cfg, head)
    grid = run(mapper, fan(2.0), 50)
    assert grid.occupied[cell(grid, 2.02, 0.0)]
    # The person walks away: the ray now reaches a wall at 4 m.
    grid = run(mapper, fan(4.0), 15)
    assert grid.free[cell(grid, 2.02, 0.0)]
    assert grid.occupied[cell(grid, 4.02, 0.0)]
    # ... and back: the freed cell turns occupied again.
    grid = run(mapper, fan(2.0), 5)
    assert grid.occupied[cell(grid, 2.02, 0.0)]


def test_weak_evidence_does_not_pile_up(cfg) -> None:
    lo = np.zeros((1, 3), dtype=np.float32)
    delta = np.array([[0.2, -0.2, 0.0]], dtype=np.float32)
    for _ in range(100):
        lo = integrate(lo, delta, cfg)
    np.testing.assert_allclose(lo, cfg.evidence_repeats * delta, rtol=1e-6)
    # Evidence of the other sign moves the cell at once.
    lo = integrate(lo, np.array([[-0.4, 0.4, 0.0]], dtype=np.float32), cfg)
    np.testing.assert_allclose(lo, [[0.8 - 0.4, -0.8 + 0.4, 0.0]], atol=1e-6)


def test_mixed_pixels_beyond_an_occluding_edge_add_no_obstacle() -> None:
    r = np.array([2.0, 2.0, 2.0, 2.6, 3.0, 3.0, 3.0, 3.0, np.inf])
    flags = beyond_edge(r, 2, 0.4)
    np.testing.assert_array_equal(flags, [0, 0, 0, 1, 1, 0, 0, 0, 0])  # 3.0 - 2.6 is no jump
    assert not beyond_edge(r, 0, 0.4).any()


def test_a_mixed_column_is_free_only_up_to_its_occluder(cfg, head) -> None:
    """Beyond an occluding edge (a person at 2 m, the wall at 4 m) a column that
    reads 2.5 m (mixed pixels) frees nothing of the person and marks nothing."""
    r = np.full(61, 4.0)
    r[25:31] = 2.0  # the occluder, columns 25-30
    r[31] = 2.5  # the mixed column just beyond its edge
    mapper = OccupancyMapper(cfg, head)
    grid = run(mapper, fan(list(r)), 10)
    bearing = math.radians(np.linspace(10.0, -10.0, 61)[31])
    along = np.array([math.cos(bearing), math.sin(bearing)])
    assert not grid.occupied[cell(grid, *(2.52 * along))]
    assert not grid.free[cell(grid, *(2.1 * along))]  # behind the occluder's range
    assert grid.free[cell(grid, *(1.5 * along))]
    plain = OccupancyMapper(dataclasses.replace(cfg, edge_columns=0), head)
    g0 = run(plain, fan(list(r)), 10)
    assert g0.occupied[cell(g0, *(2.52 * along))]  # without the rule: a false obstacle


FB = 160.0 * 0.12  # fx * baseline of the default head, px m


def test_left_rim_is_the_right_cameras_occlusion_band() -> None:
    """A person at 2 m before a wall at 4 m: disparity step 4.8 px, so with
    spread 3 the band is 15 columns; an object narrower than its band, a
    slanted wall and anything with occlusion_columns 0 keep every column."""
    r = np.full(100, 4.0)
    r[20:60] = 2.0  # wide: its left 15 columns are flagged
    r[70:72] = 2.0  # thin (2 columns < band): kept
    flags = left_rim(r, FB, 16, 3.0, 0.2, 5.0)
    np.testing.assert_array_equal(np.flatnonzero(flags), np.arange(20, 35))
    assert not left_rim(r, FB, 0, 3.0, 0.2, 5.0).any()
    narrow = left_rim(r, FB, 4, 3.0, 0.2, 5.0)  # the search caps the band
    np.testing.assert_array_equal(np.flatnonzero(narrow), np.arange(20, 24))
    slanted = np.linspace(4.0, 1.0, 100)  # range falls by 3 cm per column
    assert not left_rim(slanted, FB, 16, 3.0, 0.2, 5.0).any()
    # No surface to the left (nothing within range) counts as far.
    open_left = np.full(60, np.inf)
    open_left[20:] = 2.0
    assert left_rim(open_left, FB, 16, 3.0, 0.2, 5.0)[20]


def test_an_occlusion_band_adds_no_obstacle_but_a_thin_object_stays(cfg, head) -> None:
    """The wide occluder's left rim (where the matcher spreads its disparity
    over hidden background) marks nothing; its far side and a thin post do."""
    r = np.full(61, 4.0)
    r[10:40] = 2.0  # a person, columns 10-39 (bearings +6.7 ... -2.7 deg)
    r[50:52] = 2.0  # a thin post
    mapper = OccupancyMapper(cfg, head)
    grid = run(mapper, fan(list(r)), 10)
    bearings = np.radians(np.linspace(10.0, -10.0, 61))

    def at(col: int, rng: float) -> tuple[int, int]:
        return cell(grid, rng * math.cos(bearings[col]), rng * math.sin(bearings[col]))

    assert not grid.occupied[at(11, 2.05)]  # in the band
    assert grid.occupied[at(35, 2.05)]  # beyond the band
    assert grid.occupied[at(50, 2.05)]  # the thin post
    plain = OccupancyMapper(dataclasses.replace(cfg, occlusion_columns=0), head)
    g0 = run(plain, fan(list(r)), 10)
    r0, c0 = cell(g0, 2.05 * math.cos(bearings[11]), 2.05 * math.sin(bearings[11]))
    assert g0.occupied[r0, c0]  # without the rule the band is marked


def test_far_obstacles_need_more_evidence(cfg, head) -> None:
    """Beyond hit_full_range one reading's obstacle evidence falls as 1/range^2."""
    near_cfg = dataclasses.replace(cfg, hit_full_range=3.0, max_range=6.0)
    far = OccupancyMapper(near_cfg, head)
    grid1 = run(far, fan(4.0), 1)
    full = OccupancyMapper(dataclasses.replace(near_cfg, hit_full_range=100.0), head)
    grid2 = run(full, fan(4.0), 1)
    c = cell(grid1, 4.1, 0.0)
    assert 0.0 < grid1.log_odds[c] < grid2.log_odds[c]
    assert grid1.log_odds[c] == pytest.approx(grid2.log_odds[c] * (3.0 / 4.0) ** 2, rel=1e-5)
    assert run(far, fan(4.0), 20).occupied[c]  # repeated readings still mark it


def test_near_limit_of_the_default_head(head) -> None:
    # Camera 1.15 m up, lowest row 179 px below the horizon with fy 160.
    slope = (head.intrinsics.height - 1 - head.intrinsics.cy) / head.intrinsics.fy
    assert near_limit(head, 0.3) == pytest.approx((1.15 - 0.3) / slope)
    assert near_limit(head, 2.0) == 0.0


# --------------------------------------------------------------------------- growth


def test_grid_grows_and_keeps_its_cells(cfg, head) -> None:
    small = dataclasses.replace(cfg, initial_size=4.0, grow_margin=1.0)
    mapper = OccupancyMapper(small, head)
    first = run(mapper, fan(1.5), 5)
    assert first.shape == (80, 80)
    hit = first.log_odds[cell(first, 1.52, 0.0)]
    grown = run(mapper, fan(1.5), 2, SE2(6.0, 3.0, 0.0))
    assert grown.shape[0] > 80 and grown.shape[1] > 80
    assert grown.log_odds[cell(grown, 1.52, 0.0)] == hit
    assert grown.occupied[cell(grown, 7.52, 3.0)]
    for v in grown.origin:
        assert abs(v / small.resolution - round(v / small.resolution)) < 1e-9


def test_grid_never_grows_beyond_max_size(cfg, head) -> None:
    capped = dataclasses.replace(cfg, initial_size=4.0, max_size=6.0, grow_margin=1.0)
    mapper = OccupancyMapper(capped, head)
    grid = run(mapper, fan(2.0), 2, SE2(30.0, 0.0, 0.0))
    assert max(grid.shape) <= round(6.0 / capped.resolution)


# --------------------------------------------------------------------------- message, files


def test_message_is_a_frozen_copy(cfg, head) -> None:
    mapper = OccupancyMapper(cfg, head)
    grid = run(mapper, fan(3.0), 3)
    with pytest.raises(dataclasses.FrozenInstanceError):
        grid.t = 1.0  # type: ignore[misc]
    with pytest.raises(ValueError):
        grid.log_odds[0, 0] = 1.0
    before = grid.log_odds.copy()
    run(mapper, fan(2.0), 3)
    np.testing.assert_array_equal(grid.log_odds, before)
    assert np.array_equal(grid.unknown, ~(grid.occupied | grid.free))


def test_to_gridmap_keeps_the_three_classes(cfg, head) -> None:
    grid = run(OccupancyMapper(cfg, head), fan([3.0] * 30 + [np.inf] * 31, free=4.0), 8)
    gm = grid.to_gridmap()
    np.testing.assert_array_equal(gm.occupied, grid.occupied)
    np.testing.assert_array_equal(gm.free, grid.free)
    np.testing.assert_array_equal(gm.unknown, grid.unknown)
    assert gm.origin == (grid.origin[0], grid.origin[1], 0.0)
    assert (gm.occupied_thresh, gm.free_thresh) == (0.65, 0.196)


def test_ros_round_trip_gives_identical_classes(cfg, head, tmp_path: Path) -> None:
    grid = run(OccupancyMapper(cfg, head), fan([3.0] * 30 + [np.inf] * 31, free=4.0), 8)
    path = save_grid(grid, tmp_path, "m")
    meta = (tmp_path / "m.yaml").read_text()
    assert "mode: trinary" in meta and "occupied_thresh: 0.65" in meta
    assert "free_thresh: 0.196" in meta and (tmp_path / "m.pgm").is_file()
    back = load_grid(path, cfg)
    assert back.shape == grid.shape and back.origin == grid.origin
    np.testing.assert_array_equal(back.occupied, grid.occupied)
    np.testing.assert_array_equal(back.free, grid.free)
    np.testing.assert_array_equal(back.unknown, grid.unknown)
    ros = load_ros_map(path)  # what map_server would read
    np.testing.assert_array_equal(ros.occupied, grid.occupied)
    np.testing.assert_array_equal(ros.free, grid.free)
    # A loaded map can seed the mapper (e.g. a map built while alone).
    mapper = OccupancyMapper(cfg, head)
    mapper.reset(back)
    assert mapper.grid is not None
    np.testing.assert_array_equal(mapper.grid.occupied, grid.occupied)


def test_hand_written_ros_map_loads_with_negate_and_origin(cfg, tmp_path: Path) -> None:
    img = np.full((4, 6), 254, np.uint8)  # free
    img[0, 0] = 0  # top-left pixel: largest y, smallest x -> occupied
    img[3, 5] = 205  # bottom-right: unknown
    cv2.imwrite(str(tmp_path / "hand.pgm"), img)
    (tmp_path / "hand.yaml").write_text(
        "image: hand.pgm\nresolution: 0.05\norigin: [1.5, -0.25, 0.0]\n"
        "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    g = load_grid(tmp_path / "hand.yaml", cfg)
    assert g.shape == (4, 6) and g.origin == (1.5, -0.25)
    assert g.occupied[3, 0] and g.occupied.sum() == 1
    assert g.unknown[0, 5] and g.unknown.sum() == 1
    assert g.free.sum() == 22
    assert cell(g, 1.5 + 0.025, -0.25 + 3 * 0.05 + 0.025) == (3, 0)
    (tmp_path / "neg.yaml").write_text(
        "image: hand.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 1\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    neg = load_grid(tmp_path / "neg.yaml", cfg)
    assert neg.free[3, 0] and neg.occupied[1, 2]


def test_loading_a_rotated_or_mismatched_map_names_the_problem(cfg, tmp_path: Path) -> None:
    cells = np.zeros((3, 3), np.int8)
    with pytest.raises(MapError, match="origin.*yaw 0"):
        OccupancyGrid.from_gridmap(GridMap(cells, 0.05, (0.0, 0.0, 0.3)), cfg)
    with pytest.raises(MapError, match="resolution"):
        OccupancyGrid.from_gridmap(GridMap(cells, 0.1), cfg)
    graded = GridMap(np.array([[UNKNOWN, FREE, OCCUPIED, 70, 10, 40]], np.int8), 0.05)
    g = OccupancyGrid.from_gridmap(graded, cfg)
    np.testing.assert_array_equal(g.occupied, [[0, 0, 1, 1, 0, 0]])
    np.testing.assert_array_equal(g.free, [[0, 1, 0, 0, 1, 0]])


# --------------------------------------------------------------------------- determinism, bad input


def test_same_readings_same_grid(cfg, head) -> None:
    rng = np.random.default_rng(3)
    maps = [fan(list(rng.uniform(1.0, 5.0, 61))) for _ in range(20)]
    poses = [SE2(*rng.uniform(-1, 1, 3)) for _ in range(20)]
    grids = []
    for _ in range(2):
        mapper = OccupancyMapper(cfg, head)
        for k, (m, p) in enumerate(zip(maps, poses, strict=True)):
            g = mapper.update(m, p, float(k))
        grids.append(g)
    np.testing.assert_array_equal(grids[0].log_odds, grids[1].log_odds)
    assert grids[0].origin == grids[1].origin


def test_reset_forgets(cfg, head) -> None:
    mapper = OccupancyMapper(cfg, head)
    run(mapper, fan(3.0), 3)
    mapper.reset()
    assert mapper.grid is None


def test_bad_input_is_named(cfg, head) -> None:
    mapper = OccupancyMapper(cfg, head)
    good = fan(3.0)
    with pytest.raises(ValueError, match="radial must be a RadialMap"):
        mapper.update("radial", SE2(), 0.0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="odom_pose must be an SE2"):
        mapper.update(good, (0, 0, 0), 0.0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="t must be finite"):
        mapper.update(good, SE2(), math.nan)
    with pytest.raises(ValueError, match="NaN"):
        mapper.update(dataclasses.replace(good, range=np.full(61, np.nan)), SE2(), 0.0)
    with pytest.raises(ValueError, match=r"radial.free_range must be \(61,\)"):
        mapper.update(dataclasses.replace(good, free_range=np.zeros(5)), SE2(), 0.0)
    with pytest.raises(ValueError, match=">= 0"):
        mapper.update(dataclasses.replace(good, range=np.full(61, -1.0)), SE2(), 0.0)
    assert mapper.grid is None


def test_inconsistent_config_is_refused(cfg, head) -> None:
    with pytest.raises(ValueError, match="min_logodds"):
        OccupancyMapper(dataclasses.replace(cfg, min_logodds=-1.0), head)
    with pytest.raises(ValueError, match="max_logodds"):
        OccupancyMapper(dataclasses.replace(cfg, max_logodds=0.5), head)
    with pytest.raises(ValueError, match="max_size"):
        OccupancyMapper(dataclasses.replace(cfg, initial_size=50.0, max_size=10.0), head)
    assert logit(0.5) == 0.0


def test_a_head_that_cannot_see_the_floor_claims_no_free_space(cfg, head) -> None:
    high = dataclasses.replace(cfg, low_obstacle_height=0.0)
    level = dataclasses.replace(
        head,
        reference=dataclasses.replace(
            head.reference,
            intrinsics=dataclasses.replace(head.reference.intrinsics, cy=head.intrinsics.height),
        ),
    )
    mapper = OccupancyMapper(high, level)
    assert mapper.near == math.inf
    grid = run(mapper, fan(3.0), 5)
    assert grid.free.sum() == 0 and grid.occupied[cell(grid, 3.02, 0.0)]


def random_scene(rng: np.random.Generator, n: int = 320) -> RadialMap:
    """A radial map with gaps, occluding edges, left rims, far and range-limit columns."""
    r = rng.uniform(0.3, 7.0, n)
    r[rng.random(n) < 0.2] = np.inf
    for _ in range(6):  # objects: runs of one range
        a = int(rng.integers(0, n))
        r[a : a + int(rng.integers(1, 30))] = rng.uniform(0.4, 6.0)
    free = np.where(np.isfinite(r), r, rng.choice([rng.uniform(0.2, 8.0), 6.0]))
    free = np.minimum(free, rng.uniform(0.0, 9.0, n))
    return dataclasses.replace(fan(r, free, half_deg=30.0, n=n), free_range=free)


@pytest.mark.parametrize("near", [0.0, 0.62, math.inf])
def test_compiled_column_rules_equal_the_numpy_ones(cfg, head, near, monkeypatch) -> None:
    import robot.mapping.occupancy as occ

    fb = OccupancyMapper(cfg, head).fb
    rng = np.random.default_rng(7)
    for _ in range(150):
        radial = random_scene(rng)
        with np.errstate(invalid="ignore"):
            want = occ.column_ends_numpy(radial, fb, cfg, near)
        monkeypatch.setattr(occ, "JIT_AVAILABLE", True)
        got = occ.column_ends(radial, fb, cfg, near)
        for name, a, b in zip(("r", "sigma", "end", "hit"), got, want, strict=True):
            np.testing.assert_array_equal(a, b, err_msg=name)


def test_compiled_rasterisation_equals_the_numpy_one(cfg, head, monkeypatch) -> None:
    import robot.mapping.occupancy as occ

    mapper = OccupancyMapper(cfg, head)
    rng = np.random.default_rng(8)
    touched = 0
    for k in range(60):
        radial = random_scene(rng)
        pose = SE2(rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-math.pi, math.pi))
        args = (radial, pose, (-10.0, -10.0), cfg.resolution, mapper.fb, cfg, mapper.near)
        monkeypatch.setattr(occ, "JIT_AVAILABLE", False)
        with np.errstate(invalid="ignore"):
            want = occ.rasterise(*args)
        monkeypatch.setattr(occ, "JIT_AVAILABLE", True)
        got = occ.rasterise(*args)
        assert (got is None) == (want is None), k
        if got is not None:
            assert got.box == want.box
            np.testing.assert_array_equal(got.delta, want.delta)
            touched += int((got.delta > 0).sum())
    assert touched > 1000  # the scenes do mark obstacles
