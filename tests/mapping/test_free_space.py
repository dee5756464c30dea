"""Visual free space: view polygons, merging, low obstacles, and rendered scenes
checked against the true occupancy."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from robot.core.camera import Rig
from robot.core.config import Config, FreeSpaceConfig
from robot.core.geometry import SE2, points_in_polygon
from robot.mapping.free_space import (
    CONFIRMED,
    FREE,
    LOW,
    OBSTACLE,
    RIBBON,
    SEEN,
    FreeSpace,
    FreeSpaceMapper,
    MatchView,
    floor_band_matches,
    floor_band_row,
    low_obstacles,
    parallax_verified,
    view_polygon,
)
from robot.perception.edge_stereo import match_frame
from tests.mapping.support import make_matches, wall_points


@pytest.fixture(scope="module")
def cfg(config: Config) -> FreeSpaceConfig:
    return config.mapping.free_space


def wall_ahead(x: float = 3.0) -> np.ndarray:
    """Robot-frame points of a wall across the view at distance x."""
    return np.column_stack([np.full(9, x), np.linspace(1.6, -1.6, 9)])


def test_view_polygon_is_bounded_by_the_matches_and_the_cameras(head, cfg) -> None:
    m = make_matches(head, wall_ahead(3.0), depth_sigma=0.05)
    view = view_polygon(m, head, cfg, pass_width=0.8)
    assert view is not None
    cam_l = head.reference.mount.position[:2]
    cam_r = head.right.mount.position[:2]
    np.testing.assert_allclose(view.vertices[0], cam_l)
    np.testing.assert_allclose(view.vertices[-1], cam_r)
    # Every match is pulled towards the camera by depth_sigmas sigmas.
    rng = np.linalg.norm(view.chain - cam_l, axis=1)
    true = np.linalg.norm(m.points[:, :2] - cam_l, axis=1)
    assert np.all(rng < true - 0.05)
    # A wall alike in both images closes the view.
    assert np.all(view.closed)
    assert view_polygon(make_matches(head, wall_ahead()[:1]), head, cfg, 0.8) is None


def test_far_matches_are_cut_to_max_range_and_spikes_back(head, cfg) -> None:
    pts = np.array([[3.0, 1.0], [3.0, 0.5], [3.0, 0.2], [20.0, 0.05], [3.0, -0.1], [3.0, -0.5]])
    view = view_polygon(make_matches(head, pts), head, cfg, pass_width=0.8)
    assert view is not None
    rng = np.linalg.norm(view.chain - head.reference.mount.position[:2], axis=1)
    assert rng.max() <= cfg.max_range + 1e-9
    far = make_matches(head, np.array([[3.0, 1.0], [30.0, 6.0], [30.0, -6.0], [3.0, -1.0]]))
    view = view_polygon(far, head, cfg, pass_width=0.8)
    assert (
        view is not None and float(np.linalg.norm(view.chain, axis=1).max()) <= cfg.max_range + 0.2
    )
    # The lone far match between near ones is a spike: back to its neighbours.
    spike = view_polygon(make_matches(head, pts), head, cfg, pass_width=0.8)
    assert spike is not None
    assert float(np.max(spike.chain[:, 0])) < 3.5


def test_convex_object_bulges_towards_the_camera(head, cfg) -> None:
    pillar = np.array([[3.0, 0.3], [3.0, -0.3]])
    plain = view_polygon(make_matches(head, pillar), head, cfg, 0.8)
    round_ = view_polygon(make_matches(head, pillar, occluding=[1, -1]), head, cfg, 0.8)
    assert plain is not None and round_ is not None
    assert round_.chain.shape[0] == plain.chain.shape[0] + 1
    assert float(round_.chain[1, 0]) < float(plain.chain[:, 0].min()) - 0.2


def _open_door_view() -> np.ndarray:
    """An open doorway 1.2 m ahead, seen square-on: the left jamb, the free end
    of the leaf (hinged at the right jamb, opened away from the robot) 1.1 m
    deeper, the hinge; robot frame, image order."""
    return np.array([[1.2, 0.5], [2.3, -0.5], [1.2, -0.5]])


def test_a_depth_jump_is_solid_only_when_too_narrow_for_the_robot(head, cfg) -> None:
    m = make_matches(head, _open_door_view())
    view = view_polygon(m, head, cfg, pass_width=0.8)
    assert view is not None
    # Both ribbons are depth jumps: the chain steps along the near range, and
    # neither the steps nor the chords (alike in both images) are solid.
    assert view.chain.shape[0] == 5 and not np.any(view.closed)
    assert view.solid.shape == (0, 2, 2)
    # Gaps narrower than the robot are solid along their chords.
    narrow = view_polygon(m, head, cfg, pass_width=2.0)
    assert narrow is not None and narrow.solid.shape == (2, 2, 2)
    np.testing.assert_allclose(narrow.solid[:, 1], narrow.chain[[2, 4]])
    # A wall across the view is solid along every chain segment.
    wall = view_polygon(make_matches(head, wall_ahead(3.0)), head, cfg, pass_width=0.8)
    assert wall is not None and wall.solid.shape == (wall.chain.shape[0] - 1, 2, 2)


def test_an_open_doorway_is_not_closed_by_the_steps_of_its_depth_jumps(head, cfg) -> None:
    mapper = FreeSpaceMapper(cfg, head, body_radius=0.325)
    # First the room seen through the doorway from further back.
    room = np.array([[1.4, 0.5], [4.0, 0.6], [4.0, -0.6], [1.4, -0.5]])
    mapper.update(make_matches(head, room - [0.2, 0.0]), SE2(), 0.0)
    out = mapper.update(make_matches(head, _open_door_view()), SE2(), 0.1)
    # The doorway's middle, on the line of its jambs and beyond: no obstacle,
    # and what the first view freed there stays free.
    for x in (1.15, 1.25, 1.35, 1.6, 2.0):
        j, i = np.floor((np.array([x, 0.0]) - np.array(out.origin)) / out.resolution).astype(int)
        assert not out.obstacle[i, j], f"obstacle in the doorway at x={x}"
        assert out.free[i, j], f"the doorway is not free at x={x}"


def test_merging_erodes_old_space_and_keeps_the_footprint(head, cfg) -> None:
    cfg = dataclasses.replace(cfg, erosion_per_rad=0.05)
    mapper = FreeSpaceMapper(cfg, head, body_radius=0.325)
    first = mapper.update(make_matches(head, wall_ahead(4.0)), SE2(), 0.0)
    assert first.area_m2 > 2.0
    assert np.all(first.free <= first.seen)
    # Turning away: the old view erodes with the motion uncertainty, the footprint stays.
    out = first
    for k in range(1, 80):
        out = mapper.update(make_matches(head, np.zeros((0, 2))), SE2(0, 0, 0.04 * k), 0.1 * k)
    assert out.erosion == pytest.approx(cfg.erosion_per_rad * 0.04 * 79, rel=1e-6)
    assert out.area_m2 < first.area_m2
    assert out.seen_area_m2 == pytest.approx(first.seen_area_m2)
    r, c = np.nonzero(out.free)
    centres = out.cell_centers(r, c)
    assert np.any(np.linalg.norm(centres, axis=1) < 0.2)  # the robot's own cells
    with pytest.raises(ValueError):
        out.cells[0, 0] = 1  # frozen
    assert isinstance(out.to_gridmap().cells, np.ndarray)


@pytest.mark.parametrize("radius", [0.17, 0.325])
def test_a_turn_on_the_spot_frees_the_floor_around_the_body(head, cfg, radius) -> None:
    """A body whose cameras sit near its rim (the Create 2's 34 cm) still
    sees floor beside it: near the cameras the view is bounded by the field
    of view, not by matches, so it keeps no wall margin there."""
    mapper = FreeSpaceMapper(cfg, head, body_radius=radius)
    out = None
    for k in range(36):
        out = mapper.update(
            make_matches(head, wall_ahead(3.0)), SE2(0, 0, math.radians(10 * k)), 0.1 * k
        )
    assert out is not None
    r, c = np.nonzero(np.ones(out.shape, dtype=bool))
    centres = out.cell_centers(r, c)
    d = np.linalg.norm(centres, axis=1)
    ring = d <= radius + 0.1
    assert np.all(out.free[r[ring], c[ring]]), "floor next to the body is not free"
    assert not np.any(out.free[r[d > 3.6], c[d > 3.6]]), "free beyond the walls"


def test_matches_seen_again_carve_the_free_space(head, cfg) -> None:
    mapper = FreeSpaceMapper(cfg, head, body_radius=0.325)
    mapper.update(make_matches(head, wall_ahead(5.0)), SE2(), 0.0)
    # A pillar appears at 2 m: its matches carve the old free space.
    out = mapper.update(make_matches(head, np.array([[2.0, 0.1], [2.0, -0.1]])), SE2(), 0.1)
    cell = np.floor((np.array([2.0, 0.1]) - np.array(out.origin)) / out.resolution).astype(int)
    assert not out.free[cell[1], cell[0]]
    assert out.obstacle[cell[1], cell[0]]


def _flags_at(out: FreeSpace, xy: tuple[float, float]) -> int:
    j, i = np.floor((np.array(xy) - np.array(out.origin)) / out.resolution).astype(int)
    return int(out.cells[i, j])


def test_an_obstacle_is_confirmed_by_a_second_view_until_seen_free(head, cfg) -> None:
    """One view's matches mark a cell solid; a second view's confirm it. A view
    that sees the cell free clears the mark and its count: one more stray
    view after that is not confirmed again. Matches beyond ``confirm_range``
    mark but never confirm."""
    assert cfg.confirm_views == 2
    mapper = FreeSpaceMapper(cfg, head, body_radius=0.325)
    pillar = make_matches(head, np.array([[2.0, 0.1], [2.0, -0.1]]))
    mapper.update(make_matches(head, wall_ahead(5.0)), SE2(), 0.0)
    once = _flags_at(mapper.update(pillar, SE2(), 0.1), (2.0, 0.1))
    assert once & OBSTACLE and not once & (CONFIRMED | RIBBON | FREE)
    twice = _flags_at(mapper.update(pillar, SE2(), 0.2), (2.0, 0.1))
    assert twice & OBSTACLE and twice & CONFIRMED
    cleared = _flags_at(mapper.update(make_matches(head, wall_ahead(5.0)), SE2(), 0.3), (2.0, 0.1))
    assert not cleared & (OBSTACLE | CONFIRMED)
    again = _flags_at(mapper.update(pillar, SE2(), 0.4), (2.0, 0.1))
    assert again & OBSTACLE and not again & CONFIRMED
    # Beyond confirm_range (the heading's error moves it): marked, never confirmed.
    far = make_matches(head, np.array([[4.0, 0.1], [4.0, -0.1]]))
    for k in range(3):
        out = mapper.update(far, SE2(), 0.5 + 0.1 * k)
    assert cfg.confirm_range < 4.0 - head.reference.mount.x
    flags = _flags_at(out, (4.0, 0.1))
    assert flags & OBSTACLE and not flags & CONFIRMED


def test_a_stray_match_does_not_cut_free_space_many_views_saw(head, cfg) -> None:
    """Floor seen free in ``strong_free_views`` views keeps its free space
    against one view's match and its closing ribbon (a mismatch would cut a
    corridor in two). The second view that marks it takes it, matches and
    ribbon alike. Floor seen free in fewer views gives way to the first
    match and to the ribbon (an earlier view from a worse pose)."""
    assert cfg.confirm_views == 2
    cfg = dataclasses.replace(cfg, strong_free_views=3)
    stray = make_matches(head, np.array([[2.0, 0.1], [2.0, -0.1]]))

    def ribbon(out: FreeSpace) -> list[int]:
        """The flags of the ribbon's cells on the line between the two matches."""
        row = [_flags_at(out, (x, 0.0)) for x in np.arange(1.8, 2.0, 0.01)]
        return [f for f in row if f & RIBBON]

    mapper = FreeSpaceMapper(cfg, head, body_radius=0.325)
    for k in range(cfg.strong_free_views):
        mapper.update(make_matches(head, wall_ahead(5.0)), SE2(), 0.1 * k)
    out = mapper.update(stray, SE2(), 1.0)
    once = _flags_at(out, (2.0, 0.1))
    assert once & OBSTACLE and once & FREE and not once & CONFIRMED
    # The closing ribbon to its neighbour (0.2 m: too narrow to pass) is marked.
    assert ribbon(out) and all(f & OBSTACLE and f & FREE for f in ribbon(out))
    out = mapper.update(stray, SE2(), 1.1)
    twice = _flags_at(out, (2.0, 0.1))
    assert twice & CONFIRMED and not twice & FREE
    assert ribbon(out) and not any(f & FREE for f in ribbon(out))

    weak = FreeSpaceMapper(cfg, head, body_radius=0.325)
    for k in range(cfg.strong_free_views - 1):
        weak.update(make_matches(head, wall_ahead(5.0)), SE2(), 0.1 * k)
    out = weak.update(stray, SE2(), 1.0)
    first = _flags_at(out, (2.0, 0.1))
    assert first & OBSTACLE and not first & (FREE | CONFIRMED)
    assert ribbon(out) and not any(f & FREE for f in ribbon(out))
    # With strong_free_views 0 (config.yaml's) every match removes free space at once.
    any_match = FreeSpaceMapper(dataclasses.replace(cfg, strong_free_views=0), head, 0.325)
    for k in range(5):
        any_match.update(make_matches(head, wall_ahead(5.0)), SE2(), 0.1 * k)
    assert not _flags_at(any_match.update(stray, SE2(), 1.0), (2.0, 0.1)) & FREE


def _view(camera, points, sigma=0.02, sign=1) -> MatchView:
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    n = p.shape[0]
    return MatchView(
        np.asarray(camera, dtype=np.float64),
        p,
        np.full(n, sigma),
        np.full(n, sign, dtype=np.int8),
    )


def test_the_parallax_check_finds_edges_that_stay_put(cfg) -> None:
    """A match is verified by a past view from at least verify_baseline away
    that saw a match of the same sign within the tolerance; views from
    nearly the same place, other signs and matches that moved do not count."""
    cfg = dataclasses.replace(cfg, verify_baseline=0.05, verify_tolerance=0.03, verify_sigmas=2.0)
    now = _view([0.1, 0.0], [[2.0, 0.1], [2.0, -0.5], [2.5, 0.3]], sigma=0.02)
    far_enough = _view([0.0, 0.0], [[2.02, 0.11], [2.3, -0.5]], sigma=0.02)
    # Within 0.03 + 2 * hypot(0.02, 0.02) = 0.087 m: the first only.
    np.testing.assert_array_equal(parallax_verified(now, [far_enough], cfg), [True, False, False])
    # The same points seen from 2 cm away prove nothing (a false edge repeats there).
    too_near = _view([0.08, 0.0], [[2.0, 0.1], [2.0, -0.5], [2.5, 0.3]])
    assert not np.any(parallax_verified(now, [too_near], cfg))
    # The opposite sign is another edge.
    other = _view([0.0, 0.0], [[2.0, 0.1]], sign=-1)
    assert not np.any(parallax_verified(now, [other], cfg))
    # Any view of the history may verify; none, or an empty one, verifies nothing.
    both = parallax_verified(now, [too_near, far_enough, _view([0.0, 0.3], [[2.5, 0.3]])], cfg)
    np.testing.assert_array_equal(both, [True, False, True])
    assert not np.any(parallax_verified(now, [], cfg))
    assert parallax_verified(_view([0.0, 0.0], np.zeros((0, 2))), [far_enough], cfg).shape == (0,)


def test_only_verified_evidence_takes_strongly_free_floor(head, cfg) -> None:
    """With the parallax check on, a false edge repeated from one place (a
    far edge against a jamb, seen while the robot turns on the spot) and one
    that slides as the robot moves never take strongly free floor; a real
    edge seen from shifted places does, after confirm_views verified views."""
    assert cfg.confirm_views == 2
    cfg = dataclasses.replace(cfg, strong_free_views=3, verify_baseline=0.05)

    def seen_free(mapper: FreeSpaceMapper) -> None:
        for k in range(cfg.strong_free_views):
            mapper.update(make_matches(head, wall_ahead(5.0)), SE2(), 0.1 * k)

    repeated = FreeSpaceMapper(cfg, head, body_radius=0.325)
    seen_free(repeated)
    stray = make_matches(head, np.array([[2.0, 0.1], [2.0, -0.1]]))
    for k in range(5):
        out = repeated.update(stray, SE2(), 1.0 + 0.1 * k)
    flags = _flags_at(out, (2.0, 0.1))
    # Confirmed (the planner does not pass it), but the floor stays free.
    assert flags & CONFIRMED and flags & FREE

    sliding = FreeSpaceMapper(cfg, head, body_radius=0.325)
    seen_free(sliding)
    for k in range(4):
        x = 0.1 * k
        world = np.array([[2.0 + 0.3 * k, 0.1], [2.0 + 0.3 * k, -0.1]])
        out = sliding.update(make_matches(head, world - [x, 0.0]), SE2(x, 0.0, 0.0), 1.0 + 0.1 * k)
    for k in range(4):
        assert _flags_at(out, (2.0 + 0.3 * k, 0.1)) & FREE

    real = FreeSpaceMapper(cfg, head, body_radius=0.325)
    seen_free(real)
    world = np.array([[2.0, 0.1], [2.0, -0.1]])
    states = []
    for k in range(3):
        x = 0.1 * k
        out = real.update(make_matches(head, world - [x, 0.0]), SE2(x, 0.0, 0.0), 1.0 + 0.1 * k)
        states.append(_flags_at(out, (2.0, 0.1)))
    # Unverified, then verified once (not yet confirm_views), then taken.
    assert states[0] & FREE and states[1] & FREE
    assert states[2] & OBSTACLE and not states[2] & FREE

    # verify_baseline 0 (config.yaml's): the repeated one takes it as before.
    plain = FreeSpaceMapper(dataclasses.replace(cfg, verify_baseline=0.0), head, 0.325)
    seen_free(plain)
    for k in range(2):
        out = plain.update(stray, SE2(), 1.0 + 0.1 * k)
    assert not _flags_at(out, (2.0, 0.1)) & FREE


def test_solid_segments_name_their_match_pair(head, cfg) -> None:
    """Each solid segment of a view polygon names the match pair (k, k+1)
    whose ribbon it is (the parallax check trusts a ribbon by its two ends)."""
    pts = np.array([[3.0, 1.0], [3.0, 0.4], [1.5, 0.1], [1.5, -0.1], [3.0, -0.5], [3.0, -1.2]])
    m = make_matches(head, pts, ribbon_similarity=0.95, depth_sigma=0.02)
    view = view_polygon(m, head, cfg, pass_width=0.8)
    assert view is not None
    assert view.solid_pair.shape == (view.solid.shape[0],)
    assert np.all((view.solid_pair >= 0) & (view.solid_pair < len(m) - 1))
    # Every solid segment lies between (or on) its pair's two pulled ends.
    p = m.points[:, :2]
    for seg, k in zip(view.solid, view.solid_pair, strict=True):
        lo = np.minimum(p[k], p[k + 1]) - 0.5
        hi = np.maximum(p[k], p[k + 1]) + 0.5
        assert np.all((seg >= lo) & (seg <= hi))


def test_the_floor_under_the_body_is_strongly_free(head, cfg) -> None:
    """Where the robot has stood, a closing ribbon seen later (the plain wall
    across the corridor, seen through the doorway it came in by) does not
    take the free space, however often it is seen; matches seen again do
    (someone standing there)."""
    cfg = dataclasses.replace(cfg, strong_free_views=3)
    mapper = FreeSpaceMapper(cfg, head, body_radius=0.325)
    # The floor ahead seen free in many views, then stood on at x = 2 (a view
    # of one match: the footprint only); then the robot backs off.
    for k in range(cfg.strong_free_views):
        mapper.update(make_matches(head, wall_ahead(5.0)), SE2(), -1.0 + 0.1 * k)
    assert (
        _flags_at(mapper.update(make_matches(head, wall_ahead(5.0)), SE2(), -0.5), (1.95, 0.6))
        & FREE
    )
    mapper.update(make_matches(head, wall_ahead(5.0)[:1]), SE2(2.0, 0.0, 0.0), 0.0)
    across = make_matches(head, np.array([[2.0, 0.15], [2.0, -0.15]]), ribbon_similarity=0.95)
    for k in range(4):
        out = mapper.update(across, SE2(), 0.1 + 0.1 * k)
    under = _flags_at(out, (1.95, 0.0))
    assert under & RIBBON and under & FREE
    assert not _flags_at(out, (2.0, 0.15)) & FREE
    # Off the footprint, a ribbon seen again takes even strongly free floor.
    aside = make_matches(head, np.array([[2.0, 0.75], [2.0, 0.45]]), ribbon_similarity=0.95)
    for k in range(4):
        out = mapper.update(aside, SE2(), 1.0 + 0.1 * k)
    beside = _flags_at(out, (1.95, 0.6))
    assert beside & RIBBON and not beside & FREE


def test_a_closing_ribbon_is_marked_as_only_a_ribbon(head, cfg) -> None:
    """A wall of two matches 1.2 m apart, alike in both images: the ribbon
    between them closes the view (OBSTACLE) and nothing but the ribbon marks
    its middle (RIBBON); the matches' own cells are matches' marks."""
    mapper = FreeSpaceMapper(cfg, head, body_radius=0.325)
    wall = np.array([[3.0, 0.6], [3.0, -0.6]])
    out = mapper.update(make_matches(head, wall, ribbon_similarity=0.95), SE2(), 0.0)
    view = view_polygon(make_matches(head, wall, ribbon_similarity=0.95), head, cfg, 0.8)
    assert view is not None and view.solid.shape[0] >= 1
    middle = [
        _flags_at(out, (x, 0.0))
        for x in np.arange(2.9, 3.1, 0.01)
        if _flags_at(out, (x, 0.0)) & OBSTACLE
    ]
    assert middle and all(f & RIBBON for f in middle)
    end = _flags_at(out, (3.0, 0.6))
    assert end & OBSTACLE and not end & RIBBON


def test_low_obstacles_from_the_floor_band(config: Config, head, cfg) -> None:
    from robot.sim.render import Renderer
    from robot.sim.worldfile import load_world

    world = load_world("hallway")
    rig = Rig.from_config(config.rig)
    renderer = Renderer(world, rig, config.sim)
    row = floor_band_row(head, cfg.low_band_ranges[0])
    # The lobby's middle bench (0.45 m high, front face at y = 7.55) ahead,
    # inside the band's window of ranges for its height.
    ahead = 0.85 * cfg.low_band_ranges[0]
    pose = SE2(41.0, 7.55 - ahead, math.pi / 2)
    views = renderer.render(pose, 0.0, np.random.default_rng(0))
    pc = config.perception
    band = floor_band_matches(views.ref, views.right, row, pc.edges, pc.edge_stereo, head)
    pts, joined = low_obstacles(band, row, head, cfg)
    world_pts = pose.apply(pts)
    on_bench = (np.abs(world_pts[:, 0] - 41.0) < 1.0) & (np.abs(world_pts[:, 1] - 7.8) < 0.4)
    assert np.count_nonzero(on_bench) >= 2
    assert joined.shape[0] == max(0, pts.shape[0] - 1)
    # Seen from distinct viewpoints they become low obstacles, out of the free space.
    mapper = FreeSpaceMapper(cfg, head, body_radius=0.325)
    m = match_frame(views.ref, views.right, pc.edges, pc.edge_stereo, head)
    out = None
    for k in range(cfg.low_min_views):
        p = SE2(pose.x - 0.2 * k, pose.y, pose.theta)
        v = renderer.render(p, 0.0, np.random.default_rng(k))
        b = floor_band_matches(v.ref, v.right, row, pc.edges, pc.edge_stereo, head)
        m = match_frame(v.ref, v.right, pc.edges, pc.edge_stereo, head)
        out = mapper.update(m, p, float(k), low_obstacles(b, row, head, cfg))
    assert out is not None
    i, j = np.nonzero(out.low)
    centres = out.cell_centers(i, j)
    assert np.any((np.abs(centres[:, 0] - 41.0) < 1.0) & (np.abs(centres[:, 1] - 7.8) < 0.4))
    assert not np.any(out.free & out.low)


def test_low_ribbons_close_narrow_gaps_and_surfaces_but_not_doorways(head, cfg) -> None:
    """Two jambs a doorway apart stay open unless the ribbon between them looks
    alike in both images (a surface); a gap too narrow for the robot is closed."""
    row = head.reference.horizon_row()  # a level band: every match stands above the floor
    jambs = np.array([[2.0, 0.45], [2.0, -0.45]])
    door = make_matches(head, jambs, ribbon_similarity=0.2)
    _, joined = low_obstacles(door, row, head, cfg)
    assert joined.tolist() == [False]
    bench = make_matches(head, jambs, ribbon_similarity=0.95)
    assert low_obstacles(bench, row, head, cfg)[1].tolist() == [True]
    narrow = np.array([[2.0, 0.25], [2.0, -0.25]])
    assert cfg.low_narrow_gap >= 0.5
    assert low_obstacles(make_matches(head, narrow, ribbon_similarity=0.2), row, head, cfg)[
        1
    ].tolist() == [True]
    # A scattered (badly localised) match is no low obstacle.
    vague = make_matches(head, jambs, depth_sigma=2.0 * cfg.carve_max_sigma)
    assert low_obstacles(vague, row, head, cfg)[0].shape[0] == 0


def _free_at(out: FreeSpace, xy: tuple[float, float]) -> bool:
    j, i = np.floor((np.array(xy) - np.array(out.origin)) / out.resolution).astype(int)
    return bool(out.free[i, j])


def test_the_floor_behind_a_low_obstacle_is_not_free(head, cfg) -> None:
    """A bench 2 m ahead under a wall 5 m ahead: the horizon rays pass over it, but
    the floor behind it is hidden; beside it the view is free as before."""
    cfg = dataclasses.replace(cfg, max_range=8.0)
    bench = np.array([[2.0, 0.4], [2.0, -0.4]])
    low = (bench, np.array([True]))
    view = make_matches(head, wall_ahead(5.0))
    out = FreeSpaceMapper(cfg, head, body_radius=0.325).update(view, SE2(), 0.0, low)
    for x in (2.3, 3.0, 4.0):
        assert not _free_at(out, (x, 0.0)), x
    assert _free_at(out, (1.5, 0.0))
    assert _free_at(out, (3.0, 0.8))
    assert not np.any(out.free & out.low)


def test_a_known_low_obstacle_removes_earlier_free_space_behind_it(head, cfg) -> None:
    """The first view did not see the bench and freed the floor behind it; once it
    is a known low obstacle, a view over it removes that free space up to
    low_shadow_depth behind it, and leaves what lies farther."""
    cfg = dataclasses.replace(cfg, max_range=8.0)
    mapper = FreeSpaceMapper(cfg, head, body_radius=0.325)
    first = mapper.update(make_matches(head, wall_ahead(6.0)), SE2(), 0.0)
    assert _free_at(first, (2.5, 0.0)) and _free_at(first, (4.5, 0.0))
    bench = np.array([[2.0, 0.4], [2.0, -0.4]])
    out = first
    for k in range(cfg.low_min_views):
        # Backing away a little between the views (distinct viewpoints).
        pose = SE2(-1.5 * cfg.low_view_spacing * k, 0.0, 0.0)
        seen = bench - pose.translation  # robot frame (no rotation)
        view = make_matches(head, wall_ahead(6.0 - pose.x))
        out = mapper.update(view, pose, 0.1 * (k + 1), (seen, np.array([True])))
    assert np.any(out.low)
    # The bench's body (low_depth behind its face) is a low obstacle, and the
    # floor behind it is no longer free up to low_shadow_depth.
    assert out.low[
        tuple(
            np.floor(
                (np.array([2.0 + 0.5 * cfg.low_depth, 0.0]) - out.origin) / out.resolution
            ).astype(int)[::-1]
        )
    ]
    assert not _free_at(out, (2.0 + 0.8 * cfg.low_shadow_depth, 0.0))
    assert _free_at(out, (1.5, 0.0))
    assert _free_at(out, (4.5, 1.0))


def test_a_jambs_known_foot_casts_no_shadow_past_the_jamb(head, cfg) -> None:
    """A doorway's jamb 2 m ahead, its foot a known low obstacle (inflated by
    low_radius). A view past the jamb (the far wall just beside it) bounds the
    free space at the jamb: the foot is the jamb's, not something the horizon
    passes over, and the floor beyond it (freed earlier) stays free."""
    cfg = dataclasses.replace(cfg, max_range=8.0)
    mapper = FreeSpaceMapper(cfg, head, body_radius=0.325)
    mapper.update(make_matches(head, wall_ahead(6.0)), SE2(), 0.0)
    jamb = np.array([[2.0, 0.45]])
    far = np.array([[6.0, 1.6], [6.0, 1.17], [6.0, 0.4], [6.0, -1.6]])
    out = None
    for k in range(cfg.low_min_views):
        pose = SE2(-1.5 * cfg.low_view_spacing * k, 0.0, 0.0)
        # Views whose horizon band missed the jamb: its foot became known.
        view = make_matches(head, wall_ahead(6.0 - pose.x))
        out = mapper.update(view, pose, 0.1 * (k + 1), (jamb - pose.translation, np.zeros(0, bool)))
    assert out is not None and np.any(out.low)
    out = mapper.update(make_matches(head, np.concatenate([jamb, far])), SE2(), 1.0)
    assert _free_at(out, (2.3, 0.42)) and _free_at(out, (2.5, 0.42))


@pytest.mark.parametrize("world_name", ["hallway", "office"])
def test_rendered_views_never_free_a_true_obstacle(config: Config, head, cfg, world_name) -> None:
    """Single views at random reachable poses (the pose known exactly): the free
    space never covers an obstacle the horizon band can see (walls, doors,
    pillars, tall furniture). Low furniture is the floor band's; it is left out."""
    from robot.sim.render import Renderer
    from robot.sim.truth import reachable_centres, true_occupancy
    from robot.sim.worldfile import load_world

    world = load_world(world_name)
    rig = Rig.from_config(config.rig)
    renderer = Renderer(world, rig, config.sim)
    tall = dataclasses.replace(
        world, boxes=tuple(b for b in world.boxes if b.height >= head.reference.mount.z + 0.1)
    )
    occ = true_occupancy(tall, cfg.resolution, config.body.height)
    reach = reachable_centres(world, config.body.radius, 0.1, config.body.height)
    ii, jj = np.nonzero(reach.cells == 0)
    rng = np.random.default_rng(7)
    pc = config.perception
    bad = total = 0
    for _ in range(12):
        k = int(rng.integers(ii.shape[0]))
        c = reach.cell_centers(ii[k : k + 1], jj[k : k + 1])[0]
        pose = SE2(float(c[0]), float(c[1]), float(rng.uniform(-math.pi, math.pi)))
        views = renderer.render(pose, 0.0, rng)
        m = match_frame(views.ref, views.right, pc.edges, pc.edge_stereo, head)
        out = FreeSpaceMapper(cfg, head, config.body.radius).update(m, pose, 0.0)
        r, q = np.nonzero(out.free)
        xy = out.cell_centers(r, q)
        oi = np.floor((xy[:, 1] - occ.origin[1]) / occ.resolution).astype(int)
        oj = np.floor((xy[:, 0] - occ.origin[0]) / occ.resolution).astype(int)
        inside = (oi >= 0) & (oi < occ.shape[0]) & (oj >= 0) & (oj < occ.shape[1])
        bad += int(np.count_nonzero(occ.cells[oi[inside], oj[inside]] == 100))
        total += r.shape[0]
        # The current polygon is in the model frame and contains the camera.
        cam = pose.apply(head.reference.mount.position[None, :2])
        if out.polygon.shape[0]:
            assert points_in_polygon(
                cam + 0.01 * np.array([[math.cos(pose.theta), math.sin(pose.theta)]]), out.polygon
            )[0]
    assert total > 1000
    assert bad <= 0.001 * total, f"{bad} of {total} free cells on true obstacles"


def test_flags_bad_input_and_determinism(head, cfg) -> None:
    assert int(FREE) & int(SEEN) & int(LOW) == 0
    mapper = FreeSpaceMapper(cfg, head, body_radius=0.325)
    with pytest.raises(ValueError, match="EdgeMatches"):
        mapper.update([], SE2(), 0.0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="SE2"):
        mapper.update(make_matches(head, wall_ahead()), None, 0.0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="body_radius"):
        FreeSpaceMapper(cfg, head, body_radius=0.0)
    with pytest.raises(ValueError, match="min_range"):
        FreeSpaceMapper(dataclasses.replace(cfg, min_range=9.0), head, 0.3)

    def run() -> FreeSpace:
        fm = FreeSpaceMapper(cfg, head, body_radius=0.325)
        out = None
        for k in range(5):
            pts = np.concatenate(
                [wall_points(1.2, 2.0, 6.0, 0.5), wall_points(-1.2, 2.0, 6.0, 0.5)]
            )
            pts = pts[pts[:, 0] - 0.3 * k > 1.6]
            out = fm.update(make_matches(head, pts - [0.3 * k, 0.0]), SE2(0.3 * k, 0, 0), 0.1 * k)
        assert out is not None
        return out

    a, b = run(), run()
    np.testing.assert_array_equal(a.cells, b.cells)
    assert a.origin == b.origin and a.area_m2 == b.area_m2
    # Moving forward keeps growing the raster and the free space.
    assert a.area_m2 > 3.0
